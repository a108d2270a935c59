"""Every example runs (short settings): the paper pipeline (short and --full, both --quick), the
own-data example, and RESULTS.md generation."""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import ROOT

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


# The slow tests run in collection order on two workers (--dist worksteal: each takes half of the
# list and an idle one steals from the other's queue, which always keeps its running test and the
# next). The longest (the full pipeline, ~6 min) comes first and the shortest (the resume test)
# second, so the other slow tests, the short pipeline last, end up beside it, not behind it.
@pytest.mark.slow  # a long end-to-end run: make test-slow
def test_paper_pipeline_full_writes_results(tmp_path):
    """`run.sh --full` fits every experiment of the paper from nothing and writes the page; the further
    draws and network seeds (the same fits on other data or seeds: 101 of the 153) keep their committed
    records, as after an earlier run (test_paper_pipeline_full_keeps_recorded_fits fits such rows)."""
    results = tmp_path / "doc" / "RESULTS.md"
    (results.parent / "results").mkdir(parents=True)
    mr = _make_results()
    committed = ROOT / "examples/paper/results"
    replicas = [m for m in mr.MODELS if re.search(r"_(data\d+|seed\d+)$", m)]
    assert len(replicas) == 101
    kept = [m for m in replicas if (committed / f"{m}.json").exists()]  # (a replica not recorded yet is fitted)
    for m in kept:
        for name in (m, f"sim_{m}", f"bound_{m}"):
            if (committed / f"{name}.json").exists():
                shutil.copy(committed / f"{name}.json", results.parent / "results")
    r = _run([str(ROOT / "examples/paper/run.sh"), "--full", "--quick"], tmp_path / "out", RESULTS=str(results))
    assert f"== lipfit sweep: {len(mr.MODELS) - len(kept)} fits" in r.stdout
    text = results.read_text()
    for heading in ("## Table I", "## Table II", "## Table III", "## Simulation", "## A-priori bound"):
        assert heading in text
    assert "| not run |" not in text  # every experiment of the paper produced its row
    table2 = text[text.index("## Table II"):text.index("## Table III")]
    for prefix in ("mlp_wd", "mlp_paper_wd", "mlp_wd_relu", "mlp_paper_wd_relu"):  # both setups, both activations
        assert len(re.findall(rf"^\| {prefix}_\d", table2, re.M)) == 8, prefix
    assert "| p3_spectral_0.1 |" in text
    assert "| p1_sandwich | 0, 2, 3 |" in text and "| kirszbraun | 0, 2, 3 |" in text  # every draw fitted
    assert (results.parent / "figs" / "p1_sandwich_error.png").exists()
    # models (Tables I-III, and the compared rows and Table II, the paper-like setups at three decays, on
    # two more draws and a second network seed), simulations (Table I's networks, Table II with both
    # setups and activations, the simulated network rows of the two more draws and of the network
    # seed), bounds
    records = [p for p in (results.parent / "results").glob("*.json") if not p.name.startswith("theory_")]
    assert len(records) == len(mr.MODELS) + len(mr.SIM_ROWS) + len(mr.BOUNDED) == 153 + (7 + 32 + 10 + 5) + 4
    start = text.index("## Table II over the draws")  # lipfit's setups at every decay, the paper-like ones at
    over_runs = text[start:text.index("\n## ", start)]  # the three decays the claims read
    assert "| mlp_wd_relu_5.0 | 0/0, 2/0, 3/0, 0/1 |" in over_runs
    assert "| mlp_paper_wd_relu_1.0 | 0/0, 2/0, 3/0, 0/1 |" in over_runs and "| mlp_paper_wd_5.0 |" not in over_runs
    # the theory section: the rate and the noise rows at the quick sizes and the sample plan, with its figure
    assert {p.name for p in (results.parent / "results").glob("theory_*.json")} == {
        "theory_rate_midpoint_100.json", "theory_rate_midpoint_300.json", "theory_noise_1_100.json",
        "theory_noise_1_300.json", "theory_plan.json"}
    assert "## Theory" in text and (results.parent / "figs" / "theory_rate.png").exists()
    assert (results.parent / "figs" / "mlp_paper_relu_error.png").exists()
    assert (results.parent / "figs" / "mlp_paper_wd_0.1_field_mid.png").exists()  # Table II's figures are kept
    assert "[error](figs/mlp_wd_5.0_error.png)" in text and "[error](figs/mlp_paper_wd_relu_5.0_error.png)" in text


def _make_results():
    import importlib.util
    spec = importlib.util.spec_from_file_location("make_results", ROOT / "examples/paper/make_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _record(name: str, train_max: float, test_mse: float, cert: float | None, train_mse: float = 1e-8,
            emp: float = 4.0) -> dict:
    row = {"model": f"{name}.h5", "lipschitz": {"certified_upper": cert, "empirical_lower": emp, "data": 4.0},
           "train": {"n": 527, "mse": train_mse, "max": train_max}, "test": {"n": 10000, "mse": test_mse, "max": 0.5}}
    return {"name": name, "certify": row, "fit_seconds": 600, "fits_at_once": 2, "lipfit_version": "0.1.0",
            "machine": "test machine"}


