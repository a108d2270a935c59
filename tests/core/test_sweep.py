"""lipfit sweep on a real Dask LocalCluster (two worker processes)."""

import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

import lipfit  # noqa: E402
from lipfit.sweep.run import read_records, run_sweep  # noqa: E402
from lipfit.sweep.spec import load_spec  # noqa: E402

from tests.helpers import BOX, lipfit_script  # noqa: E402

SPEC = f"""
datasets:
  small: {{sample: {{domain: {BOX}, grid: 2, n: 40, seed: 0}}}}
grid:
  method: [mcshane, whitney, midpoint, kirszbraun, p1]
  layer: sandwich
  width: 8
  depth: 2
  steps: {{steps}}
  seed: 0
certify: {{test: {{sample: {{domain: {BOX}, n: 50, seed: 1}}}}, effort: quick}}
bound: {{}}
"""


def _spec(tmp_path: Path, steps: int = 20, name: str = "spec.yaml", extra: str = "") -> str:
    path = tmp_path / name
    path.write_text(SPEC.replace("{steps}", str(steps)) + extra)
    return str(path)


@pytest.fixture
def client(dask_client):
    dask_client.wait_for_workers(2, timeout=60)
    return dask_client


def test_lipfits_local_cluster_runs_without_the_profiler_and_ticks_once_a_second(client):
    import dask

    assert set(client.run(lambda: dask.config.get("distributed.worker.profile.enabled")).values()) == {False}
    assert set(client.run(lambda dask_worker: dask_worker._tick_interval).values()) == {1.0}
    assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler._tick_interval) == 1.0
    # only the cluster's servers: this process keeps Dask's settings
    assert dask.config.get("distributed.worker.profile.enabled") is True
    assert dask.config.get("distributed.admin.tick.interval") == "20ms"


@pytest.mark.slow  # a long end-to-end run: make test-slow
def test_sweep_fits_certifies_and_resumes(client, tmp_path):
    plan = load_spec(_spec(tmp_path))
    assert [t.method for t in plan.tasks] == ["mcshane", "whitney", "midpoint", "kirszbraun", "p1"]
    assert "layer" not in plan.tasks[0].options and plan.tasks[4].options["layer"] == "sandwich"
    out = tmp_path / "out"
    records = run_sweep(plan, str(out), client=client)
    assert [r["status"] for r in records] == ["done"] * 5
    assert len({r["worker_pid"] for r in records}) == 2  # both workers took tasks
    test = lipfit.load(str(out / "data" / "_test.h5"))
    for r in records:
        model = lipfit.load(r["model"])
        row = model.certify(test=test, effort="quick")  # the same row, computed here
        assert r["certify"]["lipschitz"] == row["lipschitz"]
        assert r["certify"]["test"] == row["test"]
        assert r["bound"]["sup_error_bound_best"] == model.bound()["sup_error_bound_best"]
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "models").iterdir()}
    again = run_sweep(plan, str(out), client=client)  # idempotent: nothing runs again
    assert all(r.get("skipped") for r in again)
    assert mtimes == {p: p.stat().st_mtime_ns for p in (out / "models").iterdir()}
    assert sorted(r["task"] for r in read_records(str(out))) == sorted(t.name for t in plan.tasks)


@pytest.mark.torch
def test_a_failed_task_is_recorded_and_the_rest_run(client, tmp_path):
    spec = _spec(tmp_path, extra="runs:\n  - {name: too_small, method: mcshane, lipschitz: 0.01}\n")
    records = run_sweep(load_spec(spec), str(tmp_path / "out"), client=client)
    by = {r["task"]: r for r in records}
    assert by["too_small"]["status"] == "failed"
    assert "--lipschitz 0.01 is below" in by["too_small"]["error"] and "\n" not in by["too_small"]["error"]
    assert sum(r["status"] == "done" for r in records) == 5


@pytest.mark.slow
@pytest.mark.torch
def test_a_worker_killed_mid_task_still_completes(client, tmp_path):
    plan = load_spec(_spec(tmp_path, steps=400))
    pids = client.run(os.getpid)
    killed = {}

    def kill_one_busy_worker():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            busy = [addr for addr, keys in client.processing().items() if keys]
            if busy:
                time.sleep(0.5)  # let the task get under way
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed["addr"] = busy[0]
            time.sleep(0.05)

    t = threading.Thread(target=kill_one_busy_worker)
    t.start()
    records = run_sweep(plan, str(tmp_path / "out"), client=client)
    t.join()
    assert killed, "no worker was busy"
    assert [r["status"] for r in records] == ["done"] * 5
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it


@pytest.mark.slow
def test_cli_sweep_killed_and_run_again_finishes_what_is_missing(tmp_path):
    spec = _spec(tmp_path, steps=400)  # the LipNet task outlasts the first record: the kill lands mid-sweep
    out = tmp_path / "out"
    cmd = [lipfit_script(), "sweep", spec, "-o", str(out), "--workers", "2", "--json"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not list((out / "records").glob("*.json")):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
    proc.wait()
    first = {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")}
    assert 1 <= len(first) < 5, first
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [x["status"] for x in rows] == ["done"] * 5
    assert sum(bool(x.get("skipped")) for x in rows) == len(first)
    assert all((out / "records" / n).stat().st_mtime_ns == m for n, m in first.items())  # not redone
    report = subprocess.run([lipfit_script(), "sweep", "--report", str(out), "--csv"], capture_output=True,
                            text=True, check=True)
    lines = report.stdout.strip().splitlines()
    assert len(lines) == 6 and lines[0].startswith("task,status")
    certified = [float(line.split(",")[3]) for line in lines[1:]]
    assert np.all(np.isfinite(certified))


def test_a_run_can_name_its_dataset(tmp_path):
    from lipfit.sweep.spec import parse_spec

    sample = {"sample": {"domain": str(BOX), "n": 10}}
    spec = {"datasets": {"a": sample, "b": sample},
            "runs": [{"name": "k", "method": "kirszbraun"},
                     {"name": "k_b", "method": "kirszbraun", "dataset": "b"},
                     {"method": "mcshane", "dataset": "a"}]}
    tasks = {t.name: t.dataset for t in parse_spec(spec, tmp_path).tasks}
    # an unrestricted run is crossed with every dataset (prefixed names); a restricted one is not
    assert tasks == {"a-k": "a", "b-k": "b", "k_b": "b", "a-mcshane": "a"}
