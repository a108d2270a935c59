"""A-priori error bounds (the paper's theorems) and what each assumes."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.bounds names
