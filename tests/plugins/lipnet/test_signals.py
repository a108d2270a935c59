"""Real processes, real signals: SIGKILL never leaves a corrupt output, SIGINT during a fit saves a
resumable model, and the resumed fit ends where an uninterrupted one does."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import BOX, lipfit_script, sha

LIPFIT = lipfit_script()
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "LIPFIT_DEBUG": ""}


def _interruptible() -> None:
    """In the child: a shell that runs the suite as a background job (``pytest &``) starts it with
    SIGINT ignored, and Python keeps an inherited SIG_IGN; restore the default so the child
    installs its KeyboardInterrupt handler as it does under a terminal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _wait_cpu(proc: subprocess.Popen, seconds: float, limit: float = 120.0) -> None:
    """Wait until the process has used ``seconds`` of CPU (so it is past its imports)."""
    t0 = time.time()
    while time.time() - t0 < limit and proc.poll() is None:
        try:
            if _cpu_seconds(proc.pid) >= seconds:
                return
        except (OSError, IndexError):
            return
        time.sleep(0.05)


def _finish(proc: subprocess.Popen, timeout: float = 120) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err.decode() if isinstance(err, bytes) else (err or "")


def _info(path: Path) -> dict:
    r = subprocess.run([LIPFIT, "info", str(path), "--json"], capture_output=True, text=True, env=ENV)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    """Compile torch's byte code once, so start-up CPU time is the same for every process."""
    subprocess.run([sys.executable, "-c", "import torch, lipfit_lipnet.backend"], check=True, env=ENV)


def _fit_cmd(data: Path, out: Path, cfg: Path, *extra: str) -> list[str]:
    return [LIPFIT, "fit", str(data), "--method", "p3", "--width", "16", "--depth", "2", "--steps", "1500",
            "--seed", "0", "--config", str(cfg), "-o", str(out), *extra]


@pytest.mark.slow  # a long end-to-end run: make test-slow
def test_sigint_saves_a_checkpoint_and_resume_matches_an_uninterrupted_fit(tmp_path, paper_data):
    cfg = tmp_path / "fit.yaml"
    cfg.write_text("polish: 0\n")
    straight, part, resumed = tmp_path / "straight.h5", tmp_path / "part.h5", tmp_path / "resumed.h5"
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert subprocess.run(_fit_cmd(paper_data, straight, cfg), capture_output=True, env=ENV).returncode == 0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    whole = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    proc = subprocess.Popen(_fit_cmd(paper_data, part, cfg), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=ENV, preexec_fn=_interruptible)
    # interrupt at 60 % of the CPU time a whole fit took: past the imports and the first history
    # records on any machine and under any load, yet before the end of training
    _wait_cpu(proc, max(4.0, 0.6 * whole))
    proc.send_signal(signal.SIGINT)
    code, err = _finish(proc)
    assert code == 130, err
    assert "Traceback" not in err and "--resume" in err
    info = _info(part)["model"]
    assert info["status"] == "interrupted" and 0 < info["history_length"]
    r = subprocess.run(_fit_cmd(paper_data, resumed, cfg, "--resume", str(part)), capture_output=True,
                       text=True, env=ENV)
    assert r.returncode == 0, r.stderr
    assert _info(resumed)["model"]["status"] == "complete"
    x = np.random.default_rng(0).uniform(-2, 2, (50, 3))
    pts = tmp_path / "x.npy"
    np.save(pts, x)
    preds = []
    for model in (straight, resumed):
        out = tmp_path / f"{model.stem}.pred.npy"
        subprocess.run([LIPFIT, "predict", str(model), str(pts), "-o", str(out)], check=True, env=ENV,
                       capture_output=True)
        preds.append(np.load(out))
    np.testing.assert_allclose(preds[1], preds[0], rtol=0, atol=1e-10)


def _kill_during(cmd: list[str], target: Path, delays: list[float], valid) -> list[str]:
    """SIGKILL ``cmd`` after each delay; after each kill ``target`` must be absent, the old file
    unchanged, or a complete new file.  Returns what was seen each time."""
    seen = []
    for delay in delays:
        old = sha(target) if target.exists() else None
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
        time.sleep(delay)
        proc.kill()
        proc.wait()
        if not target.exists():
            assert old is None
            seen.append("absent")
        elif old is not None and sha(target) == old:
            seen.append("old")
        else:
            valid(target)  # a new file is only ever a complete one
            seen.append("new")
    return seen


@pytest.mark.slow
def test_sigkill_during_sample_leaves_no_partial_file(tmp_path):
    from lipfit.data.dataset import read_dataset
    out = tmp_path / "big.h5"
    cmd = [LIPFIT, "sample", "--domain", str(BOX), "--n", "150000", "--seed", "0", "-o", str(out)]
    seen = _kill_during(cmd, out, [0.5, 1.5], lambda p: read_dataset(str(p)))
    assert seen == ["absent", "absent"]
    subprocess.run(cmd, check=True, env=ENV, capture_output=True)
    old = sha(out)
    seen = _kill_during(cmd, out, [1.0, 3.0], lambda p: read_dataset(str(p)))
    assert set(seen) <= {"old", "new"} and "old" in seen
    read_dataset(str(out))
    assert sha(out) == old or read_dataset(str(out))[0].n_points == 150_000


@pytest.mark.slow
def test_sigkill_during_fit_keeps_the_old_model(tmp_path, paper_data):
    from lipfit.fitting.record import read_model

    cfg = tmp_path / "fit.yaml"
    cfg.write_text("polish: 0\n")
    out = tmp_path / "m.h5"
    cmd = _fit_cmd(paper_data, out, cfg)
    subprocess.run([*cmd[:-2], "-o", str(out)], check=True, env=ENV, capture_output=True)
    old = sha(out)
    seen = _kill_during(cmd, out, [1.0, 4.0], lambda p: read_model(str(p)))
    assert seen == ["old", "old"] and sha(out) == old
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".m.h5") and p.stat().st_size > 0
                and p.suffix != ".tmp"]


def test_sigint_during_sample_exits_130_without_output(tmp_path):
    out = tmp_path / "big.h5"
    cmd = [LIPFIT, "sample", "--domain", str(BOX), "--n", "300000", "--seed", "0", "-o", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV,
                            preexec_fn=_interruptible)
    _wait_cpu(proc, 1.5)
    proc.send_signal(signal.SIGINT)
    code, err = _finish(proc)
    assert code == 130 and err.strip().splitlines()[-1] == "error: interrupted", err
    assert not out.exists() and not list(tmp_path.iterdir())