def test_results_page_reports_records_and_marks_the_rest_not_run(tmp_path, capsys):
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    (records / "p1_sandwich.json").write_text(json.dumps(_record("p1_sandwich", 2.5e-4, 1.3e-3, 4.9)))
    (records / "p2_sandwich_0.1.json").write_text(json.dumps(_record("p2_sandwich_0.1", 0.07, 9e-3, 4.4)))
    (records / "p1_orthogonal.json").write_text(json.dumps({**_record("p1_orthogonal", 3e-4, 1.3e-3, 8.0),
                                                             "fit_options": {"seed": 0}, "commit": "c0ffee"}))
    (records / "bound_p1_sandwich.json").write_text(json.dumps(
        {"l_f": 4.9, "l_g": 5.3, "l_g_source": "system", "covering_radius": {"lower": 1.4, "upper": 1.5},
         "sup_error_bound": 0.5, "sup_error_bound_tight": 0.4, "observed_sup_error": 0.6, "machine": "m"}))
    mr.page(records)
    text = capsys.readouterr().out
    assert f"3 of {len(mr.MODELS)} models have been fitted" in text
    assert "1 of 3 records keep the fit's resolved options and the commit it ran at; the other 2 (lipfit 0.1.0)" in text
    p1 = next(line for line in text.splitlines() if line.startswith("| p1_sandwich |"))
    assert "2.5e-04" in p1 and "1.3e-03" in p1 and "1.225" in p1 and "10.0 min" in p1  # 4.9 / 4.0; 600 s
    t2 = text[text.index("## Table II (MLP"):text.index("## Table III")]
    assert t2.count("| mlp_wd_0.5 | not run |") == 1 and "| kirszbraun | not run |" in text
    # p2's test MSE (9e-3 vs 1.4e-3) and train Max (0.07 vs 2e-4) are flagged; p1's are within noise
    assert "**p2_sandwich_0.1**: test MSE 9.0e-03 vs 1.4e-03 (higher); train Max 7.0e-02 vs 2.0e-04 (higher)" in text
    assert "**p1_sandwich**" not in text
    assert "**p1_orthogonal**: Cert. / L_data 2.000 vs 1.333 (higher)" in text  # 8 / 4 vs 5.7713 / 4.3282
    assert "THE BOUND IS VIOLATED" in text  # observed 0.6 > bound 0.5 is never reported as holding


def test_results_page_flags_train_mse_and_checks_the_papers_claims(tmp_path, capsys):
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    recs = {"p1_sandwich": _record("p1_sandwich", 2e-4, 1.2e-3, 4.9, train_mse=1e-9),
            "p2_sandwich_0.1": _record("p2_sandwich_0.1", 0.07, 9e-3, 4.4, train_mse=4e-4),
            "p3_sandwich_0.05": _record("p3_sandwich_0.05", 0.1, 8e-3, 4.2, train_mse=2e-3),
            "mlp": _record("mlp", 1e-5, 0.2, None, emp=40.0), "mlp_paper": _record("mlp_paper", 1e-3, 2e-3, None)}
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    for name, end, peak in (("p1_sandwich", 1e-7, 5e-4), ("mlp", 0.3, 0.5)):
        (records / f"sim_{name}.json").write_text(json.dumps(
            {"n": 500, "t_final": 10.0, "method": "rk4", "dt": 0.01, "mse_end": end, "mse_max": peak,
             "left_domain": 0, "blown_up": 0, "integration_error_estimate": 1e-9, "machine": "m"}))
    mr.page(records)
    text = capsys.readouterr().out
    row = lambda key: next(line for line in text.splitlines() if line.startswith(f"| {key} |"))  # noqa: E731
    assert "4.0e-04 (3.1e-10) ⚑" in row("p2_sandwich_0.1")  # > 100x the paper's train MSE
    assert "⚑" not in row("p1_sandwich")  # 10x
    assert "| 10.000 (17.584) |" in row("mlp")  # Emp. L / L_data (40 / 4) beside the paper's 76.1062 / 4.3282
    # one paragraph per kind of difference, then its rows: P2 and P3 rows are not under one text
    assert text.count("**P2 at a small rho.**") == 1 and text.count("**P3 at a small rho.**") == 1
    p2_at = text.index("**P2 at a small rho.**")
    assert text.index("- **p2_sandwich_0.1**") > p2_at and "train MSE 4.0e-04 vs 3.1e-10 (higher ⚑)" in text
    claims = text[text.index("## The paper's claims, checked"):]
    line = lambda start: next(ln for ln in claims.splitlines() if start in ln)  # noqa: E731
    # mlp 0.2 / 1.2e-3 = 167x (larger), mlp_paper 2e-3 / 1.2e-3 = 1.7x (not): partly
    assert "**partly holds**" in line("The test error of the MLP")
    assert "**holds**" in line("remains below 1e-3")  # P1: peak 5e-4, end 1e-7
    assert "**holds**" in line("quickly increases to 0.1")  # mlp ends at 0.3
    assert "P1 achieves" not in claims  # needs the P1, P2 and P3 rows at rho = 0.1; p3_sandwich_0.1 is not run
    assert "integration error (estimate, against a dt/2 solve) 1.0e-09" in text


