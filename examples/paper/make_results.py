"""Write RESULTS.md: lipfit's measured numbers beside the paper's (Tables I-III, Figs. 2-4).

Usage (called by report.sh):
    python make_results.py record OUT RESULTS_DIR NAME...     (RESULTS_DIR/NAME.json from OUT/certify_NAME.json)
    python make_results.py record-simulation SIM_JSON > results/sim_NAME.json
    python make_results.py record-bound BOUND_JSON > results/bound_NAME.json
    python make_results.py page RESULTS_DIR > RESULTS.md
    python make_results.py names LIST    (one item a line; LIST: models, plotted, simulated, bounded,
                                          decays, paper-like-decays, draws, net-seeds)

The page's parts: page_rows.py (the paper's rows and the experiments: which rows, on which draws and
network seeds), page_claims.py (the verdicts on the paper's claims), page_theory.py (the theory
sections); this file records the runs and writes the tables and the explanations of the differences.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import platform
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # this folder's page sections, run or imported
from page_claims import claims, summary_table  # noqa: E402
from page_rows import (  # noqa: E402
    BOUNDED,
    DRAW_ROWS,
    DRAWN,
    DRAWS,
    LONG_ROWS,
    MODELS,
    NET_SEEDS,
    PAPER_L_DATA,
    PAPER_LIKE_DECAYS,
    PAPER_T1,
    PAPER_T2,
    PAPER_T3,
    PLOTTED,
    SEEDED,
    SIM_ROWS,
    SIMULATED,
    T2_ALL,
    T2_REPLICATED,
    T2_ROWS,
    T2_SETUPS,
    cell,
    cert_ratio,
    draws_of,
    mse_on_test,
    runs_of,
    seeds_of,
    span,
    train_fig,
)
from page_theory import (  # noqa: E402
    corollary1_section,
    load,
    proposition1_section,
    theorem2_section,
    theory_section,
)


def _fit_seconds(out: Path, name: str) -> tuple[int | None, int | None]:
    """(wall seconds, fits running at once) of NAME's last fit in OUT/fit_times.tsv, or Nones."""
    path = out / "fit_times.tsv"
    found: tuple[int | None, int | None] = (None, None)
    if path.exists():
        for line in path.read_text().splitlines():
            cols = line.split("\t")
            if cols[0] == name and len(cols) >= 2:
                found = (int(cols[1]), int(cols[2]) if len(cols) > 2 else None)
    return found


def record(out: Path, name: str, certify_json: Path) -> dict:
    """NAME's record: its certify row, fit time, and what produced it (from the model's provenance)."""
    import h5py  # only the record step reads model files

    rows = json.loads(certify_json.read_text())
    row = rows[0] if isinstance(rows, list) else rows
    with h5py.File(out / f"{name}.h5", "r") as f:
        prov = {k: json.loads(v) for k, v in f["provenance"].attrs.items()} if "provenance" in f else {}
    seconds, parallel = _fit_seconds(out, name)
    return {"name": name, "certify": row, "fit_seconds": seconds, "fits_at_once": parallel,
            "fit_argv": prov.get("argv"), "fit_options": prov.get("options"), "fit_seed": prov.get("seed"),
            "commit": _commit(), "lipfit_version": prov.get("lipfit_version"),
            "libraries": prov.get("libraries"), "machine": _machine()}


def record_all(out: Path, records: Path, names: list[str]) -> None:
    """Write RECORDS/NAME.json (NAME's record, from OUT/certify_NAME.json) for each NAME, each file
    whole or not at all (:func:`lipfit.files.atomic.atomic_path`)."""
    from lipfit.files.atomic import atomic_path

    for name in names:
        with atomic_path(records / f"{name}.json") as tmp:
            Path(tmp).write_text(_dumps(record(out, name, out / f"certify_{name}.json")))


@functools.cache
def _commit() -> str | None:
    """The git commit of the checkout this script belongs to (None outside a git checkout)."""
    import subprocess

    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                              text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None


def record_simulation(sim: dict) -> dict:
    """The summary of a `simulate --json` run that the page reports, with the largest error over
    the trajectories at 11 evenly spaced times (`bound`'s grid: what Proposition 1 bounds), not the
    whole curves."""
    finite = [v for v in sim["mse"] if v is not None]
    integration = sim.get("integration") or {}
    t = sim["t"]
    at = [min(range(len(t)), key=lambda i: abs(t[i] - t[-1] * k / 10)) for k in range(11)]
    return {"n": sim["n"], "t_final": t[-1], "method": sim["method"], "dt": sim["dt"],
            "mse_end": sim["mse"][-1], "mse_max": max(finite) if finite else None,
            "max_error": {"t": [t[i] for i in at], "max": [sim["max"][i] for i in at]},
            "left_domain": sim["left_domain"], "blown_up": sim["blown_up"],
            "integration_error_estimate": integration.get("error_estimate"), "machine": _machine()}


