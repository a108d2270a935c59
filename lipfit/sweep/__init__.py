"""Sweeps: a YAML grid of sample/fit/certify tasks run on Dask."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.sweep names