def test_results_page_summarises_the_draws_and_both_weight_decay_setups(tmp_path, capsys):
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    recs = {"p1_sandwich": _record("p1_sandwich", 1e-4, 1e-3, 4.8),
            "p1_sandwich_data2": _record("p1_sandwich_data2", 3e-4, 2e-3, 5.2),
            "p1_sandwich_data3": _record("p1_sandwich_data3", 2e-4, 3e-3, 5.0),
            "mlp_paper": _record("mlp_paper", 1e-3, 2e-2, None),
            "mlp_paper_data2": _record("mlp_paper_data2", 1e-3, 5e-3, None)}
    # the paper-like Table II: the decay lowers the test error and Emp. L; lipfit's: it raises both
    for k, (t_p, e_p, t_l, e_l) in {"0.001": (2e-2, 20.0, 5e-4, 6.0), "0.01": (1e-2, 12.0, 6e-4, 6.1),
                                    "0.1": (3e-3, 6.0, 9e-4, 6.3)}.items():
        recs[f"mlp_paper_wd_{k}"] = _record(f"mlp_paper_wd_{k}", 1e-3, t_p, None, emp=e_p)
        recs[f"mlp_wd_{k}"] = _record(f"mlp_wd_{k}", 1e-3, t_l, None, emp=e_l)
        # ReLU, paper-like: the decay lowers the test error but not Emp. L (partly); lipfit's: no rows
        recs[f"mlp_paper_wd_relu_{k}"] = _record(f"mlp_paper_wd_relu_{k}", 1e-3, t_p, None, emp=e_l)
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    ends = (("p1_sandwich", 1e-8), ("p1_sandwich_data3", 3e-8), ("mlp_paper", 0.3), ("mlp_paper_wd_0.1", 1e-8))
    for name, end in ends:
        (records / f"sim_{name}.json").write_text(json.dumps(
            {"n": 500, "t_final": 10.0, "method": "rk4", "dt": 0.01, "mse_end": end, "mse_max": 1e-3,
             "left_domain": 0, "blown_up": 0, "integration_error_estimate": 1e-9, "machine": "m"}))
    mr.page(records)
    text = capsys.readouterr().out
    row = lambda key, after: next(ln for ln in text[text.index(after):].splitlines()  # noqa: E731
                                  if ln.startswith(f"| {key} |"))
    draws = "## The compared rows over three draws"
    # mean [min, max] over the draws; the certificate as a ratio to each draw's L_data (4.0)
    # (the simulations: draws 0 and 3 only)
    assert row("p1_sandwich", draws) == (
        "| p1_sandwich | 0, 2, 3 | 4.000 [4.000, 4.000] | 1.0e-08 [1.0e-08, 1.0e-08] | "
        "2.0e-04 [1.0e-04, 3.0e-04] | 2.0e-03 [1.0e-03, 3.0e-03] | 1.000 [1.000, 1.000] | "
        "1.250 [1.200, 1.300] | 1.0e-03 [1.0e-03, 1.0e-03] | 2.0e-08 [1.0e-08, 3.0e-08] |")
    assert row("kirszbraun", draws) == "| kirszbraun | not run | | | | | | | | |"
    assert row("mlp_paper", draws).split(" | ")[1] == "0, 2"
    claims = text[text.index("## The paper's claims, checked"):]
    line = lambda start: next(ln for ln in claims.splitlines() if start in ln)  # noqa: E731
    assert "**holds**" in line("Table II (the paper-like setup, tanh)")
    assert "**does not hold**" in line("Table II (lipfit's MLP setup, tanh)")
    assert "**partly holds**" in line("Table II (the paper-like setup, ReLU)")
    assert "Table II (lipfit's MLP setup, ReLU)" not in claims  # nothing to judge without its rows
    # mlp_paper / P1 per run: data seed 0 20x, data seed 2 2.5x (network seed 0)
    over = line("Over the data draws")
    assert "**partly holds**" in over and "data 0, net 0: 20, data 2, net 0: 2.5" in over
    # the interpolating MLP (mlp_paper) ends above 0.1; the weight-decay one is reported, not judged
    drift = line("Figs. 2-3")
    assert "**holds**" in drift and "mlp_paper: largest 1.0e-03, at 10 s 3.0e-01" in drift
    assert "1 Table II MLPs, not in the verdict (weight decay): largest MSE at 10 s 1.0e-08 (mlp_paper_wd_0.1)" in drift
    # the further draws' LipNet simulations are judged with Table I's
    assert "1 further draws and seeds: largest MSE at 10 s 3.0e-08 (p1_sandwich_data3)" in line("Fig. 2,")
    assert "| mlp_paper_wd_0.1 | rk4, dt = 0.01 | 1.0e-03 | 1.0e-08 | 0 | 0 | 1.0e-09 | – |" in text


