"""retain_freed_memory: freed tensors' pages are reused, even under Dask's malloc settings."""

import json
import os
import subprocess
import sys

import pytest

from tests.helpers import ROOT

CHILD = """
import json, resource, sys, threading
import numpy as np
from lipfit_lipnet.allocator import retain_freed_memory
applied = retain_freed_memory() if sys.argv[1] == "kept" else None
def work():
    for _ in range(2000):
        np.ones((527, 128))  # 527 KB, filled: its pages are touched, then freed
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
th = threading.Thread(target=work); th.start(); th.join()  # as a Dask worker runs a task
print(json.dumps({"applied": applied, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_freed_blocks_are_reused_under_a_dask_workers_malloc_settings():
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}  # what Dask's nanny sets for a worker
    run = lambda mode: json.loads(subprocess.run([sys.executable, "-c", CHILD, mode], env=env, check=True,  # noqa: E731
                                                 capture_output=True, text=True).stdout)
    default, kept = run("default"), run("kept")
    assert kept["applied"] is True
    # glibc default here: each block is a fresh mapping (about 130 faults each); kept: reused
    assert default["faults"] > 2000 * 100 and kept["faults"] < default["faults"] / 50


def test_retain_freed_memory_is_applied_once_and_by_a_fit(monkeypatch):
    from lipfit_lipnet import allocator, backend

    calls = []
    monkeypatch.setattr(backend, "retain_freed_memory", lambda: calls.append(1) or True)
    import lipfit
    ds = lipfit.sample(str(ROOT / "examples/box.yaml"), n=20, seed=0)
    lipfit.fit(ds, method="mse", width=4, depth=1, steps=5, seed=0)
    assert calls  # the torch backends set it before training
    assert allocator.retain_freed_memory() is allocator.retain_freed_memory()
