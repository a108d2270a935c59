"""Systems: the generator type, the built-in systems and the registry. The registry holds the
built-ins, the `lipfit.systems` entry points, and user code named on the command line."""

from lipfit._compat import package_getattr

__getattr__ = package_getattr(__name__)  # lipfit 0.2's lipfit.systems names