def test_results_page_judges_table_ii_and_iii_run_by_run(tmp_path, capsys):
    """Table II's and Table III's claims over every recorded run (data seed, network seed): a trend
    that holds on draw 0 and fails on draw 2 is 'partly', P1 is compared with the decays of its own
    run, and a spectral row is set against the Sandwich row of the same method and run."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    recs = {"p1_sandwich": _record("p1_sandwich", 1e-4, 1.0e-3, 4.8, train_mse=1e-9),
            "p1_sandwich_data2": _record("p1_sandwich_data2", 1e-4, 1.0e-2, 4.8, train_mse=1e-9)}
    # the paper-like setup: on draw 0 the decay lowers the test MSE (2e-2 -> 1e-3) and Emp. L (20 -> 6),
    # on draw 2 it raises both; the train MSE grows 1e4x on draw 0 and 10x on draw 2
    for suffix, rows in (("", {"0.001": (1e-8, 2e-2, 20.0), "0.01": (1e-7, 1e-2, 12.0), "1.0": (1e-4, 1e-3, 6.0)}),
                         ("_data2", {"0.001": (1e-8, 1e-3, 6.0), "0.01": (1e-8, 2e-3, 7.0), "1.0": (1e-7, 3e-3, 8.0)})):
        for w, (mse, test, emp) in rows.items():
            name = f"mlp_paper_wd_{w}{suffix}"
            recs[name] = _record(name, 1e-3, test, None, train_mse=mse, emp=emp)
    # Table III on draw 0 and network seed 1: spectral P2 fits 100x worse than Sandwich P2 on seed 1
    # only; orthogonal P1 second on draw 0, last by its certificate on seed 1 (7.0 above spectral's 6.0)
    for name, cert, mse in (("p1_orthogonal", 5.0, 1e-8), ("p1_spectral", 6.0, 1e-6), ("p1_sandwich_seed1", 4.8, 1e-9),
                            ("p1_orthogonal_seed1", 7.0, 1e-8), ("p1_spectral_seed1", 6.0, 1e-6),
                            ("p2_sandwich_0.1", 4.4, 1e-6), ("p2_spectral_0.1", 4.4, 2e-6),
                            ("p2_sandwich_0.1_seed1", 4.4, 1e-6), ("p2_spectral_0.1_seed1", 4.4, 1e-4)):
        recs[name] = _record(name, 1e-3, 1e-3, cert, train_mse=mse)
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    mr.page(records)
    text = capsys.readouterr().out
    summary = text[text.index("## Summary: the paper's claims"):text.index("## Table I")]
    row = lambda start: next(line for line in summary.splitlines() if start in line)  # noqa: E731
    trend = row("Table II (the paper-like setup, tanh): weight decay lowers")
    assert "**partly holds**" in trend and "2 of 4 readings (test MSE, Emp. L) over 2 runs" in trend
    cost = row("Table II (the paper-like setup, tanh): weight decay costs")
    assert "**partly holds**" in cost and "over 2 runs" in cost  # 1e4x on draw 0, 10x on draw 2
    # P1 1.0e-3 within 1.5x of draw 0's best decay (1e-3), 1.0e-2 not within draw 2's (1e-3)
    assert "1 of 2 (Table II setup, run) pairs" in row("needs a validation set")
    # Sandwich first on both runs: P1's Cert. and train MSE, P2's train MSE (2 runs x 3 readings)
    assert "**holds**" in row("tightest bounds") and "6 of 6" in row("tightest bounds")
    assert "**partly holds**" in row("closely followed") and "3 of 4" in row("closely followed")
    # the reading that breaks the order is named, ranked (certificates / L_data = 4.0)
    assert "not on data 0, net 1, P1 Cert. / L_data sandwich 1.200 < spectral 1.500 < orthogonal 1.750" in \
        row("closely followed")
    spectral = row("spectral layers are significantly worse")
    assert "**partly holds**" in spectral and "3 of 4 (method, run) pairs" in spectral
    claims = text[text.index("## The paper's claims, checked"):]
    assert "P2 data 0, net 1 train MSE 1.0e-04 vs 1.0e-06, Cert. 1.00x" in claims
    assert "data 2, net 0 (wd 0.001, 0.01, 1.0): best test MSE 1.0e-03 and 3.0e-03" in claims  # fewer than 8 decays
    # the Table II runs table: the decay's rows over draws 0 and 2
    assert next(ln for ln in text.splitlines() if ln.startswith("| mlp_paper_wd_0.001 | 0/0, 2/0 |"))


def test_results_record_takes_the_last_fit_time_and_the_provenance(tmp_path):
    import json

    import h5py
    mr = _make_results()
    (tmp_path / "fit_times.tsv").write_text("p1_sandwich\t900\nmlp\t30\t2\np1_sandwich\t700\t2\n")
    with h5py.File(tmp_path / "p1_sandwich.h5", "w") as f:
        f.create_group("provenance").attrs.update({"argv": json.dumps(["lipfit", "fit"]),
                                                   "lipfit_version": json.dumps("9.9.9")})
    certify = tmp_path / "c.json"
    certify.write_text(json.dumps([_record("p1_sandwich", 1e-4, 1e-3, 5.0)["certify"]]))
    rec = mr.record(tmp_path, "p1_sandwich", certify)
    assert (rec["fit_seconds"], rec["fits_at_once"]) == (700, 2)
    assert rec["lipfit_version"] == "9.9.9" and rec["fit_argv"] == ["lipfit", "fit"]
    assert rec["certify"]["train"]["max"] == 1e-4


def test_sweep_collect_links_models_and_keeps_the_sweeps_certificates(tmp_path):
    import json
    sweep = tmp_path / "sweep"
    (sweep / "records").mkdir(parents=True)
    (sweep / "m.h5").write_bytes(b"model")
    row = _record("p1_sandwich", 1e-4, 1e-3, 5.0)["certify"]
    (sweep / "records" / "p1_sandwich.json").write_text(json.dumps(
        {"task": "p1_sandwich", "model": str(sweep / "m.h5"), "fit_seconds": 61.6, "status": "done",
         "certify": {**row, "model": "p1_sandwich"}}))
    (sweep / "records" / "mlp.json").write_text(json.dumps({"task": "mlp", "status": "failed"}))
    subprocess.run([sys.executable, str(ROOT / "examples/paper/sweep_io.py"), "collect", str(sweep), str(tmp_path),
                    "2"], check=True)
    assert (tmp_path / "p1_sandwich.h5").read_bytes() == b"model" and not (tmp_path / "mlp.h5").exists()
    assert json.loads((tmp_path / "certify_p1_sandwich.json").read_text()) == [row]  # named like the CLI's
    assert (tmp_path / "fit_times.tsv").read_text() == "p1_sandwich\t62\t2\n"


@pytest.mark.slow
def test_paper_pipeline_full_keeps_recorded_fits(tmp_path):
    """A fresh clone (no out/full) with committed records fits only what is not recorded."""
    doc = tmp_path / "doc"
    (doc / "results").mkdir(parents=True)
    committed = ROOT / "examples/paper/results"
    # these records are left out, so these fits run (and any experiment not recorded yet)
    fitted = {"p1_orthogonal", "mlp", "mlp_wd_relu_0.1", "p3_sandwich_0.1_data2"}
    fitted |= {m for m in _make_results().MODELS if not (committed / f"{m}.json").exists()}
    kept = [p.stem for p in committed.glob("*.json") if p.stem.removeprefix("sim_") not in fitted]
    for name in kept:
        shutil.copy(committed / f"{name}.json", doc / "results")
    out = tmp_path / "out"
    r = _run([str(ROOT / "examples/paper/run.sh"), "--full", "--quick"], out, RESULTS=str(doc / "RESULTS.md"))
    assert "== p1_sandwich: recorded by an earlier run" in r.stdout
    assert not (out / "p1_sandwich.h5").exists() and not (out / "p2_orthogonal_0.1.h5").exists()
    models = [p.stem for p in out.glob("*.h5") if not p.stem.startswith(("data", "test", "traj_"))]
    assert sorted(models) == sorted(fitted)
    for name in kept:  # records of earlier runs are left as they were
        assert (doc / "results" / f"{name}.json").read_bytes() == \
            (committed / f"{name}.json").read_bytes()
    text = (doc / "RESULTS.md").read_text()
    assert f"All {len(_make_results().MODELS)} models were fitted." in text and "| not run |" not in text
    # a further draw's network is simulated (a fresh record), its figures not kept beside the page
    assert "sim_p3_sandwich_0.1_data2" not in kept and (doc / "results" / "sim_p3_sandwich_0.1_data2.json").exists()
    assert not list((doc / "figs").glob("*_data2*"))
    assert "## Theorem 2 for the LipNet rows" in text and "## Proposition 1: the simulation error" in text


@pytest.mark.slow
def test_trajectories_example_certifies_against_held_out_measurements(tmp_path):
    r = _run([str(ROOT / "examples/trajectories/run.sh")], tmp_path)
    assert "l_g = 1.2808 given" in r.stderr and "midpoint eps=data" in r.stdout
    import json

    against = json.loads((tmp_path / "against.json").read_text())
    assert against["bound"]["certified"], against["bound"]["not_certified_because"]
    assert len(against["trajectories"]) == 4 and all(t["bound_holds"] for t in against["trajectories"])
    assert against["max_error"] < 0.5  # the learned field tracks the held-out pendulum over 10 s
    bound = json.loads((tmp_path / "bound.json").read_text())
    assert bound["certified"] and bound["l_g_source"] == "user"
    assert (tmp_path / "against_against.png").stat().st_size > 0


def test_trajectories_csvs_are_what_their_script_makes(tmp_path):
    src = ROOT / "examples/trajectories"
    shutil.copy(src / "make_trajectories.py", tmp_path)
    subprocess.run([sys.executable, str(tmp_path / "make_trajectories.py")], check=True, capture_output=True)
    for name in ("lab.csv", "held_out.csv"):
        assert (tmp_path / name).read_bytes() == (src / name).read_bytes()


def test_results_page_judges_p1_over_every_draw_and_opens_with_the_claims(tmp_path, capsys):
    """P1 best on draw 0 but beaten by P3 on draw 2: 'partly', from the draws; Table III judged on
    the certificate and the training fit (the paper's spectral row wins on test MSE); the minutes
    in the text come from the records' fit times."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    recs = {"p1_sandwich": _record("p1_sandwich", 1e-4, 1.2e-3, 4.8, train_mse=1e-9),
            "p2_sandwich_0.1": _record("p2_sandwich_0.1", 1e-3, 1.5e-3, 4.4),
            "p3_sandwich_0.1": _record("p3_sandwich_0.1", 1e-3, 1.4e-3, 4.4),
            "p1_sandwich_data2": _record("p1_sandwich_data2", 1e-4, 1.6e-3, 4.8),
            "p3_sandwich_0.1_data2": _record("p3_sandwich_0.1_data2", 1e-3, 1.1e-3, 4.4),
            "p1_sandwich_seed1": _record("p1_sandwich_seed1", 1e-4, 1.0e-3, 4.9, train_mse=1e-9),
            "p3_sandwich_0.1_seed1": _record("p3_sandwich_0.1_seed1", 1e-3, 1.3e-3, 4.4),
            "p1_orthogonal_seed1": _record("p1_orthogonal_seed1", 1e-4, 1.5e-3, 5.2, train_mse=2e-9),
            "p1_orthogonal": _record("p1_orthogonal", 1e-4, 1.5e-3, 6.0, train_mse=2e-9),
            "p1_spectral": _record("p1_spectral", 1e-3, 2e-4, 7.0, train_mse=2e-5),
            "p2_sandwich_0.05": {**_record("p2_sandwich_0.05", 0.05, 9e-3, 4.2), "fit_seconds": 720},
            "mlp": _record("mlp", 1e-5, 0.2, None, emp=40.0), "mlp_relu": _record("mlp_relu", 5e-3, 0.1, None)}
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    for name, end in (("mlp", 0.3), ("mlp_relu", 1e-6)):
        (records / f"sim_{name}.json").write_text(json.dumps(
            {"n": 500, "t_final": 10.0, "method": "rk4", "dt": 0.01, "mse_end": end, "mse_max": 0.5,
             "left_domain": 0, "blown_up": 0, "integration_error_estimate": 1e-9, "machine": "m"}))
    mr.page(records)
    text = capsys.readouterr().out
    summary = text[text.index("## Summary: the paper's claims"):text.index("## Table I")]
    p1 = next(line for line in summary.splitlines() if "P1 achieves" in line)
    # won on (data 0, net 0) and (data 0, net 1), lost on (data 2, net 0); P2 in one run only
    assert "**partly holds**" in p1 and "2 of 3 runs" in p1 and "(1 run)" in p1
    tight = next(line for line in summary.splitlines() if "tightest bounds" in line)
    # data 0 net 0: P1's Cert. and train MSE (three layers); data 0 net 1: both (Sandwich 4.9 < Orthogonal 5.2)
    assert "**holds**" in tight and "4 of 4" in tight and "2 runs" in tight
    seeds = text[text.index("## The compared rows over network seeds"):]
    line = next(line for line in seeds.splitlines() if line.startswith("| p1_sandwich | 0, 1 |"))
    assert "| 1.1e-03 [1.0e-03, 1.2e-03] |" in line  # the test MSE over network seeds 0 and 1
    assert "**holds**" in next(line for line in summary.splitlines() if "closely followed" in line)
    assert "12.0 min here" in text  # p2_sandwich_0.05's 720 s, not a typed figure
    row = lambda start: next(line for line in summary.splitlines() if start in line)  # noqa: E731
    assert "**partly holds**" in row("both interpolate")  # mlp_relu's train Max 5e-3 > 1e-3
    assert "**partly holds**" in row("different equilibrium")  # mlp ends at 0.3, mlp_relu at 1e-6


