from __future__ import annotations

import os
import runpy
from pathlib import Path

import pytest
from hypothesis import settings
from typer.testing import CliRunner

from tests.helpers import BOX, ROOT

WITHOUT_TORCH = os.environ.get("LIPFIT_TEST_WITHOUT_TORCH") == "1"  # make test-fast: the core without torch

if WITHOUT_TORCH:
    _hide = str(ROOT / "tests" / "no_torch")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (_hide, os.environ.get("PYTHONPATH")) if p)
    runpy.run_path(os.path.join(_hide, "sitecustomize.py"))  # here; subprocesses run it at start-up


def _node_ids(name: str) -> frozenset[str]:
    lines = (ROOT / "tests" / name).read_text().splitlines()
    return frozenset(line.strip() for line in lines if line.strip() and not line.startswith("#"))


#: node ids that make test leaves to the slow tier, and that make test-fast leaves to make test
#: (see each file's header)
SLOW_TIER, HEAVY = _node_ids("slow_tier.txt"), _node_ids("heavy.txt")


def pytest_collection_modifyitems(config, items):
    """Tests under tests/plugins/lipnet need torch (marked ``torch`` here; a core test that fits a
    LipNet is marked by hand); without torch they are skipped.  Tests listed in
    tests/slow_tier.txt are marked ``slow``, those in tests/heavy.txt ``heavy``."""
    for item in items:
        if "plugins/lipnet" in item.nodeid:
            item.add_marker(pytest.mark.torch)
        if item.nodeid in SLOW_TIER:
            item.add_marker(pytest.mark.slow)
        if item.nodeid in HEAVY:
            item.add_marker(pytest.mark.heavy)
    if WITHOUT_TORCH:  # (then some parameters are not generated: the tier lists are not checked)
        skip = pytest.mark.skip(reason="needs torch (LIPFIT_TEST_WITHOUT_TORCH=1)")
        for item in items:
            if "torch" in item.keywords:
                item.add_marker(skip)
    else:
        _check_tier_lists({item.nodeid for item in items})


def _check_tier_lists(collected: set[str]) -> None:
    """A listed node id whose file was collected but which is not there (a renamed test or
    parameter) would silently change tiers: refuse the run, naming it."""
    files = {nodeid.split("::")[0] for nodeid in collected}
    for name, ids in (("slow_tier.txt", SLOW_TIER), ("heavy.txt", HEAVY)):
        missing = sorted(i for i in ids if i.split("::")[0] in files and i not in collected)
        if missing:
            raise pytest.UsageError(f"tests/{name} lists {len(missing)} test(s) that do not exist "
                                    f"(renamed?): {', '.join(missing[:3])}")


# Property tests draw a fixed sequence of examples by default, so a red run always points at a
# code change and reruns reproduce it; HYPOTHESIS_PROFILE=explore draws fresh random examples on
# every run, to hunt for new counterexamples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))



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


@pytest.fixture(scope="session")
def dask_client():
    """lipfit's own Dask LocalCluster of two worker processes (one thread each), shared by the tests."""
    pytest.importorskip("distributed")
    from lipfit.runtime.cluster import connect

    client, cluster = connect(None, 2)
    yield client
    client.close()
    cluster.close()


@pytest.fixture
def fake_backend():
    """The in-memory backend of tests/fake_backend.py, registered for the test (method
    ``constant``): a core test that needs some model but not a particular one uses it."""
    from lipfit.fitting.backend import register_backend, unregister_backend
    from tests.fake_backend import FakeBackend

    register_backend(FakeBackend())
    yield "constant"
    unregister_backend("fake")