def record_bound(b: dict) -> dict:
    """The figures of a `bound --check --json` run the page reports: Corollary 1's, the training
    residual and evaluation error (Theorem 2's epsilon), and the simulation curves (Proposition 1)
    with whether each is certified and, where not, why."""
    keep = ("l_f", "l_g", "l_g_source", "covering_radius", "sup_error_bound", "sup_error_bound_tight",
            "train_residual", "evaluation_error")
    data = b.get("sup_error_bound_data")
    sim = b.get("simulation") or {}
    curves = {k: {"values": c["values"], "certified": c["certified"],
                  "not_certified_because": c["not_certified_because"]}
              for k, c in (sim.get("curves") or {}).items()}
    return {**{k: b.get(k) for k in keep}, "sup_error_bound_data": None if data is None else data["upper"],
            "observed_sup_error": b["check"]["observed_sup_error"],
            "simulation": {"t": sim.get("t"), "delta": sim.get("delta"), "curves": curves,
                           "empirical": (sim.get("empirical_delta") or {}).get("minimum")} if sim else None,
            "machine": _machine()}


@functools.cache
def _machine() -> str:
    from lipfit.files.provenance import cpu_description

    return f"{platform.machine()}, {cpu_description()}, Python {platform.python_version()}"


def _pair(ours, theirs, fmt=".1e") -> str:
    return f"{cell(ours, fmt)} ({cell(theirs, fmt)})" if theirs is not None else cell(ours, fmt)


def far_off(ours: float | None, theirs: float | None, factor: float = 100.0) -> bool:
    """Whether two positive figures differ by more than ``factor`` either way."""
    if ours is None or theirs is None or ours <= 0 or theirs <= 0:
        return False
    return max(ours / theirs, theirs / ours) > factor


def table(recs: dict[str, dict], paper: dict, l_data: float | None) -> str:
    """One line per paper row: lipfit's measured figures, the paper's in parentheses (or "not
    run"); the Lipschitz columns as ratios to each draw's L_data; ⚑ marks a train MSE more than
    100x off the paper's."""
    lines = ["| model | train MSE | train Max | test MSE | test Max | Emp. L / L_data | Cert. / L_data | fit time |",
             "|---" * 8 + "|"]
    for key, p in paper.items():
        rec = recs.get(key)
        if rec is None:
            lines.append(f"| {key} | not run | | | | | | |")
            continue
        p = p or (None,) * 6
        r = rec["certify"]
        lip, test = r["lipschitz"], r["test"] or {}
        cert, data = lip["certified_upper"], lip.get("data") or l_data
        ratio = lambda v: None if v is None or not data else v / data  # noqa: E731
        theirs = lambda v: None if v is None else v / PAPER_L_DATA  # noqa: E731
        flag = " ⚑" if far_off(r["train"]["mse"], p[0]) else ""
        t = rec.get("fit_seconds")
        lines.append(f"| {key} | {_pair(r['train']['mse'], p[0])}{flag} | {_pair(r['train']['max'], p[1])} | "
                     f"{_pair(test.get('mse'), p[2])} | {_pair(test.get('max'), p[3], '.2f')} | "
                     f"{_pair(ratio(lip['empirical_lower']), theirs(p[4]), '.3f')} | "
                     f"{_pair(ratio(cert), theirs(p[5] if len(p) > 5 else None), '.3f')} | "
                     f"{'–' if t is None else f'{t / 60:.1f} min'} |")
    return "\n".join(lines)


def _spread(values: list[float], fmt: str) -> str:
    """mean [min, max] of the values (just the value when there is one)."""
    if not values:
        return "–"
    if len(values) == 1:
        return format(values[0], fmt)
    return f"{format(sum(values) / len(values), fmt)} [{format(min(values), fmt)}, {format(max(values), fmt)}]"


def spread_table(recs: dict[str, dict], sims: dict[str, dict] | None, groups: dict[str, list[tuple[object, str]]],
                 label: str) -> str:
    """One line per group (base name: its (run label, record name)s): mean [min, max] of each figure
    over the records so far, the Lipschitz columns as ratios to each record's own L_data; the
    simulation columns unless SIMS is None."""
    cols = 10 if sims is not None else 8
    lines = [f"| model | {label} | L_data | train MSE | train Max | test MSE | Emp. L / L_data | Cert. / L_data | "
             + ("simulation MSE, largest | simulation MSE at the end |" if sims is not None else ""),
             "|---" * cols + "|"]
    for base, members in groups.items():
        got = [(k, recs[name]["certify"], (sims or {}).get(name)) for k, name in members if name in recs]
        if not got:
            lines.append(f"| {base} | not run |" + " |" * (cols - 2))
            continue
        col = lambda f: [v for _, r, _s in got if (v := f(r)) is not None]  # noqa: E731
        ratio = lambda key: col(lambda r: None if r["lipschitz"][key] is None  # noqa: E731
                                else r["lipschitz"][key] / r["lipschitz"]["data"])
        sim = lambda key: [s[key] for _, _r, s in got if s is not None and s[key] is not None]  # noqa: E731
        lines.append(f"| {base} | {', '.join(str(k) for k, _r, _s in got)} | "
                     f"{_spread(col(lambda r: r['lipschitz']['data']), '.3f')} | "
                     f"{_spread(col(lambda r: r['train']['mse']), '.1e')} | "
                     f"{_spread(col(lambda r: r['train']['max']), '.1e')} | "
                     f"{_spread(col(lambda r: (r['test'] or {}).get('mse')), '.1e')} | "
                     f"{_spread(ratio('empirical_lower'), '.3f')} | {_spread(ratio('certified_upper'), '.3f')} |"
                     + ("" if sims is None else
                        f" {_spread(sim('mse_max'), '.1e')} | {_spread(sim('mse_end'), '.1e')} |"))
    return "\n".join(lines)