def test_results_page_theory_section_from_its_records(tmp_path, capsys):
    """The rate table and verdict, the plan and the Kirszbraun explanation come from theory.py's records."""
    import json
    mr = _make_results()
    pt = sys.modules["page_theory"]  # make_results' sections (its folder is on the path once it is loaded)
    records = tmp_path / "results"
    records.mkdir()
    for n, cor in ((100, 20.0), (10_000, 20.0 * (pt.rate_shape(10_000) / pt.rate_shape(100)))):
        (records / f"theory_rate_midpoint_{n}.json").write_text(json.dumps(
            {"n": n, "method": "midpoint", "lipschitz_data": 4.0, "l_f": 4.1, "covering_radius": {"upper": 1.0},
             "corollary_1": cor, "theorem_3": 2 * cor, "observed_sup_error": cor / 3, "seconds": 1}))
    (records / "theory_explain.json").write_text(json.dumps(
        {"distance_quartiles": [0, 0.5, 1, 1.5, 2], "step": 1e-3,
         "models": {name: {"test_mse": m, "mse_by_distance_quartile": [m / 2, m, m, 2 * m], "certified": 4.4,
                           "lipschitz_data": 4.0, "slope_error_rms": s, "slope_rms": 1.0, "true_slope_rms": 1.0}
                    for name, m, s in (("kirszbraun", 0.2, 1.4), ("p1", 1e-3, 0.05))}}))
    (records / "theory_theorem1.json").write_text(json.dumps(
        {"lipschitz_data": 4.1, "l_f": 4.1, "l_g": 5.3, "covering_radius": {"upper": 1.5}, "bound": 14.2,
         "certified": True, "observed_sup_error": 3.0}))
    mr.page(records)
    text = capsys.readouterr().out
    theory = text[text.index("## Theory"):]
    assert "(L_data + l_g) h = (4.1000 + 5.3000) x 1.5000" in theory
    assert "14.200 (certified); observed 3.000: the bound holds" in theory
    assert "falls like N^-0.283, the theorem's shape like N^-0.283" in theory and "**holds** here" in theory
    assert "test MSE is 200–200x P1's" in theory and "off by 1.40 against P1's 0.050 (28x" in theory
    assert "| Theorem 3: the sup error bound shrinks" in text


