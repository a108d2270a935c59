"""Makes ``import torch`` fail in this process and in every Python process it starts (this folder
is on their PYTHONPATH): the test suite's check that lipfit's core runs without torch
(``make test-fast``; tests/conftest.py puts it in place when LIPFIT_TEST_WITHOUT_TORCH=1)."""

import importlib.abc
import sys


class _NoTorch(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ModuleNotFoundError(f"No module named '{name}' (torch is hidden: LIPFIT_TEST_WITHOUT_TORCH=1)",
                                      name=name)
        return None


if not any(isinstance(f, _NoTorch) or type(f).__name__ == "_NoTorch" for f in sys.meta_path):
    sys.meta_path.insert(0, _NoTorch())
