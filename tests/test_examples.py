"""Every example runs (short settings): the paper pipeline (short and --full, both --quick), the
own-data example, and RESULTS.md generation."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
       "OMP_NUM_THREADS": "1", "LIPFIT_DEBUG": ""}


def _run(args: list[str], out: Path, **extra: str) -> subprocess.CompletedProcess:
    r = subprocess.run(["bash", *args], capture_output=True, text=True, env={**ENV, "LIPFIT_OUT": str(out), **extra},
                       timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def test_own_data_example_bounds_hold(tmp_path):
    r = _run([str(ROOT / "examples/own-data/run.sh")], tmp_path)
    assert "certified" in r.stderr
    with open(tmp_path / "predictions.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    for row in rows:
        theta, omega = float(row["theta"]), float(row["omega"])
        truth = -9.81 * np.sin(theta) - 0.5 * omega  # the field the measurements came from
        assert abs(float(row["accel"]) - truth) <= float(row["bound"])


def test_own_data_csv_is_what_its_script_makes(tmp_path):
    src = ROOT / "examples/own-data"
    shutil.copy(src / "make_measurements.py", tmp_path)
    subprocess.run([sys.executable, str(tmp_path / "make_measurements.py")], check=True, capture_output=True)
    for name in ("measurements.csv", "query.csv"):
        assert (tmp_path / name).read_bytes() == (src / name).read_bytes()


def test_paper_pipeline_short(tmp_path):
    r = _run([str(ROOT / "examples/paper/run.sh"), "--quick"], tmp_path)
    assert "sup error bound" in r.stdout and "kirszbraun.h5" in r.stdout
    for name in ("p1_error.png", "p1_trajectory.png", "mlp_field_mid.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_paper_pipeline_full_writes_results(tmp_path):
    results = tmp_path / "doc" / "RESULTS.md"
    results.parent.mkdir()
    _run([str(ROOT / "examples/paper/run.sh"), "--full", "--quick"], tmp_path / "out", RESULTS=str(results))
    text = results.read_text()
    for heading in ("## Table I", "## Table II", "## Table III", "## Simulation", "## A-priori bound"):
        assert heading in text
    assert "| not run |" not in text  # every experiment of the paper produced its row
    assert text.count("| mlp_wd_") == 8 and "| p3_spectral_0.1 |" in text
    assert (results.parent / "figs" / "p1_sandwich_error.png").exists()