def test_figure_titles_tell_the_mlp_setups_apart():
    """The four MLP setups of the paper run (tanh/ReLU, lipfit's/the paper-like float32 one) get four
    different titles; a decayed one names its decay."""
    import lipfit
    from lipfit.render.simulation_figures import setup_label

    ds = lipfit.sample(str(ROOT / "examples/box.yaml"), n=40, seed=0)
    preset = str(ROOT / "examples/presets/mlp-paper.yaml")
    labels = {setup_label(lipfit.fit(ds, method="mse", width=4, depth=1, seed=0, **kw).record)
              for kw in ({"steps": 5}, {"steps": 5, "activation": "relu"}, {"config": preset, "inner": 5},
                         {"config": preset, "inner": 5, "activation": "relu"})}
    assert len(labels) == 4, labels
    assert "wd 0.1" in setup_label(lipfit.fit(ds, method="mse", width=4, depth=1, steps=5, weight_decay=0.1).record)


def test_a_record_keeps_the_resolved_options_and_the_commit(tmp_path):
    """A model's record carries what produced it: the fit's resolved options and seed (from the
    model file's provenance) and the commit of the checkout."""
    import json

    import lipfit
    from lipfit.fitting.record import write_model

    ds = lipfit.sample(str(ROOT / "examples/box.yaml"), n=30, seed=0)
    rec = lipfit.fit(ds, method="midpoint", lipschitz=9.0).record
    write_model(str(tmp_path / "m.h5"), rec, {"command": "fit", "options": {"method": "midpoint", "lipschitz": 9.0},
                                              "seed": None, "argv": ["lipfit", "fit"]})
    (tmp_path / "certify_m.json").write_text(json.dumps({"model": "m.h5"}))
    (tmp_path / "results").mkdir()
    subprocess.run([sys.executable, str(ROOT / "examples/paper/make_results.py"), "record", str(tmp_path),
                    str(tmp_path / "results"), "m"], check=True)
    assert [p.name for p in (tmp_path / "results").iterdir()] == ["m.json"]  # written whole, nothing left beside
    out = json.loads((tmp_path / "results" / "m.json").read_text())
    assert out["fit_options"] == {"method": "midpoint", "lipschitz": 9.0}
    assert out["commit"] is None or len(out["commit"]) == 40


def _lipnet_records(records, rows) -> None:
    import json
    for name, (train_max, test_max, cert) in rows.items():
        rec = _record(name, train_max, 1e-3, cert)
        rec["certify"]["test"]["max"] = test_max
        (records / f"{name}.json").write_text(json.dumps(rec))