FIGURES = ("error", "trajectory", "field_mid", "field_high")  # simulate --plot's figures (Figs. 2-4)


def sims_table(sims: dict[str, dict], keys, figs: Path) -> str:
    """One line per simulation of KEYS that has been run, with links to its figures in FIGS."""
    lines = ["| model | method | MSE, largest | MSE at the end | left D | blew up | integration error (estimate) "
             "| figures |", "|---" * 8 + "|"]
    for key in keys:
        sim = sims.get(key)
        if sim is None:
            lines.append(f"| {key} | not simulated yet | | | | | | |")
            continue
        method = sim["method"] + (f", dt = {sim['dt']:g}" if sim.get("dt") else "")
        links = ", ".join(f"[{fig}]({figs.name}/{key}_{fig}.png)" for fig in FIGURES
                          if (figs / f"{key}_{fig}.png").exists()) or "–"
        lines.append(f"| {key} | {method} | {cell(sim['mse_max'])} | {cell(sim['mse_end'])} | {sim['left_domain']} | "
                     f"{sim['blown_up']} | {cell(sim.get('integration_error_estimate'))} | {links} |")
    return "\n".join(lines)


def _provenance(recs: dict[str, dict]) -> str:
    """A sentence saying how many records keep the fit's resolved options and commit (empty when none are
    recorded)."""
    if not recs:
        return ""
    bare = [k for k, r in recs.items() if not (r.get("fit_options") and r.get("commit"))]
    if not bare:
        return " Every record keeps the fit's resolved options and the commit it ran at."
    old = sorted({str(recs[k].get("lipfit_version")) for k in bare})
    return (f" {len(recs) - len(bare)} of {len(recs)} records keep the fit's resolved options and the commit it ran "
            f"at; the other {len(bare)} (lipfit {', '.join(old)}) keep only the command that ran the fit "
            "(`lipfit sweep sweep.yaml` for a sweep's), not the options it resolved.")


