import json
import subprocess

import pytest

from tests.helpers import BOX, lipfit_script

LIPFIT = lipfit_script()


def test_sample_pipe_info():
    sample = subprocess.Popen([LIPFIT, "sample", "--domain", str(BOX), "--grid", "3", "--n", "20", "--seed", "2"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    info = subprocess.run([LIPFIT, "info", "--json"], stdin=sample.stdout, capture_output=True, text=True)
    sample.stdout.close()
    assert sample.wait() == 0 and info.returncode == 0, info.stderr
    assert json.loads(info.stdout)["dataset"]["n"] == 47


def test_sample_fit_pipe_info():
    cmd = (f"{LIPFIT} sample --domain {BOX} --n 40 --seed 1 | {LIPFIT} fit --method kirszbraun "
           f"| {LIPFIT} info --json")
    r = subprocess.run(cmd, shell=True, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["model"]["certificate"]["lipschitz_upper"] == pytest.approx(info["dataset"]["lipschitz_data"])