def test_results_page_theorem2_from_the_records_and_a_violation_flagged(tmp_path, capsys):
    """Theorem 2's (2 l_g + rho) h + 2 eps with rho = Cert. - L_data, eps the train Max, h and l_g
    from draw 0's bound record; a test Max above it is reported as a violation, never as holding."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    # cert 4.8 on L_data 4.0: rho 0.8; (2 x 5.3 + 0.8) x 1.5 + 2e-4 = 17.1002; Corollary 1 (5.3 + 4.8) x 1.5 + 1e-4
    _lipnet_records(records, {"p1_sandwich": (1e-4, 0.3, 4.8), "p3_sandwich_0.1": (1e-3, 0.4, 4.4)})
    (records / "bound_p1_sandwich.json").write_text(json.dumps(
        {"l_f": 4.8, "l_g": 5.3, "l_g_source": "system", "covering_radius": {"lower": 1.4, "upper": 1.5},
         "sup_error_bound": 15.2, "sup_error_bound_tight": 15.1, "observed_sup_error": 0.4, "machine": "m"}))
    mr.page(records)
    text = capsys.readouterr().out
    section = text[text.index("## Theorem 2 for the LipNet rows"):]
    assert "| p1_sandwich | 0.8000 (0.200) | 1.0e-04 | 15.150 | 17.100 | 0.300 | 57.0 |" in section
    assert "**holds** here for 2 of 2 rows" in section
    _lipnet_records(records, {"p3_sandwich_0.1": (1e-3, 99.0, 4.4)})  # an observed error above the bound
    mr.page(records)
    text = capsys.readouterr().out
    assert "**does not hold** here for 1 of 2 rows" in text and "THE BOUND IS VIOLATED" in text


def _bound_with_simulation(contraction: list[float], certified: bool) -> dict:
    t = [float(i) for i in range(11)]
    why = None if certified else "learned trajectories that start in D stay in D: violated (at a face)"
    return {"l_f": 4.8, "l_g": 5.3, "l_g_source": "system", "covering_radius": {"lower": 1.4, "upper": 1.5},
            "sup_error_bound": 15.2, "sup_error_bound_tight": 15.1, "observed_sup_error": 0.4, "machine": "m",
            "simulation": {"t": t, "delta": 15.2, "empirical": [v / 10 for v in contraction], "curves": {
                "contraction": {"values": contraction, "certified": certified, "not_certified_because": why},
                "gronwall": {"values": [10.0 ** i for i in range(11)], "certified": True,
                             "not_certified_because": None}}}}


def test_results_page_proposition1_judges_the_observed_error_against_certified_curves(tmp_path, capsys):
    """Proposition 1's verdict: holds when the contraction curve is certified and above the observed
    error at every time; partly when D's invariance under the learned field is not proven; a
    certified curve below the observed error is a violation."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    sim = {"t": [i / 100 for i in range(1001)], "mse": [1e-4] * 1001, "max": [i / 1000 for i in range(1001)],
           "n": 500, "method": "rk4", "dt": 0.01, "left_domain": 0, "blown_up": 0, "integration": {}}
    rec = mr.record_simulation(sim)
    assert rec["max_error"]["t"] == [float(i) for i in range(11)]  # bound's grid, from 1,001 output times
    assert rec["max_error"]["max"] == [i / 10 for i in range(11)]
    (records / "sim_p1_sandwich_seed1.json").write_text(json.dumps(rec))
    cases = (([0.0] + [5.0] * 10, True, "**holds**"), ([0.0] + [5.0] * 10, False, "**partly holds**"),
             ([0.0] + [0.5] * 10, True, "**does not hold**"))  # 0.5 < the observed 0.6 at t = 6
    for curve, certified, word in cases:
        (records / "bound_p1_sandwich_seed1.json").write_text(json.dumps(_bound_with_simulation(curve, certified)))
        mr.page(records)
        text = capsys.readouterr().out
        summary = text[text.index("## Summary"):text.index("## Table I")]
        assert word in next(line for line in summary.splitlines() if "Proposition 1" in line)
        section = text[text.index("## Proposition 1"):]
        assert "| 6 | 6.00e-01 | 5 | 1e+06 | 0.5 |" in section or not certified or word == "**does not hold**"
        assert ("THE BOUND IS VIOLATED" in section) == (word == "**does not hold**")


def test_results_page_texts_take_their_figures_from_the_records(tmp_path, capsys):
    """The explanations' figures come from the records: a placeholder's span over the named rows,
    the paper's figure from its table, the network seeds' spread against the paper's certificate and
    what three times the budget did; no placeholder is left on the page."""
    import json
    mr = _make_results()
    recs = {"mlp": _record("mlp", 1e-5, 0.2, None, train_mse=3.3e-12),
            "mlp_wd_0.001": _record("mlp_wd_0.001", 1e-2, 1e-2, None, train_mse=2.0e-4),
            "mlp_wd_0.1": _record("mlp_wd_0.1", 1e-2, 1e-2, None, train_mse=4.0e-4),
            "mlp_wd_5.0": _record("mlp_wd_5.0", 1e-2, 1e-2, None, train_mse=9.0e-2),
            "p1_orthogonal": _record("p1_orthogonal", 1e-4, 1.5e-3, 6.0),
            "p1_orthogonal_seed1": _record("p1_orthogonal_seed1", 1e-4, 1.5e-3, 5.0),
            "p3_sandwich_0": _record("p3_sandwich_0", 4e-2, 3e-3, 4.0),
            "p3_sandwich_0_long": {**_record("p3_sandwich_0_long", 4e-3, 3e-3, 4.0), "fit_seconds": 1800}}
    fill = lambda text: mr._fill(text, recs, {**mr.PAPER_T1, **mr.T2_ALL, **mr.PAPER_T3})  # noqa: E731
    assert fill("{train_mse:mlp} vs {paper_train_mse:mlp}") == "3.3e-12 vs 1.0e-09"
    assert fill("{train_mse:mlp_wd@0.001-0.1}") == "2.0e-04–4.0e-04"  # wd 5.0 is outside the span
    assert fill("{emp:p1_orthogonal}") == "1.00"  # Emp. L 4.0 / L_data 4.0
    seeds = fill("{seeds:p1_orthogonal}")  # 5.0 / 4 and 6.0 / 4 against the paper's 5.7713 / 4.3282 = 1.333
    assert "end at Cert. / L_data 1.500, 1.250 against the paper's 1.333" in seeds and "lies inside" in seeds
    longer = fill("{longer:p3_sandwich_0}")
    assert "30.0 min" in longer and "from 4.0e-02 to 4.0e-03 (paper 1.4e-02)" in longer and "is a cause" in longer
    records = tmp_path / "results"
    records.mkdir()
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    mr.page(records)
    text = capsys.readouterr().out
    assert "with three times the main phase" in text  # p3_sandwich_0 differs from the paper: its paragraph
    assert "| p3_sandwich_0_long | 3x main phase | 1.0e-08 | 4.0e-03 |" in text
    import re
    assert not re.search(r"\{\w+(:[^}]*)?\}", text), re.search(r"\{\w+(:[^}]*)?\}", text)


