"""Certification of one model: proven Lipschitz bounds, empirical lower bounds and fit metrics."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.certify names
