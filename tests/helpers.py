"""Helpers shared by the test packages (fixtures are in conftest.py)."""

from __future__ import annotations

import contextlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "examples" / "box.yaml"
DATA = ROOT / "tests" / "data"


def torch_available() -> bool:
    """Whether torch can be imported here (``make test-fast`` hides it), without importing it."""
    try:
        return importlib.util.find_spec("torch") is not None
    except ModuleNotFoundError:
        return False


@contextlib.contextmanager
def edit_h5(path):
    """Open a lipfit file for editing and re-seal its checksum table on closing: the edited file is
    one a forger (or an older tool) wrote consistently, so the readers' own checks are what a test
    of it exercises (tests/core/test_durability.py covers edits that are not re-sealed)."""
    import h5py

    from lipfit.files.checksum import ATTRIBUTE, seal

    with h5py.File(path, "r+") as f:
        yield f
        if ATTRIBUTE in f.attrs:
            seal(f)

def sha(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()

def random_data(rng: np.random.Generator, n: int, dim: int, out: int, kind: str = "smooth"):
    x = rng.uniform(-1, 1, (n, dim))
    if kind == "linear":
        y = x @ rng.normal(size=(dim, out))
    elif kind == "noisy":
        y = rng.normal(size=(n, out))
    else:
        w = rng.normal(size=(dim, out))
        y = np.sin(x @ w) + 0.3 * (x**2) @ rng.normal(size=(dim, out))
    return x, y

def lipfit_script() -> str:
    """The console script installed beside this interpreter (the real entry point, not a shim)."""
    script = Path(sys.executable).with_name("lipfit")
    if not script.exists():
        raise RuntimeError(f"the lipfit console script is not installed beside {sys.executable}")
    return str(script)


def metric_distance(m, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """||a - b|| in the weighted metric ``m``, row by row, computed directly from its definition."""
    v = np.abs(a - b) * m.w(a.shape[-1])
    return {1.0: v.sum(-1), 2.0: np.sqrt((v**2).sum(-1)), np.inf: v.max(-1)}[m.p]


def pair_slopes(f, m, rng, n: int = 4000, dim: int = 3) -> float:
    """The largest ||f(a) - f(b)|| / ||a - b|| over random and short random pairs in [-1, 1]^dim,
    less 1e-9 relative: the certificates are the exact functions', and the float64 evaluations of
    pairs 1e-3 apart differ from them by rounding amplified a thousandfold."""
    a = rng.uniform(-1, 1, (n, dim))
    b = np.vstack([rng.uniform(-1, 1, (n // 2, dim)), a[n // 2:] + 1e-3 * rng.standard_normal((n - n // 2, dim))])
    return float((np.linalg.norm(f(a) - f(b), axis=1) / metric_distance(m, a, b)).max()) * (1 - 1e-9)