def page(records: Path) -> None:
    """Print RESULTS.md from the records in RECORDS."""
    recs = {k: rec for k in MODELS if (rec := load(records, k)) is not None}
    draw0 = [r for k, r in recs.items() if k not in DRAW_ROWS]
    l_data = next((r["certify"]["lipschitz"]["data"] for r in draw0), None)
    total = len(MODELS)
    machines = sorted({r["machine"] for r in recs.values()})
    versions = sorted({str(r.get("lipfit_version")) for r in recs.values()})
    print("# Reproducing the paper's numerical example\n")
    missing = (f"{len(recs)} of {total} models have been fitted; rows marked *not run* are experiments still to "
               "come (run `make full` again: finished fits and their records are kept)."
               if len(recs) < total else f"All {total} models were fitted.")
    print(f"Written by `examples/paper/report.sh` (run by `make full`) from the records in `{records.name}/` "
          f"(one JSON file per model: its `lipfit certify --json` row, fit time, command line and library "
          f"versions). Machine: {'; '.join(machines) or '–'}; lipfit {', '.join(versions) or '–'}. {missing}"
          + _provenance(recs) + "\n")
    if l_data is not None:
        print(f"L_data of this draw (seed 0): {l_data:.4f}; the paper's draw had {PAPER_L_DATA}. The draws differ, so "
              "figures that scale with L_data (the Lipschitz columns) differ too; compare the ratio "
              f"Cert. / L_data with the paper's (P1: {PAPER_T1['p1_sandwich'][5]} / {PAPER_L_DATA} = "
              f"{PAPER_T1['p1_sandwich'][5] / PAPER_L_DATA:.2f}). Tables I-III are this draw; the "
              "headline rows, Table III's and Table II's are also fitted on two more draws of the same recipe (data "
              f"seeds {' and '.join(map(str, DRAWS))}) and with network seed{'s' * (len(NET_SEEDS) > 1)} "
              f"{', '.join(map(str, NET_SEEDS))}, summarised after Table III; the comparisons are judged run by "
              "run.\n")
    if len(machines) > 1:
        print("The records come from more than one machine (each record names its own): fit times compare "
              "only between rows of the same machine.\n")
    at_once = sorted({r["fits_at_once"] for r in recs.values() if r.get("fits_at_once")})
    print("Fit times are the wall-clock time of each `lipfit fit` as run by full.sh, one torch thread per fit"
          + (f", {' or '.join(map(str, at_once))} fits at a time" if at_once else
             ", two fits at a time (full.sh's default)") + "; they are as run, not benchmarks "
          "(`benchmarks/bench_fit.py` times a fit alone).\n")
    print("Each cell is lipfit's figure with the paper's in parentheses. The Lipschitz columns are ratios to "
          f"each draw's L_data (the paper's divided by its {PAPER_L_DATA}), so the two draws compare; ⚑ marks a "
          "train MSE more than 100x off the paper's. `mlp` and `mlp_relu` are lipfit's MLP setup (Adam, then a "
          "Levenberg-Marquardt or L-BFGS polish); `mlp_paper` and `mlp_paper_relu` the paper-like one "
          "(`examples/presets/mlp-paper.yaml`: Adam only, float32, until train MSE 1e-9 or 100,000 steps); all "
          "four sit beside the paper's one MLP row.\n")
    sims = {k: sim for k in SIM_ROWS if (sim := load(records, f"sim_{k}")) is not None}
    verdicts = claims(recs, sims)
    lipnets = [k for k in recs if k.startswith(("p1_", "p2_", "p3_")) and k not in DRAW_ROWS]
    theorem2, row2 = _captured(theorem2_section, recs, lipnets, load(records, "bound_p1_sandwich"))
    prop1, row1 = _captured(proposition1_section, records, BOUNDED)
    theory, rows0 = _captured(theory_section, records, mse_on_test(recs, "p1_sandwich"))
    verdicts.summary.extend(r for r in (*rows0, row2, row1) if r is not None)
    if verdicts.summary:
        print("## Summary: the paper's claims\n")
        print("Each claim's verdict, computed from the records (the figures behind each are in "
              "[the paper's claims, checked](#the-papers-claims-checked) and the theory sections):\n")
        print(summary_table(verdicts) + "\n")
    print("## Table I (Sandwich layers; MLP baseline; exact Kirszbraun extension as an extra row)\n")
    print(table(recs, {**PAPER_T1, "kirszbraun": None}, l_data))
    print("\n## Table II (MLP, weight decay)\n")
    print("\n\n".join(f"{text}\n\n{table(recs, T2_ROWS[prefix], l_data)}" for prefix, (_s, text) in T2_SETUPS.items()))
    print("\n## Table III (layers; rho = 0.1 for P2 and P3)\n")
    print(table(recs, PAPER_T3, l_data))
    print("\n## The compared rows over three draws of the data\n")
    print("The paper's recipe (27 grid points and 500 uniform points on D) drawn with data seeds 0, "
          f"{', '.join(map(str, DRAWS))}; the same test set (seed 1) and network seed 0 throughout. Each cell is "
          "the mean over the draws recorded so far, with the smallest and largest in brackets; the Lipschitz "
          "columns are ratios to each draw's own L_data, the simulations are 500 test initial conditions over "
          "10 s as below.\n")
    print(spread_table(recs, sims, {b: draws_of(b) for b in DRAWN}, "data seeds"))
    print("\n## The compared rows over network seeds\n")
    print(f"Draw 0 with network seeds 0 and {', '.join(map(str, NET_SEEDS))} (the initialisation and the order of "
          "the random choices in training): the spread the seed alone gives, cells as above.\n")
    print(spread_table(recs, sims, {b: seeds_of(b) for b in SEEDED}, "network seeds"))
    print("\n## Table II over the draws and network seeds\n")
    print("Each weight decay of lipfit's setups, and wd " + ", ".join(PAPER_LIKE_DECAYS[:-1]) + " and "
          + PAPER_LIKE_DECAYS[-1] + " of the paper-like ones (10-40 minutes a fit; the decays the claims read), on "
          "draws 0, " + ", ".join(map(str, DRAWS)) + " (network seed 0) and with network seed"
          + "s" * (len(NET_SEEDS) > 1) + " " + ", ".join(map(str, NET_SEEDS)) + " (draw 0); the runs column names "
          "each recorded run as data seed/network seed, cells as above.\n")
    replicated = [k for rows in T2_REPLICATED.values() for k in rows]
    print(spread_table(recs, None, {k: [(f"{d}/{n}", name) for d, n, name in runs_of(k)] for k in replicated},
                       "runs"))
    long_rows = long_table(recs)
    if long_rows:
        print("\n## P2 and P3 at rho = 0 with three times the budget\n")
        print("The same fits with three times the main phase (`long_p2.yaml`: 45 augmented-Lagrangian outer "
              "iterations instead of 15; `long_p3.yaml`: 6,000 Adam steps instead of 2,000):\n")
        print(long_rows)
    diffs = differences(recs, {**PAPER_T1, **T2_ALL, **PAPER_T3})
    if diffs:
        print("\n## Where lipfit differs from the paper\n")
        print(f"Beyond the different random draw (L_data {l_data:.4f} here, {PAPER_L_DATA} in the paper), these rows "
              "differ by more than noise (test MSE by more than a factor 1.5, train Max by more than a factor 10, "
              "train MSE by more than a factor 100, Cert. / L_data by more than 10 %), grouped by the kind of "
              "difference:\n")
        print("\n".join(diffs))
    if verdicts:
        print("\n## The paper's claims, checked\n")
        print("Each line is computed from the records above (figures as measured here).\n")
        print("\n".join(verdicts))
    print(theory + theorem2, end="")
    print("\n## Simulation (Figs. 2-4)\n")
    for key in SIMULATED:
        sim = sims.get(key)
        if sim is None:
            print(f"- {key}: not simulated yet.")
            continue
        est = sim.get("integration_error_estimate")
        print(f"- {key}: {sim['n']} test initial conditions over {sim['t_final']:g} s ({sim['method']}, dt = "
              f"{sim['dt']:g}); MSE at the end {cell(sim['mse_end'])}, largest MSE over time {cell(sim['mse_max'])}; "
              f"{sim['left_domain']} trajectories left D, {sim['blown_up']} blew up"
              + ("." if est is None else f"; integration error (estimate, against a dt/2 solve) {cell(est)}."))
        for fig in FIGURES:
            if (records.parent / "figs" / f"{key}_{fig}.png").exists():
                print(f"  ![{key} {fig}](figs/{key}_{fig}.png)")
    rest = [k for k in SIM_ROWS if k not in SIMULATED]
    print("\nThe Table II models, the further draws and network seeds, simulated the same way (500 test initial "
          "conditions, 10 s; the figures are kept for the Table II models):\n")
    print(sims_table(sims, rest, records.parent / "figs"))
    print(prop1, end="")
    corollary1_section(records, BOUNDED)