def test_full_sh_fits_exactly_the_models_the_page_lists():
    """full.sh's experiments and make_results.py's MODELS name the same models, so every row the
    page marks *not run* is one `make full` fits, and every fit gets a row."""
    script = ROOT / "examples/paper/full.sh"
    lists = r'/^listed() /p;/^[a-z_]*="$(listed /p;/^experiments() {/,/^}/p;/^replicate() {/,/^}/p'
    listed = subprocess.run(
        ["bash", "-c", f"here={script.parent} preset=/p.yaml; eval \"$(sed -n '{lists}' {script})\"; "
                       "experiments | cut -d' ' -f1"],
        capture_output=True, text=True, check=True, env=ENV).stdout.split()
    assert len(listed) == len(set(listed))
    assert set(listed) == set(_make_results().MODELS)


def test_results_page_judges_the_validation_claim_against_each_decay_setup(tmp_path, capsys):
    """P1 (no hyperparameter) against the best weight decay of each Table II setup with three or
    more recorded decays: within a factor 1.5 holds, beaten by more is reported, not hidden."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    recs = {"p1_sandwich": _record("p1_sandwich", 1e-4, 1.2e-3, 4.8),
            **{f"mlp_wd_{w}": _record(f"mlp_wd_{w}", 1e-2, m, None) for w, m in (("0.001", 0.2), ("0.1", 1.5e-3),
                                                                                 ("5.0", 0.05))},
            **{f"mlp_paper_wd_{w}": _record(f"mlp_paper_wd_{w}", 1e-2, m, None)
               for w, m in (("0.001", 0.2), ("0.1", 4e-4), ("5.0", 0.05))}}
    for name, rec in recs.items():
        (records / f"{name}.json").write_text(json.dumps(rec))
    mr.page(records)
    line = next(x for x in capsys.readouterr().out.splitlines() if "needs a validation set" in x)
    # 1.2e-3 <= 1.5 x 1.5e-3 (lipfit's setup), > 1.5 x 4e-4 (the paper-like one)
    assert "**partly holds**" in line and "1 of 2 (Table II setup, run) pairs" in line


def test_results_page_noise_against_data_from_theory_records(tmp_path, capsys):
    """Theorem 2's noise reading from theory.py's records: the noisy observed error's gain from N
    against the noiseless one at the same N, and the noise's cost at the smallest and largest N."""
    import json
    mr = _make_results()
    records = tmp_path / "results"
    records.mkdir()
    for n, clean, noisy in ((100, 6.0, 6.6), (10_000, 2.0, 3.0)):
        base = {"n": n, "method": "midpoint", "lipschitz_data": 4.0, "l_f": 4.1, "covering_radius": {"upper": 1.0},
                "corollary_1": 20.0, "theorem_3": 30.0, "seconds": 1}
        (records / f"theory_rate_midpoint_{n}.json").write_text(json.dumps({**base, "observed_sup_error": clean}))
        noise = {**base, "noise": 1.0, "observed_sup_error": noisy}
        (records / f"theory_noise_1_{n}.json").write_text(json.dumps(noise))
    mr.page(records)
    text = capsys.readouterr().out
    # gains 6.6 / 3.0 = 2.20x against 3.00x; costs 1.10x at N = 100 and 1.50x at N = 10,000
    assert "falls 2.20x with noise against 3.00x without; the noise costs 1.10x at N = 100 and 1.50x" in text
    row = next(line for line in text.splitlines() if line.startswith("| more data gives limited gains"))
    assert "**holds**" in row


def test_a_bound_record_keeps_the_simulation_curves_and_why_one_is_not_certified():
    """record-bound keeps Corollary 1's figures, Theorem 2's epsilon and each simulation curve with
    its certification and reason, and the observed-delta curve, from `bound --check --json`."""
    mr = _make_results()
    curve = lambda ok: {"values": [0.0, 1.0, 2.0], "certified": ok, "assumptions": [{"key": "l_f"}],  # noqa: E731
                        "not_certified_because": None if ok else "learned trajectories leave D"}
    b = {"l_f": 4.8, "l_g": 5.3, "l_g_source": "system", "covering_radius": {"lower": 1.4, "upper": 1.5},
         "sup_error_bound": 15.2, "sup_error_bound_tight": 15.1, "sup_error_bound_data": {"upper": 10.5},
         "train_residual": 1e-4, "evaluation_error": 2e-12, "check": {"observed_sup_error": 0.4},
         "simulation": {"t": [0.0, 5.0, 10.0], "delta": 10.5, "curves": {"gronwall": curve(True),
                                                                        "contraction": curve(False)},
                        "empirical_delta": {"delta": 0.4, "minimum": [0.0, 0.1, 0.2]}}}
    rec = mr.record_bound(b)
    assert rec["sup_error_bound_data"] == 10.5 and rec["train_residual"] == 1e-4
    assert rec["simulation"]["curves"]["contraction"] == {
        "values": [0.0, 1.0, 2.0], "certified": False, "not_certified_because": "learned trajectories leave D"}
    assert rec["simulation"]["empirical"] == [0.0, 0.1, 0.2] and rec["simulation"]["delta"] == 10.5


@pytest.mark.slow  # after the full pipeline's tests: see the note above them
def test_paper_pipeline_short(tmp_path):
    r = _run([str(ROOT / "examples/paper/run.sh"), "--quick"], tmp_path)
    assert "sup error bound" in r.stdout and "kirszbraun.h5" in r.stdout and "p1_exact.h5" in r.stdout
    for name in ("p1_error.png", "p1_trajectory.png", "mlp_field_mid.png"):
        assert (tmp_path / "figs" / name).stat().st_size > 10_000
