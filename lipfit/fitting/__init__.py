"""Fitting: the backend base classes and discovery, the fit stage, --eps/--lipschitz auto, model records and files."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.fitting names