def _captured(section, *args):
    """(what SECTION(*ARGS) prints, what it returns): a section printed after the summary it feeds."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        row = section(*args)
    return buf.getvalue(), row


def long_table(recs: dict[str, dict]) -> str:
    """Each long-budget row beside its default-budget one: train MSE and Max, test MSE, fit time."""
    lines = ["| model | budget | train MSE | train Max | test MSE | Cert. / L_data | fit time |", "|---" * 7 + "|"]
    for long, base in LONG_ROWS.items():
        for key, budget in ((base, "default"), (long, "3x main phase")):
            rec = recs.get(key)
            if rec is None:
                lines.append(f"| {key} | {budget} | not run | | | | |")
                continue
            r, t = rec["certify"], rec.get("fit_seconds")
            lip = r["lipschitz"]
            lines.append(f"| {key} | {budget} | {r['train']['mse']:.1e} | {r['train']['max']:.1e} | "
                         f"{cell((r['test'] or {}).get('mse'))} | {lip['certified_upper'] / lip['data']:.3f} | "
                         f"{'–' if t is None else f'{t / 60:.1f} min'} |")
    return "\n".join(lines) if any(k in recs for k in LONG_ROWS) else ""


WHY = {  # (title, the likely reason) for each kind of difference; the figures are in the row lines
    "mlp": ("lipfit's MLP setup, tanh", "Adam, then a Levenberg-Marquardt polish, trains far past the paper's "
            "train error (train MSE {train_mse:mlp} against the paper's {paper_train_mse:mlp}). That polish is the "
            "minimum-norm correction of the linearised "
            "network, a kernel fit of the residuals that favours smooth functions, and the result generalises "
            "far better than the paper's MLP and than every LipNet. The paper names no optimiser; the "
            "paper-like rows show what first-order training to the paper's train error gives instead."),
    "mlp_relu": ("lipfit's MLP setup, ReLU", "Levenberg-Marquardt needs a smooth network, so the ReLU MLP's polish "
                 "is L-BFGS, which stops short of interpolation; its test error is of the LipNets' order."),
    "mlp_paper": ("The paper-like MLP setup", "Adam only, float32, full batch, learning rate 1e-3 decayed to 1e-6 "
                  "over 100,000 steps (examples/presets/mlp-paper.yaml). With tanh it reaches the paper's train "
                  "error, and then generalises worse than the LipNets, as the paper reports, but by an order of "
                  "magnitude less than the paper's MLP; with ReLU it stops short of the paper's train error. "
                  "The paper's choices that are not in its text (learning rate and its schedule, steps, "
                  "initialisation, activation) are the likely cause of the remaining gap."),
    "mlp_wd": ("Weight decay (Table II, lipfit's MLP setup)", "AdamW's decoupled decay during 6,000 Adam steps, "
               "with no polish after it (a polish of the plain MSE would undo the decay). Like the paper's, the "
               "train error grows with the decay, but the short Adam phase stops at train MSE "
               "{train_mse:mlp_wd@0.001-0.1} where the paper's training reached {paper_train_mse:mlp_wd@0.001-0.1} at "
               "wd "
               "<= 0.1, and this MLP setup did not overfit in the "
               "first place, so the decay has no test error to win back (the paper-like rows show the paper's "
               "trend)."),
    "mlp_paper_wd": ("Weight decay (Table II, the paper-like setup)", "The paper-like setup (100,000 Adam steps "
                     "on the cosine schedule) with AdamW's decoupled decay. Its rows follow the paper's trend: "
                     "the train error grows with the decay while the empirical Lipschitz constant and the test "
                     "error fall. Both stay below the paper's at small decay because this setup's MLP overfits "
                     "less to begin with (Table I: test MSE {test_mse:mlp_paper} here, {paper_test_mse:mlp_paper} in "
                     "the paper), so the rows differ "
                     "from the paper's in level, not in direction."),
    "mlp_wd_relu": ("Weight decay (Table II, lipfit's MLP setup, ReLU)", "As with tanh, 6,000 AdamW steps and no "
                    "polish; with ReLU they end at train MSE {train_mse:mlp_wd_relu@0.001-0.1} and Emp. L / L_data "
                    "{emp:mlp_wd_relu@0.001-0.1} at every decay up to 0.1, so the decay changes neither the train "
                    "error nor the Lipschitz constant "
                    "measurably (the short Adam phase, not the decay, sets the fit); above it the decay underfits "
                    "(train MSE {train_mse:mlp_wd_relu_0.5} at 0.5 to {train_mse:mlp_wd_relu_5.0} at 5)."),
    "mlp_paper_wd_relu": ("Weight decay (Table II, the paper-like setup, ReLU)", "100,000 AdamW steps on the "
                          "cosine schedule: the train error grows with the decay as in the paper (MSE "
                          "{train_mse:mlp_paper_wd_relu_0.001} at wd 0.001 to {train_mse:mlp_paper_wd_relu_5.0} at 5, "
                          "paper "
                          "{paper_train_mse:mlp_paper_wd_relu_0.001} to {paper_train_mse:mlp_paper_wd_relu_5.0}), but "
                          "the ReLU MLP trained this way "
                          "does not overfit to begin with (Table I's mlp_paper_relu: Emp. L / L_data "
                          "{emp:mlp_paper_relu} where the "
                          "tanh one has {emp:mlp_paper}), so the decay has little to remove: the test MSE stays at "
                          "{test_mse:mlp_paper_wd_relu@0.001-0.5} up to wd 0.5 and is {test_mse:mlp_paper_wd_relu_5.0} "
                          "at 5, "
                          "Emp. L / L_data from {emp:mlp_paper_wd_relu@0.001-0.1} below wd 0.5 to "
                          "{emp:mlp_paper_wd_relu@0.5-5.0} from it. At wd 5 this network still fits the data (train "
                          "MSE "
                          "{train_mse:mlp_paper_wd_relu_5.0}), where the paper's ReLU network had "
                          "{paper_train_mse:mlp_paper_wd_relu_5.0} and lipfit's setup {train_mse:mlp_wd_relu_5.0}."),
    "p1": ("P1", "P1 minimises max(eta, L_data) subject to interpolation, a non-convex problem: with another "
           "random draw and another optimiser (Adam, augmented Lagrangian, L-BFGS polish) lipfit reaches another "
           "local solution than the paper's; {seeds:p1_sandwich}."),
    "p2": ("P2 at a small rho", "P2 holds eta at (1 + rho) L_data by construction, so its certificate meets the "
           "cap exactly. The smaller rho, the less Lipschitz room there is to interpolate, and lipfit's "
           "optimiser (Adam, then the augmented Lagrangian's and the polish's L-BFGS steps, {minutes} here) "
           "stops at larger worst residuals than the paper's training, of unstated length; {longer:p2_sandwich_0}."),
    "p3": ("P3 at a small rho", "P3 fixes eta = (1 + rho) L_data and minimises the MSE (2,000 Adam steps, then "
           "300 L-BFGS steps on the 8-th power mean, {minutes} here) and its worst residuals stay above the "
           "paper's at rho <= 0.05; {longer:p3_sandwich_0}."),
    "orthogonal": ("Orthogonal layers", "Each Cayley layer has norm 1 exactly, so the certificate is eta itself: "
                   "P1 ends at a larger eta than the paper's ({seeds:p1_orthogonal}), and at P2/P3's eta = 1.1 L_data "
                   "the fit is looser than with Sandwich layers, more "
                   "so than in the paper."),
    "spectral": ("Spectral layers", "Each layer is divided by its largest singular value, so the certificate "
                 "is eta times a product of norms that are 1; in these rows the empirical constant found on D "
                 "is {emp_over_cert} of the certificate and the train MSE {train_mse}, where the paper reports "
                 "{paper_train_mse:p2_spectral_0.1,p3_spectral_0.1} at P2/P3's eta = 1.1 L_data; P1, which may raise "
                 "eta, interpolates better and generalises "
                 "as well as the paper's."),
}


def _family(key: str) -> str:
    if key in WHY:
        return key
    for family in (*sorted(T2_SETUPS, key=len, reverse=True), "mlp_paper", "spectral", "orthogonal"):
        if family in key:
            return family
    return key.split("_")[0]


def _row_notes(rec: dict, p: tuple) -> list[str]:
    r = rec["certify"]
    if r.get("test") is None:
        return []
    test, train_max, train_mse = r["test"]["mse"], r["train"]["max"], r["train"]["mse"]
    side = lambda a, b: "lower" if a < b else "higher"  # noqa: E731
    notes = []
    if not (p[2] / 1.5 <= test <= p[2] * 1.5):
        notes.append(f"test MSE {test:.1e} vs {p[2]:.1e} ({side(test, p[2])})")
    if not (p[1] / 10 <= train_max <= p[1] * 10):
        notes.append(f"train Max {train_max:.1e} vs {p[1]:.1e} ({side(train_max, p[1])})")
    if far_off(train_mse, p[0]):
        notes.append(f"train MSE {train_mse:.1e} vs {p[0]:.1e} ({side(train_mse, p[0])} ⚑)")
    lip = r["lipschitz"]
    if p[5] is not None and lip["certified_upper"] is not None:  # compare Cert. / L_data
        ours, theirs = lip["certified_upper"] / lip["data"], p[5] / PAPER_L_DATA
        if abs(ours / theirs - 1) > 0.1:
            notes.append(f"Cert. / L_data {ours:.3f} vs {theirs:.3f} ({side(ours, theirs)})")
    return notes


def differences(recs: dict[str, dict], paper: dict) -> list[str]:
    """Rows whose test MSE differs from the paper's by more than a factor 1.5, whose train Max
    differs by more than a factor 10, whose train MSE differs by more than a factor 100, or whose
    Cert. / L_data differs by more than 10 %: one paragraph per kind of difference (WHY), then
    its rows with their numbers."""
    groups: dict[str, list[str]] = {}
    seconds: dict[str, list[float]] = {}
    for key, rec in recs.items():
        p = paper.get(key)
        if p is None:
            continue
        notes = _row_notes(rec, p)
        if notes:
            groups.setdefault(_family(key), []).append(f"- **{key}**: {'; '.join(notes)}.")
            if rec.get("fit_seconds"):
                seconds.setdefault(_family(key), []).append(float(rec["fit_seconds"]))
    out = []
    for family, rows in groups.items():
        title, why = WHY.get(family, (family, ""))
        members = [recs[k] for k in recs if k in paper and _family(k) == family and _row_notes(recs[k], paper[k])]
        why = why.replace("{emp_over_cert}", span([r["certify"]["lipschitz"]["empirical_lower"]
                                                     / r["certify"]["lipschitz"]["certified_upper"]
                                                     for r in members if r["certify"]["lipschitz"]["certified_upper"]],
                                                    ".2f"))
        why = why.replace("{train_mse}", span([r["certify"]["train"]["mse"] for r in members], ".1e"))
        why = _fill(why, recs, paper)
        if "{minutes}" in why:  # the fit times of the rows below, from their records
            t = sorted(seconds.get(family, []))
            why = why.replace("{minutes}", "fit times not recorded" if not t else
                              f"{t[0] / 60:.1f} min" if t[0] == t[-1] else f"{t[0] / 60:.1f}–{t[-1] / 60:.1f} min")
        out.append(f"**{title}.** {why}".rstrip() + "\n")
        out.extend(rows)
        out.append("")
    return out[:-1] if out else out


FIELDS = {  # a WHY placeholder's figure of a record (or of the paper's row), and its format
    "train_mse": (lambda r: r["train"]["mse"], 0, ".1e"), "train_max": (lambda r: r["train"]["max"], 1, ".1e"),
    "test_mse": (lambda r: (r["test"] or {}).get("mse"), 2, ".1e"),
    "emp": (lambda r: r["lipschitz"]["empirical_lower"] / r["lipschitz"]["data"], None, ".2f"),
}


def _selected(spec: str, pool) -> list[str]:
    """The record names of a placeholder: NAME, NAME,NAME,... or PREFIX@LO-HI (Table II's rows of
    PREFIX with a weight decay from LO to HI)."""
    if "@" not in spec:
        return [k for k in spec.split(",") if k in pool]
    prefix, interval = spec.split("@")
    lo, hi = (float(v) for v in interval.split("-"))
    return [f"{prefix}_{w}" for w in PAPER_T2 if lo <= float(w) <= hi and f"{prefix}_{w}" in pool]


def _fill(text: str, recs: dict[str, dict], paper: dict) -> str:
    """TEXT with each {FIELD:SPEC} (FIELDS, paper_FIELD for the paper's figure) replaced by the span
    of that figure over the records SPEC names (see _selected), {seeds:BASE} by BASE's certificate
    over the network seeds and {longer:BASE} by what three times the budget did to BASE (LONG_ROWS)."""
    def one(m: re.Match) -> str:
        field, spec = m.group(1), m.group(2)
        if field == "seeds":
            return _seed_sentence(recs, spec)
        if field == "longer":
            return _longer_sentence(recs, spec)
        theirs = field.startswith("paper_")
        get, column, fmt = FIELDS[field.removeprefix("paper_")]
        if theirs:
            return span([paper[k][column] for k in _selected(spec, paper) if paper[k][column] is not None], fmt)
        return span([v for k in _selected(spec, recs) if (v := get(recs[k]["certify"])) is not None], fmt)

    return re.sub(r"\{(\w+):([^}]+)\}", one, text)


def _seed_sentence(recs: dict[str, dict], base: str) -> str:
    """BASE's Cert. / L_data over the network seeds recorded, against the paper's, and what follows."""
    got = [(s, cert_ratio(recs[name])) for s, name in seeds_of(base) if name in recs]
    theirs = (PAPER_T1.get(base) or PAPER_T3.get(base) or (None,) * 6)[5]
    if len(got) < 2 or theirs is None:
        return "a seed study (further network seeds) is not recorded yet"
    paper = theirs / PAPER_L_DATA
    lo, hi = min(v for _s, v in got), max(v for _s, v in got)
    inside = lo <= paper <= hi
    return (f"network seeds {', '.join(str(s) for s, _v in got)} end at Cert. / L_data "
            f"{', '.join(f'{v:.3f}' for _s, v in got)} against the paper's {paper:.3f}: the seed alone moves it by "
            f"{(hi - lo) / lo * 100:.0f} %, " + ("and the paper's value lies inside that spread, so another "
                                                "initialisation is enough to explain it" if inside else
                                                "and the paper's value lies outside that spread, so the seed alone "
                                                "does "
                                                "not explain the difference"))


def _longer_sentence(recs: dict[str, dict], base: str) -> str:
    """What three times the main phase did to BASE's worst residual (LONG_ROWS' run of BASE)."""
    long = next((k for k, b in LONG_ROWS.items() if b == base), None)
    if long is None or long not in recs or base not in recs:
        return f"a run with three times the budget (full.sh's {long or base + '_long'}) is not recorded yet"
    a, b = train_fig(recs, base), train_fig(recs, long)
    t = recs[long].get("fit_seconds")
    paper = (PAPER_T1.get(base) or (None,) * 6)[1]
    verdict = ("so the budget is a cause: the worst residual still falls with more steps" if b < a / 1.5 else
               "so more steps of this optimiser do not close the gap: the budget is not the cause")
    if paper is not None and b > paper:
        verdict += f", though it stays {b / paper:.1f}x above the paper's"
    apart = recs[long].get("machine") != recs[base].get("machine")
    return (f"with three times the main phase ({long}{'' if t is None else f', {t / 60:.1f} min'}) the train Max at "
            f"rho = 0 goes from {a:.1e} to {b:.1e}" + ("" if paper is None else f" (paper {paper:.1e})")
            + (" (the two fits ran on different machines)" if apart else "") + f", {verdict}")


# the lists report.sh works through and full.sh builds its experiments from (this file is their one
# source), for `names LIST`: one item a line
LISTS = {"models": MODELS, "plotted": PLOTTED, "simulated": SIM_ROWS, "bounded": BOUNDED, "decays": PAPER_T2,
         "paper-like-decays": PAPER_LIKE_DECAYS, "draws": DRAWS, "net-seeds": NET_SEEDS}

COMMANDS = {
    "record": lambda out, records, *names: record_all(Path(out), Path(records), list(names)),
    "record-simulation": lambda sim_json: _dump(record_simulation(json.loads(Path(sim_json).read_text()))),
    "record-bound": lambda bound_json: _dump(record_bound(json.loads(Path(bound_json).read_text()))),
    "page": lambda records: page(Path(records)),
    "names": lambda which: print("\n".join(map(str, _listed(which)))),
}


def _listed(which: str):
    if which not in LISTS:
        sys.exit(f"make_results.py names: no list {which!r} (choose from {', '.join(LISTS)})")
    return LISTS[which]


def _dumps(obj: dict) -> str:
    """A record's file text (what the committed records hold, byte for byte)."""
    return json.dumps(obj, indent=1, sort_keys=True) + "\n"


def _dump(obj: dict) -> None:
    sys.stdout.write(_dumps(obj))


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: make_results.py {{{'|'.join(COMMANDS)}}} ARGS...")
    COMMANDS[sys.argv[1]](*sys.argv[2:])
