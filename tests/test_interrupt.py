"""Ctrl-C during a fit writes the model so far, marked interrupted; --resume finishes it."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

LIPFIT = shutil.which("lipfit")


def _wait_until_training(proc, limit=60.0):
    """Wait until the process has spent a few CPU seconds past start-up (imports done), so the
    signal lands in the training loop rather than in an import."""
    t0 = time.time()
    while time.time() - t0 < limit:
        try:
            with open(f"/proc/{proc.pid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError):
            cpu = time.time() - t0
        if cpu > 8.0:
            return
        time.sleep(0.2)


@pytest.mark.skipif(LIPFIT is None, reason="console script not on PATH")
def test_sigint_then_resume(tmp_path, paper_data):
    out = tmp_path / "m.h5"
    cfg = tmp_path / "fit.yaml"
    cfg.write_text("polish: 0\n")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    # compile the byte code first (a fresh venv spends many CPU seconds importing torch, and a
    # SIGINT that lands inside those imports can be swallowed by them; see the closing note)
    subprocess.run([sys.executable, "-c", "import torch, lipfit_lipnet.backend"], check=True)
    cmd = [LIPFIT, "fit", str(paper_data), "--method", "p3", "--width", "16", "--depth", "2",
           "--steps", "200000", "--seed", "0", "--config", str(cfg), "-o", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        _wait_until_training(proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    info = json.loads(subprocess.run([LIPFIT, "info", str(out), "--json"], capture_output=True, text=True).stdout)
    assert info["model"]["status"] == "interrupted"
    steps_done = info["model"]["history_length"]
    assert steps_done > 0
    resumed = tmp_path / "r.h5"
    r = subprocess.run([LIPFIT, "fit", str(paper_data), "--method", "p3", "--resume", str(out), "--steps",
                        str(50 * (steps_done + 2)), "--seed", "0", "--config", str(cfg), "-o", str(resumed)],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    info = json.loads(subprocess.run([LIPFIT, "info", str(resumed), "--json"], capture_output=True, text=True).stdout)
    assert info["model"]["status"] == "complete"
    assert info["model"]["history_length"] >= steps_done + 2
