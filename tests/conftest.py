from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from typer.testing import CliRunner

# Property tests draw a fixed sequence of examples by default, so a red run always points at a
# code change and reruns reproduce it; HYPOTHESIS_PROFILE=explore draws fresh random examples on
# every run, to hunt for new counterexamples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "examples" / "box.yaml"


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner(env={"COLUMNS": "200", "LIPFIT_DEBUG": ""})


@pytest.fixture
def cli(runner):
    """Invoke the CLI in-process: cli("sample", "--n", "5", ...) -> Result."""
    from lipfit.cli import app

    def run(*args: str, input: bytes | None = None):
        return runner.invoke(app, list(args), input=input)

    return run


@pytest.fixture
def paper_data(tmp_path) -> Path:
    """The paper's recipe at a small size (27 grid + 60 uniform), seed 0."""
    from lipfit.data.dataset import write_dataset
    from lipfit.data.sampling import plan_sample, sample
    from lipfit.domain import load_domain

    spec = load_domain(BOX)
    ds = sample(plan_sample(spec, None, False, 3, 60, "uniform", None, 0))
    path = tmp_path / "data.h5"
    write_dataset(str(path), ds, {"command": "test"})
    return path


@contextlib.contextmanager
def edit_h5(path):
    """Open a lipfit file for editing and re-seal its checksum table on closing: the edited file is
    one a forger (or an older tool) wrote consistently, so the readers' own checks are what a test
    of it exercises (tests/test_durability.py covers edits that are not re-sealed)."""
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


@pytest.fixture(scope="session")
def dask_client():
    """lipfit's own Dask LocalCluster of two worker processes (one thread each), shared by the tests."""
    pytest.importorskip("distributed")
    from lipfit.runtime.cluster import connect

    client, cluster = connect(None, 2)
    yield client
    client.close()
    cluster.close()
