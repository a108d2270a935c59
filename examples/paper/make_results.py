"""Write RESULTS.md: lipfit's measured numbers beside the paper's (Tables I-III, Figs. 2-4).

Usage (called by report.sh):
    python make_results.py record OUT NAME CERTIFY_JSON > results/NAME.json
    python make_results.py record-simulation SIM_JSON > results/sim_NAME.json
    python make_results.py record-bound BOUND_JSON > results/bound_NAME.json
    python make_results.py page RESULTS_DIR > RESULTS.md
    python make_results.py names models|plotted|simulated    (the lists report.sh works through)
"""

from __future__ import annotations

import json
import math
import platform
import sys
from pathlib import Path

# The paper's reported rows: (train MSE, train Max, test MSE, test Max, Emp. L, Cert. L)
PAPER_T1 = {
    "mlp": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "mlp_relu": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),  # the paper does not name its activation
    # the paper-like setup (examples/presets/mlp-paper.yaml), tanh and ReLU, beside the same paper row
    "mlp_paper": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "mlp_paper_relu": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "p1_sandwich": (1.0e-10, 6.7e-5, 1.2e-3, 0.34, 4.6021, 5.3692),
    "p2_sandwich_0.1": (3.1e-10, 2.0e-4, 1.4e-3, 0.42, 4.5207, 4.7608),
    "p2_sandwich_0.05": (3.4e-10, 3.2e-4, 1.9e-3, 0.46, 4.4233, 4.5446),
    "p2_sandwich_0": (9.3e-9, 2.5e-3, 3.6e-3, 0.54, 4.2966, 4.3282),
    "p3_sandwich_0.1": (4.9e-10, 5.0e-4, 2.2e-3, 0.54, 4.4519, 4.7610),
    "p3_sandwich_0.05": (6.4e-10, 6.8e-4, 2.4e-3, 0.54, 4.4111, 4.5446),
    "p3_sandwich_0": (4.3e-7, 1.4e-2, 3.3e-3, 0.61, 4.3000, 4.3282),
}
PAPER_T2 = {
    "0.001": (9.4e-10, 8.6e-4, 2.1e-1, 2.72, 54.3703), "0.005": (1.2e-8, 3.2e-3, 1.0e-1, 1.69, 24.3221),
    "0.01": (1.5e-8, 3.8e-3, 8.2e-2, 2.13, 17.4451), "0.05": (3.2e-7, 1.0e-2, 2.4e-2, 1.19, 11.1999),
    "0.1": (1.0e-5, 3.5e-2, 1.1e-2, 0.72, 7.5957), "0.5": (6.6e-5, 5.6e-2, 3.9e-3, 0.38, 5.6107),
    "1.0": (2.5e-4, 1.4e-1, 4.2e-3, 0.36, 4.8761), "5.0": (7.6e-1, 4.26, 2.42, 4.33, 11.4525),
}
PAPER_T3 = {
    "p1_sandwich": PAPER_T1["p1_sandwich"], "p1_orthogonal": (3.7e-10, 3.1e-4, 1.3e-3, 0.37, 4.5591, 5.7713),
    "p1_spectral": (4.9e-8, 1.7e-3, 7.2e-4, 0.29, 5.0955, 8.0437),
    "p2_sandwich_0.1": PAPER_T1["p2_sandwich_0.1"], "p2_orthogonal_0.1": (4.8e-8, 5.1e-4, 2.9e-3, 0.47, 4.3528, 4.7610),
    "p2_spectral_0.1": (8.9e-5, 9.0e-2, 2.1e-3, 0.42, 4.3554, 4.7614),
    "p3_sandwich_0.1": PAPER_T1["p3_sandwich_0.1"], "p3_orthogonal_0.1": (9.1e-6, 5.8e-2, 3.1e-3, 0.49, 4.3251, 4.7610),
    "p3_spectral_0.1": (1.0e-4, 1.8e-1, 2.1e-3, 0.41, 4.2927, 4.7610),
}


# Table II's MLP setups, each fitted at the paper's eight decays: row-name prefix -> (the setup's
# name in the claims, the sentence above its table)
T2_SETUPS = {
    "mlp_wd": ("lipfit's MLP setup, tanh", "lipfit's MLP setup with AdamW's decoupled weight decay: 6,000 Adam "
               "steps, no polish (a polish of the plain MSE would undo the decay)."),
    "mlp_paper_wd": ("the paper-like setup, tanh", "The paper-like setup (`examples/presets/mlp-paper.yaml`, tanh, "
                     "100,000 Adam steps with the cosine schedule) with the same decoupled weight decay."),
    "mlp_wd_relu": ("lipfit's MLP setup, ReLU", "lipfit's MLP setup with ReLU (`--activation relu`), otherwise as "
                    "above: 6,000 AdamW steps, no polish."),
    "mlp_paper_wd_relu": ("the paper-like setup, ReLU", "The paper-like setup with ReLU (the preset with "
                          "`--activation relu`), otherwise as above."),
}
T2_ROWS = {prefix: {f"{prefix}_{k}": v + (None,) for k, v in PAPER_T2.items()} for prefix in T2_SETUPS}
T2_ALL = {key: p for rows in T2_ROWS.values() for key, p in rows.items()}  # every Table II row
PAPER_L_DATA = 4.3282  # L_data of the paper's draw
# simulated with their figures (Figs. 2-4); the rest of SIM_ROWS are simulated and tabled
SIMULATED = ("p1_sandwich", "p2_sandwich_0.1", "p3_sandwich_0.1", "mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu")
DRAWS = (2, 3)  # data seeds of the further draws of the paper's recipe (0 is data.h5, 1 the test set)
HEADLINE = ("p1_sandwich", "p3_sandwich_0.1", "mlp", "mlp_paper", "kirszbraun")  # fitted on every draw
DRAW_ROWS = tuple(f"{m}_data{k}" for m in HEADLINE for k in DRAWS)
PLOTTED = (*SIMULATED, *T2_ALL)  # simulated with figures kept
SIM_ROWS = (*PLOTTED, *(k for k in DRAW_ROWS if not k.startswith("kirszbraun")))  # every simulated network
MODELS = (*PAPER_T1, "kirszbraun", *T2_ROWS["mlp_wd"], *T2_ROWS["mlp_paper_wd"],
          *(k for k in PAPER_T3 if k not in PAPER_T1), *DRAW_ROWS, *T2_ROWS["mlp_wd_relu"],
          *T2_ROWS["mlp_paper_wd_relu"])  # in the order full.sh fits them


def _f(v, fmt=".1e"):
    return "–" if v is None else format(v, fmt)


def _load(records: Path, name: str) -> dict | None:
    path = records / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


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
    """The summary of a `simulate --json` run that the page reports (not the whole curves)."""
    finite = [v for v in sim["mse"] if v is not None]
    integration = sim.get("integration") or {}
    return {"n": sim["n"], "t_final": sim["t"][-1], "method": sim["method"], "dt": sim["dt"],
            "mse_end": sim["mse"][-1], "mse_max": max(finite) if finite else None,
            "left_domain": sim["left_domain"], "blown_up": sim["blown_up"],
            "integration_error_estimate": integration.get("error_estimate"), "machine": _machine()}


def record_bound(b: dict) -> dict:
    """The Corollary-1 figures of a `bound --check --json` run."""
    keep = ("l_f", "l_g", "l_g_source", "covering_radius", "sup_error_bound", "sup_error_bound_tight")
    data = b.get("sup_error_bound_data")
    return {**{k: b[k] for k in keep}, "sup_error_bound_data": None if data is None else data["upper"],
            "observed_sup_error": b["check"]["observed_sup_error"], "machine": _machine()}


def _machine() -> str:
    from lipfit.files.provenance import cpu_description

    return f"{platform.machine()}, {cpu_description()}, Python {platform.python_version()}"


def _pair(ours, theirs, fmt=".1e") -> str:
    return f"{_f(ours, fmt)} ({_f(theirs, fmt)})" if theirs is not None else _f(ours, fmt)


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


def _draws(base: str) -> list[tuple[int, str]]:
    """(data seed, record name) of BASE on every draw: seed 0 is the unsuffixed row."""
    return [(0, base)] + [(k, f"{base}_data{k}") for k in DRAWS]


def draws_table(recs: dict[str, dict], sims: dict[str, dict]) -> str:
    """The headline rows over the data draws: mean [min, max] of each figure over the draws
    recorded so far, the Lipschitz columns as ratios to each draw's own L_data."""
    lines = ["| model | data seeds | L_data | train MSE | train Max | test MSE | Emp. L / L_data | Cert. / L_data | "
             "simulation MSE, largest | simulation MSE at the end |", "|---" * 10 + "|"]
    for base in HEADLINE:
        got = [(k, recs[name]["certify"], sims.get(name)) for k, name in _draws(base) if name in recs]
        if not got:
            lines.append(f"| {base} | not run | | | | | | | | |")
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
                     f"{_spread(ratio('empirical_lower'), '.3f')} | {_spread(ratio('certified_upper'), '.3f')} | "
                     f"{_spread(sim('mse_max'), '.1e')} | {_spread(sim('mse_end'), '.1e')} |")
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
        lines.append(f"| {key} | {method} | {_f(sim['mse_max'])} | {_f(sim['mse_end'])} | {sim['left_domain']} | "
                     f"{sim['blown_up']} | {_f(sim.get('integration_error_estimate'))} | {links} |")
    return "\n".join(lines)


def page(records: Path) -> None:
    """Print RESULTS.md from the records in RECORDS."""
    recs = {k: rec for k in MODELS if (rec := _load(records, k)) is not None}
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
          f"versions). Machine: {'; '.join(machines) or '–'}; lipfit {', '.join(versions) or '–'}. {missing}\n")
    if l_data is not None:
        print(f"L_data of this draw (seed 0): {l_data:.4f}; the paper's draw had 4.3282. The draws differ, so "
              "figures that scale with L_data (the Lipschitz columns) differ too; compare the ratio "
              "Cert. / L_data with the paper's (P1: 5.3692 / 4.3282 = 1.24). Tables I-III are this draw; the "
              "headline rows are also fitted on two more draws of the same recipe (data seeds "
              f"{' and '.join(map(str, DRAWS))}), summarised after Table III.\n")
    if len(machines) > 1:
        print("The records come from more than one machine (each record names its own): fit times compare "
              "only between rows of the same machine.\n")
    at_once = sorted({r["fits_at_once"] for r in recs.values() if r.get("fits_at_once")})
    print("Fit times are the wall-clock time of each `lipfit fit` as run by full.sh, one torch thread per fit"
          + (f", {' or '.join(map(str, at_once))} fits at a time" if at_once else
             ", two fits at a time (full.sh's default)") + "; they are as run, not benchmarks "
          "(`benchmarks/bench_fit.py` times a fit alone).\n")
    print("Each cell is lipfit's figure with the paper's in parentheses. The Lipschitz columns are ratios to "
          "each draw's L_data (the paper's divided by its 4.3282), so the two draws compare; ⚑ marks a train MSE "
          "more than 100x off the paper's. `mlp` and `mlp_relu` are lipfit's MLP setup (Adam, then a "
          "Levenberg-Marquardt or L-BFGS polish); `mlp_paper` and `mlp_paper_relu` the paper-like one "
          "(`examples/presets/mlp-paper.yaml`: Adam only, float32, until train MSE 1e-9 or 100,000 steps); all "
          "four sit beside the paper's one MLP row.\n")
    verdicts = claims(recs, {k: sim for k in SIM_ROWS if (sim := _load(records, f"sim_{k}")) is not None})
    rates = rate_records(records).get("midpoint", [])
    if len(rates) > 1:
        holds, slope, want = rate_verdict(rates)
        verdicts.summary.append(("Theorem 3: the sup error bound shrinks like (log N / N)^(1/n)", holds,
                                 f"exact extension, N = {rates[0]['n']:,}–{rates[-1]['n']:,}: N^{slope:.3f} against "
                                 f"N^{want:.3f} ([theory](#theory-the-sup-error-against-n-and-a-sample-plan))"))
    if verdicts.summary:
        print("## Summary: the paper's claims\n")
        print("Each claim's verdict, computed from the records (the figures behind each are in "
              "[the paper's claims, checked](#the-papers-claims-checked)):\n")
        print(summary_table(verdicts) + "\n")
    print("## Table I (Sandwich layers; MLP baseline; exact Kirszbraun extension as an extra row)\n")
    print(table(recs, {**PAPER_T1, "kirszbraun": None}, l_data))
    print("\n## Table II (MLP, weight decay)\n")
    print("\n\n".join(f"{text}\n\n{table(recs, T2_ROWS[prefix], l_data)}" for prefix, (_s, text) in T2_SETUPS.items()))
    print("\n## Table III (layers; rho = 0.1 for P2 and P3)\n")
    print(table(recs, PAPER_T3, l_data))
    sims = {k: sim for k in SIM_ROWS if (sim := _load(records, f"sim_{k}")) is not None}
    print("\n## The headline rows over three draws of the data\n")
    print("The paper's recipe (27 grid points and 500 uniform points on D) drawn with data seeds 0, "
          f"{', '.join(map(str, DRAWS))}; the same test set (seed 1) and network seed 0 throughout. Each cell is "
          "the mean over the draws recorded so far, with the smallest and largest in brackets; the Lipschitz "
          "columns are ratios to each draw's own L_data, the simulations are 500 test initial conditions over "
          "10 s as below.\n")
    print(draws_table(recs, sims))
    diffs = differences(recs, {**PAPER_T1, **T2_ALL, **PAPER_T3})
    if diffs:
        print("\n## Where lipfit differs from the paper\n")
        print(f"Beyond the different random draw (L_data {l_data:.4f} here, 4.3282 in the paper), these rows differ by "
              "more than noise (test MSE by more than a factor 1.5, train Max by more than a factor 10, train MSE "
              "by more than a factor 100, Cert. / L_data by more than 10 %), grouped by the kind of difference:\n")
        print("\n".join(diffs))
    if verdicts:
        print("\n## The paper's claims, checked\n")
        print("Each line is computed from the records above (figures as measured here).\n")
        print("\n".join(verdicts))
    theory_section(records, recs)
    print("\n## Simulation (Figs. 2-4)\n")
    for key in SIMULATED:
        sim = sims.get(key)
        if sim is None:
            print(f"- {key}: not simulated yet.")
            continue
        est = sim.get("integration_error_estimate")
        print(f"- {key}: {sim['n']} test initial conditions over {sim['t_final']:g} s ({sim['method']}, dt = "
              f"{sim['dt']:g}); MSE at the end {_f(sim['mse_end'])}, largest MSE over time {_f(sim['mse_max'])}; "
              f"{sim['left_domain']} trajectories left D, {sim['blown_up']} blew up"
              + ("." if est is None else f"; integration error (estimate, against a dt/2 solve) {_f(est)}."))
        for fig in FIGURES:
            if (records.parent / "figs" / f"{key}_{fig}.png").exists():
                print(f"  ![{key} {fig}](figs/{key}_{fig}.png)")
    rest = [k for k in SIM_ROWS if k not in SIMULATED]
    print("\nThe Table II models and the further draws, simulated the same way (500 test initial conditions, "
          "10 s; the figures are kept for the Table II models):\n")
    print(sims_table(sims, rest, records.parent / "figs"))
    b = _load(records, "bound_p1_sandwich")
    if b is not None:
        holds = b["observed_sup_error"] <= b["sup_error_bound"]
        print("\n## A-priori bound for LipNet-P1 (Corollary 1)\n")
        print(f"covering radius h in [{b['covering_radius']['lower']:.4f}, {b['covering_radius']['upper']:.4f}], "
              f"l_f = {b['l_f']:.4f}, l_g = {b['l_g']:.4f} ({b['l_g_source']}): sup-error bound "
              f"{b['sup_error_bound']:.3f} (tight form {b['sup_error_bound_tight']:.3f}"
              + (f"; data-driven bound b(x), certified maximum {b['sup_error_bound_data']:.3f}"
                 if b.get("sup_error_bound_data") is not None else "")
              + "); observed sup error "
              f"{b['observed_sup_error']:.3f}. "
              + ("The bound holds and, for a domain this size, is conservative, as the theorem's form predicts."
                 if holds else "THE BOUND IS VIOLATED: this is a bug; please report it."))


def rate_records(records: Path) -> dict[str, list[dict]]:
    """theory.py's rate records, by method, in increasing N."""
    out: dict[str, list[dict]] = {}
    for p in sorted(records.glob("theory_rate_*.json")):
        r = json.loads(p.read_text())
        out.setdefault(r["method"], []).append(r)
    return {k: sorted(v, key=lambda r: r["n"]) for k, v in out.items()}


def rate_shape(n: float, dim: int = 3) -> float:
    """Theorem 3's (log N / N)^(1/n), n = 3 on the paper's example."""
    return (math.log(n) / n) ** (1.0 / dim)


def rate_verdict(rows: list[dict]) -> tuple[bool | None, float, float]:
    """(holds, the certified bound's log-log slope in N, the shape's over the same N): holds when
    the slope is within 25 % of the shape's, partly within 50 %."""
    a, b = rows[0], rows[-1]
    span = math.log(b["n"] / a["n"])
    slope = math.log(b["corollary_1"] / a["corollary_1"]) / span
    want = math.log(rate_shape(b["n"]) / rate_shape(a["n"])) / span
    off = abs(slope / want - 1)
    return (True if off <= 0.25 else None if off <= 0.5 else False), slope, want


def theory_section(records: Path, recs: dict[str, dict] | None = None) -> None:
    """The rate of the sup error in N and Theorem 3's sample plan (theory.py's records)."""
    rates = rate_records(records)
    plan_path = records / "theory_plan.json"
    if not rates and not plan_path.exists():
        return
    print("\n## Theory: the sup error against N, and a sample plan\n")
    print("`theory.py` (run by `make full`): N i.i.d. uniform points of the paper's system on D, fitted "
          "(the exact midpoint extension at every N, LipNet-P1 at a few), then Corollary 1 with the covering "
          "radius's certified upper end (certified), Theorem 3's bound holding with probability 0.95 over the "
          "draw, and the largest error observed against the true field (20,000 uniform points and a local "
          "search). Theorem 3's shape is (log N / N)^(1/3) here; the last column is Corollary 1 divided by it, "
          "which stays level when the bound decays at the theorem's rate.\n")
    lines = ["| method | N | L_data | l_f | h (certified) | Corollary 1 | Theorem 3 (0.95) | observed | observed / "
             "Corollary 1 | Corollary 1 / shape | fit + bound s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for method, rows in rates.items():
        for r in rows:
            lines.append(f"| {method} | {r['n']:,} | {r['lipschitz_data']:.3f} | {r['l_f']:.3f} | "
                         f"{r['covering_radius']['upper']:.3f} | {r['corollary_1']:.3f} | {r['theorem_3']:.3f} | "
                         f"{r['observed_sup_error']:.3f} | {r['observed_sup_error'] / r['corollary_1']:.2f} | "
                         f"{r['corollary_1'] / rate_shape(r['n']):.2f} | {r['seconds']:.0f} |")
    print("\n".join(lines) + "\n")
    for method, rows in rates.items():
        if len(rows) > 1:
            holds, slope, want = rate_verdict(rows)
            word = {True: "holds", False: "does not hold", None: "partly holds"}[holds]
            print(f"- {method}: from N = {rows[0]['n']:,} to {rows[-1]['n']:,} the certified bound falls like "
                  f"N^{slope:.3f}, the theorem's shape like N^{want:.3f} over the same range (within 25 % "
                  f"read as the theorem's rate): **{word}** here; every bound is above the observed error: "
                  f"{'yes' if all(r['observed_sup_error'] <= r['corollary_1'] for r in rows) else 'NO (a bug)'}.")
    if "p1" not in rates:
        print("- LipNet-P1 at N = 300 and 3,000: not run yet (`make full` fits them).")
    if (records.parent / "figs" / "theory_rate.png").exists():
        print("\n![the sup error against N](figs/theory_rate.png)")
    t1_path = records / "theory_theorem1.json"
    if t1_path.exists():
        t = json.loads(t1_path.read_text())
        ok = t["observed_sup_error"] <= t["bound"]
        print(f"\n**Theorem 1 for Table I's Kirszbraun row.** The exact Lipschitz-minimal interpolant of draw 0 "
              f"(constant L_data = {t['lipschitz_data']:.4f}): its sup error on D is at most (L_data + l_g) h = "
              f"({t['l_f']:.4f} + {t['l_g']:.4f}) x {t['covering_radius']['upper']:.4f} plus its residual and "
              f"evaluation error = {t['bound']:.3f} ({'certified' if t['certified'] else 'not certified'}); observed "
              f"{t['observed_sup_error']:.3f}: " + ("the bound holds." if ok else "THE BOUND IS VIOLATED: this is a bug; "
                                                     "please report it."))
    explain_path = records / "theory_explain.json"
    if explain_path.exists():
        e = json.loads(explain_path.read_text())
        q = e["distance_quartiles"]
        print("\n**Why the exact Kirszbraun interpolant generalises worse than LipNet-P1.** On draw 0 and the "
              "test set, each model's test MSE by quartile of the distance to the nearest training input (edges "
              + ", ".join(f"{v:.3f}" for v in q) + "), and the RMS error of its slopes along random unit directions "
              f"(a step of {e['step']:g}, against the true field's, whose RMS is "
              f"{next(iter(e['models'].values()))['true_slope_rms']:.3f}):\n")
        rows = ["| model | Cert. / L_data | test MSE | MSE by distance quartile (nearest to farthest) | slope error "
                "(RMS) |", "|---|---|---|---|---|"]
        for name, m in e["models"].items():
            cert = "–" if m["certified"] is None else f"{m['certified'] / m['lipschitz_data']:.3f}"
            rows.append(f"| {name} | {cert} | {m['test_mse']:.2e} | "
                        + " / ".join(f"{v:.2e}" for v in m["mse_by_distance_quartile"])
                        + f" | {m['slope_error_rms']:.3f} |")
        print("\n".join(rows) + "\n")
        k, p1 = e["models"].get("kirszbraun"), e["models"].get("p1")
        if k and p1:
            ratios = [a / b for a, b in zip(k["mse_by_distance_quartile"], p1["mse_by_distance_quartile"])]
            print(f"At every distance from the data the Kirszbraun interpolant's test MSE is "
                  f"{min(ratios):.0f}–{max(ratios):.0f}x P1's, and its slopes are off by {k['slope_error_rms']:.2f} "
                  f"against P1's {p1['slope_error_rms']:.3f} ({k['slope_error_rms'] / p1['slope_error_rms']:.0f}x, "
                  f"about {(k['slope_error_rms'] / p1['slope_error_rms']) ** 2:.0f}x in a squared error that grows "
                  "with the distance to the data). At the least constant an extension may take any slopes that "
                  "keep the constant, and the Lipschitz-minimal ones are not the field's; P1's network, with a "
                  f"certificate {p1['certified'] / p1['lipschitz_data']:.2f}x L_data, has slopes close to the "
                  "field's. The theorem bounds both by the same (l_f + l_g) h; what separates their errors is how "
                  "well the slopes between the data match g.")
            table = _test_mse(recs or {}, "p1_sandwich")
            if table is not None:
                print(f"(The three models are fitted again for this measurement: P1's test MSE here is "
                      f"{p1['test_mse']:.2e}, Table I's record {table:.2e}; a LipNet fit differs between machines.)")
    if plan_path.exists():
        p = json.loads(plan_path.read_text())
        ok = p["observed_sup_error"] <= p["theorem_3"] and p["theorem_3"] <= p["target"]
        print(f"\n**The sample plan.** For a target sup error {p['target']:g}, Theorem 3 read backwards (any "
              f"interpolant with constant at most l_g = {p['plan_constant'] / 2:.4f}, so c = 2 l_g, probability 0.95) "
              f"asks for N = {p['planned_n']:,} uniform points (`lipfit bound --plan --target`). Sampled, fitted "
              f"by the midpoint extension (l_f = {p['l_f']:.3f} <= l_g): Theorem 3's bound {p['theorem_3']:.3f}, "
              f"Corollary 1 {p['corollary_1']:.3f} (certified), observed {p['observed_sup_error']:.3f}: "
              + ("the plan holds." if ok else "THE PLAN DID NOT HOLD: this is a bug; please report it."))


WHY = {  # (title, the likely reason) for each kind of difference; the figures are in the row lines
    "mlp": ("lipfit's MLP setup, tanh", "Adam, then a Levenberg-Marquardt polish, trains far past the paper's "
            "train error (MSE ~1e-12 against 1e-9). That polish is the minimum-norm correction of the linearised "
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
               "train error grows with the decay, but the short Adam phase stops near train MSE 2e-4 where the "
               "paper's training reached 1e-9 to 1e-5 at wd <= 0.1, and this MLP setup did not overfit in the "
               "first place, so the decay has no test error to win back (the paper-like rows show the paper's "
               "trend)."),
    "mlp_paper_wd": ("Weight decay (Table II, the paper-like setup)", "The paper-like setup (100,000 Adam steps "
                     "on the cosine schedule) with AdamW's decoupled decay. Its rows follow the paper's trend: "
                     "the train error grows with the decay while the empirical Lipschitz constant and the test "
                     "error fall. Both stay below the paper's at small decay because this setup's MLP overfits "
                     "less to begin with (Table I: test MSE 2.4e-2 here, 0.28 in the paper), so the rows differ "
                     "from the paper's in level, not in direction."),
    "mlp_wd_relu": ("Weight decay (Table II, lipfit's MLP setup, ReLU)", "As with tanh, 6,000 AdamW steps and no "
                    "polish; with ReLU they end near train MSE 5e-4 to 7e-4 and Emp. L / L_data near 1.25 at every "
                    "decay up to 0.1, so the decay changes neither the train error nor the Lipschitz constant "
                    "measurably (the short Adam phase, not the decay, sets the fit); above it the decay underfits "
                    "(train MSE 1.5e-3 at 0.5 to 1.9e-2 at 5)."),
    "mlp_paper_wd_relu": ("Weight decay (Table II, the paper-like setup, ReLU)", "100,000 AdamW steps on the "
                          "cosine schedule: the train error grows with the decay as in the paper (MSE 5.6e-8 at "
                          "wd 0.001 to 5.4e-4 at 5, paper 9.4e-10 to 0.76), but the ReLU MLP trained this way "
                          "does not overfit to begin with (Table I's mlp_paper_relu: Emp. L / L_data 1.67 where the "
                          "tanh one has 4.97), so the decay has little to remove: the test MSE stays at 2.6e-3 to "
                          "2.9e-3 up to wd 0.5 and falls only to 1.2e-3 at 5, Emp. L / L_data from 1.35-1.76 below "
                          "wd 0.5 to 1.20-1.31 from it. At wd 5 this network still fits the data (train MSE "
                          "5.4e-4), where the paper's ReLU network had 0.76 and lipfit's setup 1.9e-2."),
    "p1": ("P1", "P1 minimises max(eta, L_data) subject to interpolation, a non-convex problem: with another "
           "random draw and another optimiser (Adam, augmented Lagrangian, L-BFGS polish) lipfit reaches another "
           "local solution than the paper's."),
    "p2": ("P2 at a small rho", "P2 holds eta at (1 + rho) L_data by construction, so its certificate meets the "
           "cap exactly. The smaller rho, the less Lipschitz room there is to interpolate, and lipfit's "
           "optimiser (Adam, then the augmented Lagrangian's and the polish's L-BFGS steps, {minutes} here) "
           "stops at larger worst residuals than the paper's training, of unstated length."),
    "p3": ("P3 at a small rho", "P3 fixes eta = (1 + rho) L_data and minimises the MSE (2,000 Adam steps, then "
           "300 L-BFGS steps on the 8-th power mean, {minutes} here); the worst residuals still fall when the "
           "budget ends, so they stay above the paper's at rho <= 0.05."),
    "orthogonal": ("Orthogonal layers", "Each Cayley layer has norm 1 exactly, so the certificate is eta itself: "
                   "P1 ends at a larger eta than the paper's (another local solution of the same non-convex "
                   "problem), and at P2/P3's eta = 1.1 L_data the fit is looser than with Sandwich layers, more "
                   "so than in the paper."),
    "spectral": ("Spectral layers", "Each layer is divided by its largest singular value, so the certificate "
                 "is eta times a product of norms that are 1; in these rows the empirical constant found on D "
                 "is {emp_over_cert} of the certificate and the train MSE {train_mse}, where the paper reports "
                 "1e-4 at P2/P3's eta = 1.1 L_data; P1, which may raise eta, interpolates better and generalises "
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
        why = why.replace("{emp_over_cert}", _span([r["certify"]["lipschitz"]["empirical_lower"]
                                                     / r["certify"]["lipschitz"]["certified_upper"]
                                                     for r in members if r["certify"]["lipschitz"]["certified_upper"]],
                                                    ".2f"))
        why = why.replace("{train_mse}", _span([r["certify"]["train"]["mse"] for r in members], ".1e"))
        if "{minutes}" in why:  # the fit times of the rows below, from their records
            t = sorted(seconds.get(family, []))
            why = why.replace("{minutes}", "fit times not recorded" if not t else
                              f"{t[0] / 60:.1f} min" if t[0] == t[-1] else f"{t[0] / 60:.1f}–{t[-1] / 60:.1f} min")
        out.append(f"**{title}.** {why}".rstrip() + "\n")
        out.extend(rows)
        out.append("")
    return out[:-1] if out else out


def _span(values: list[float], fmt: str) -> str:
    """"a–b" (or "a") of VALUES, "–" when there are none."""
    if not values:
        return "–"
    lo, hi = format(min(values), fmt), format(max(values), fmt)
    return lo if lo == hi else f"{lo}–{hi}"


def _test_mse(recs: dict[str, dict], key: str) -> float | None:
    rec = recs.get(key)
    return None if rec is None or rec["certify"].get("test") is None else rec["certify"]["test"]["mse"]


def _emp_ratio(recs: dict[str, dict], key: str) -> float | None:
    rec = recs.get(key)
    if rec is None:
        return None
    lip = rec["certify"]["lipschitz"]
    return lip["empirical_lower"] / lip["data"]


def _agreement(flags) -> bool | None:
    """True when every flag holds, False when none does, None (partly) otherwise."""
    flags = list(flags)
    return True if all(flags) else False if not any(flags) else None


def _verdict(holds: bool | None, text: str) -> str:
    word = {True: "holds", False: "does not hold", None: "partly holds"}[holds]
    return f"{text} **{word}** here"


def _weight_decay_claim(recs: dict[str, dict], rows: dict, setup: str) -> str | None:
    """Table II's claim checked on one MLP setup's rows (None until three of them are recorded)."""
    wd = [(float(w), recs[k]) for w, k in zip(PAPER_T2, rows) if k in recs]  # rows are keyed like PAPER_T2
    small = [r for w, r in wd if w <= 0.01]
    mid = [r for w, r in wd if 0.05 <= w <= 1.0]
    if len(wd) < 3 or not small or not mid:
        return None
    t_small = min(r["certify"]["test"]["mse"] for r in small)
    t_mid = min(r["certify"]["test"]["mse"] for r in mid)
    e_small = min(r["certify"]["lipschitz"]["empirical_lower"] for r in small)
    e_mid = min(r["certify"]["lipschitz"]["empirical_lower"] for r in mid)
    # an improvement beyond the page's noise thresholds: test MSE by a factor 1.5, Emp. L by 10 %
    holds = _agreement((t_mid < t_small / 1.5, e_mid < e_small / 1.1))
    return "- " + _verdict(holds, f"Table II ({setup}), *\"increasing the weight decay reduces the empirical "
                           "Lipschitz bound and improves test accuracy\"* (best test MSE at wd <= 0.01 "
                           f"{t_small:.1e}, at 0.05-1.0 {t_mid:.1e}; least Emp. L {e_small:.3f} and {e_mid:.3f}; "
                           "read as lower by more than a factor 1.5 and 10 %):")


def _also(sims: dict[str, dict], keys: list[str], what: str) -> str:
    """"; N WHAT: largest MSE at 10 s V (key)" for the simulations of KEYS, or nothing."""
    if not keys:
        return ""
    worst = max(keys, key=lambda k: sims[k]["mse_end"] or 0.0)
    peak = max(keys, key=lambda k: sims[k]["mse_max"] or 0.0)
    return (f"; {len(keys)} {what}: largest MSE at 10 s {_f(sims[worst]['mse_end'])} ({worst}), over time "
            f"{_f(sims[peak]['mse_max'])} ({peak})")


class Verdicts(list):
    """The verdict lines of :func:`claims`, each also kept as (claim, verdict, evidence) for the
    page's summary table."""

    def __init__(self):
        super().__init__()
        self.summary: list[tuple[str, bool | None, str]] = []

    def append(self, line: str, claim: str = "", evidence: str = "") -> None:  # type: ignore[override]
        super().append(line)
        holds = (True if line.endswith("**holds** here") else False if line.endswith("**does not hold** here")
                 else None)
        self.summary.append((claim, holds, evidence))


def summary_table(verdicts: Verdicts) -> str:
    """One row a claim: the claim, the verdict, the evidence in a few words."""
    word = {True: "holds", False: "does not hold", None: "partly holds"}
    rows = ["| claim | verdict | evidence |", "|---|---|---|"]
    rows += [f"| {c} | **{word[h]}** | {e} |" for c, h, e in verdicts.summary]
    return "\n".join(rows)


def claims(recs: dict[str, dict], sims: dict[str, dict]) -> Verdicts:
    """A verdict line for each of the paper's figures and claims that the records can check."""
    out = Verdicts()
    lip, mlps = "p1_sandwich", [k for k in ("mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu") if k in recs]
    if lip in recs and mlps:
        worse = {k: _test_mse(recs, k) / _test_mse(recs, lip) for k in mlps}
        holds = _agreement(v > 10 for v in worse.values())
        out.append("- " + _verdict(holds, "*\"The test error of the MLP is significantly larger\"* (than LipNet-P1's; "
                   "test MSE ratio MLP / P1: " + ", ".join(f"{k} {v:.3g}" for k, v in worse.items()) +
                   "; *significantly* read as more than 10x):"), "the MLP's test error is significantly larger than P1's",
                   f"MLP / P1 test MSE {min(worse.values()):.3g}–{max(worse.values()):.3g} over {len(worse)} MLP setups")
        big = {k: _emp_ratio(recs, k) for k in mlps}
        holds = _agreement(v > 2 for v in big.values())
        out.append("- " + _verdict(holds, "*\"consistent with its large Lipschitz bound\"* (Emp. L / L_data, paper "
                   f"{76.1062 / PAPER_L_DATA:.1f}: " + ", ".join(f"{k} {v:.2f}" for k, v in big.items()) +
                   f"; LipNet-P1 {_emp_ratio(recs, lip):.2f}; large read as more than 2):"),
                   "consistent with the MLP's large Lipschitz bound",
                   f"Emp. L / L_data {min(big.values()):.2f}–{max(big.values()):.2f} (paper {76.1062 / PAPER_L_DATA:.1f})")
    # Figs. 2-3 are about the interpolating networks: Table I's and the further draws' (the Table II
    # MLPs, regularised away from interpolation, are reported beside the verdict, not in it)
    drawn = [k for k in DRAW_ROWS if k in sims]
    trail = lambda keys: ", ".join(f"{k}: largest {_f(sims[k]['mse_max'])}, at 10 s {_f(sims[k]['mse_end'])}"  # noqa: E731
                                   for k in keys)
    lipnets = [k for k in SIMULATED if not k.startswith("mlp") and k in sims]
    if lipnets:
        judged = lipnets + [k for k in drawn if not k.startswith("mlp")]
        ok = [sims[k]["mse_max"] is not None and sims[k]["mse_max"] < 1e-3 and sims[k]["mse_end"] < sims[k]["mse_max"]
              for k in judged]
        out.append("- " + _verdict(_agreement(ok),
                   "Fig. 2, *\"the MSE simulation error of LipNet remains below 1e-3 and decreases\"* ("
                   + trail(lipnets) + _also(sims, judged[len(lipnets):], "further draws") + "):"),
                   "Fig. 2: LipNet's simulation MSE stays below 1e-3 and decreases",
                   f"{sum(ok)} of {len(ok)} LipNet simulations")
    sim_mlps = [k for k in SIMULATED if k.startswith("mlp") and k in sims]
    if sim_mlps:
        judged = sim_mlps + [k for k in drawn if k.startswith("mlp")]
        ok = [sims[k]["mse_end"] is not None and sims[k]["mse_end"] >= 0.1 for k in judged]
        decayed = [k for k in T2_ALL if k in sims]
        out.append("- " + _verdict(_agreement(ok),
                   "Figs. 2-3, *\"the MSE simulation error of MLP quickly increases to 0.1 and remains above\"* ("
                   + trail(sim_mlps) + _also(sims, judged[len(sim_mlps):], "further draws")
                   + _also(sims, decayed, "Table II MLPs, not in the verdict (weight decay)") + "):"),
                   "Figs. 2-3: the MLP's simulation MSE rises to 0.1 and stays above",
                   f"{sum(ok)} of {len(ok)} interpolating MLP simulations")
    if lip in recs and mlps:
        rough = {k: _emp_ratio(recs, k) / _emp_ratio(recs, lip) for k in mlps}
        holds = _agreement(v > 2 for v in rough.values())
        out.append("- " + _verdict(holds, "Fig. 4, *\"the MLP produces a non-smooth field\"* (read from the "
                   "empirical Lipschitz constant on D, MLP / LipNet-P1: " + ", ".join(f"{k} {v:.2f}" for k, v in rough.items())
                   + "; the field plots are in the figures below):"),
                   "Fig. 4: the MLP's field is not smooth",
                   f"Emp. L MLP / P1 {min(rough.values()):.2f}–{max(rough.values()):.2f} (non-smooth read as > 2)")
    for prefix, (setup, _text) in T2_SETUPS.items():
        line = _weight_decay_claim(recs, T2_ROWS[prefix], setup)
        if line:
            out.append(line, f"Table II ({setup}): weight decay lowers Emp. L and the test error",
                       line[line.index("(best test MSE") + 1:line.index("; read as")])
    per_draw = {k: [(seed, _test_mse(recs, name) / _test_mse(recs, p1)) for (seed, name), (_s, p1)
                    in zip(_draws(k), _draws(lip)) if name in recs and p1 in recs] for k in ("mlp", "mlp_paper")}
    if any(len(v) > 1 for v in per_draw.values()):
        flags = [r > 10 for v in per_draw.values() for _seed, r in v]
        out.append("- " + _verdict(_agreement(flags), "Over the data draws, *\"the test error of the MLP is "
                   "significantly larger\"* (test MSE ratio MLP / P1 per data seed: " + "; ".join(
                       f"{k} " + ", ".join(f"seed {seed} {r:.3g}" for seed, r in v) for k, v in per_draw.items() if v)
                   + "):"), "over the data draws, the MLP's test error is significantly larger",
                   f"{sum(flags)} of {len(flags)} (setup, draw) pairs above 10x")
    rows = {k: _test_mse(recs, k) for k in ("p1_sandwich", "p2_sandwich_0.1", "p3_sandwich_0.1") if k in recs}
    if len(rows) == 3:
        # every draw with a P1 row and at least one rival (P2 is fitted on draw 0 only; every row has
        # network seed 0)
        per_draw = []
        for seed in (0, *DRAWS):
            names = {k: (k if seed == 0 else f"{k}_data{seed}") for k in rows}
            got = {k: _test_mse(recs, n) for k, n in names.items() if n in recs}
            if "p1_sandwich" in got and len(got) > 1:
                per_draw.append((seed, got))
        wins = [min(got, key=got.get) == "p1_sandwich" for _seed, got in per_draw]
        counts = {k: sum(1 for _s, g in per_draw if k in g) for k in rows}
        means = {k: sum(g[k] for _s, g in per_draw if k in g) / counts[k] for k in rows if counts[k]}
        out.append("- " + _verdict(_agreement(wins), "*\"P1 achieves the best overall performance\"* (test MSE per "
                   "data seed: " + "; ".join(f"seed {seed} " + ", ".join(f"{k} {v:.2e}" for k, v in got.items())
                                             for seed, got in per_draw)
                   + "; mean over the draws " + ", ".join(f"{k} {v:.2e}" for k, v in means.items())
                   + "; judged draw by draw, network seed 0 only, P2 on draw 0 only):"),
                   "P1 achieves the best overall performance",
                   f"P1 lowest test MSE on {sum(wins)} of {len(wins)} draws; mean P1 {means['p1_sandwich']:.2e}"
                   + "".join(f", {k.split('_')[0].upper()} {v:.2e}"
                             + ("" if counts[k] == len(per_draw) else f" ({counts[k]} draw{'s' * (counts[k] > 1)})")
                             for k, v in means.items() if k != "p1_sandwich"))
    layers = {k: recs[k]["certify"] for k in ("p1_sandwich", "p1_orthogonal", "p1_spectral") if k in recs}
    if len(layers) == 3:
        # the reading the paper's own Table III supports: the certificate (Cert. / L_data) and the fit
        # of the training data (train MSE) rank Sandwich, Orthogonal, Spectral; on test MSE the
        # paper's own spectral row (7.2e-4) beats its Sandwich one (1.2e-3), so test MSE is shown, not judged
        order = ["p1_sandwich", "p1_orthogonal", "p1_spectral"]
        cert = {k: r["lipschitz"]["certified_upper"] / r["lipschitz"]["data"] for k, r in layers.items()}
        train = {k: r["train"]["mse"] for k, r in layers.items()}
        test = {k: r["test"]["mse"] for k, r in layers.items()}
        best = (min(cert, key=cert.get) == order[0], min(train, key=train.get) == order[0])
        second = (sorted(cert, key=cert.get)[1] == order[1], sorted(train, key=train.get)[1] == order[1])
        out.append("- " + _verdict(_agreement(best), "Table III, *\"Sandwich layers produce tightest Lipschitz "
                   "bounds and best approximation accuracy\"* (P1; accuracy read as the fit of the training data, "
                   "the reading under which the paper's own table holds: Cert. / L_data " + ", ".join(
                       f"{k} {v:.3f}" for k, v in cert.items()) + "; train MSE " + ", ".join(
                       f"{k} {v:.2e}" for k, v in train.items()) + "; test MSE, not judged (the paper's spectral "
                   "row beats its Sandwich one there) " + ", ".join(f"{k} {v:.2e}" for k, v in test.items()) + "):"),
                   "Table III: Sandwich layers give the tightest bounds and the best accuracy",
                   f"Sandwich first on {sum(best)} of 2 (Cert. / L_data, train MSE)")
        out.append("- " + _verdict(_agreement(second), "Table III, *\"closely followed by Orthogonal\"* (Orthogonal "
                   "second by Cert. / L_data and by train MSE, as above):"),
                   "Table III: closely followed by Orthogonal", f"Orthogonal second on {sum(second)} of 2")
    _more_claims(recs, sims, out)
    return out


def _train(recs: dict[str, dict], key: str, what: str = "max") -> float:
    return recs[key]["certify"]["train"][what]


def _more_claims(recs: dict[str, dict], sims: dict[str, dict], out: Verdicts) -> None:
    """The claims of the paper's text beyond its tables' headline comparisons, each under a stated reading."""
    nets = [k for k in ("p1_sandwich", "mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu") if k in recs]
    if "p1_sandwich" in nets and len(nets) > 1:
        ok = [_train(recs, k) <= 1e-3 for k in nets]
        out.append("- " + _verdict(_agreement(ok), "*\"the dataset can be interpolated by both models\"* (LipNet-P1 and the MLPs; "
                   "read as train Max <= 1e-3, the paper's MLP 9.8e-4: " + ", ".join(
                       f"{k} {_train(recs, k):.1e}" for k in nets) + "):"),
                   "LipNet-P1 and the MLP both interpolate", f"train Max <= 1e-3 for {sum(ok)} of {len(ok)}")
    mlps = [k for k in ("mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu") if k in sims]
    if mlps:
        ok = [(sims[k]["mse_end"] or 0.0) > 1e-2 for k in mlps]
        out.append("- " + _verdict(_agreement(ok), "Fig. 3, *\"The MLP model converges to a different equilibrium point\"* "
                   "(read as a simulation MSE above 1e-2 at 10 s, where the true trajectories have settled: "
                   + ", ".join(f"{k} {_f(sims[k]['mse_end'])}" for k in mlps) + "):"),
                   "Fig. 3: the MLP converges to a different equilibrium",
                   f"MSE at 10 s above 1e-2 for {sum(ok)} of {len(ok)} MLP setups")
    if "p1_sandwich" in recs:
        r = _emp_ratio(recs, "p1_sandwich")
        out.append("- " + _verdict(r <= 1.5, "Fig. 4, *\"LipNet preserves the smooth structure across different x2\"* (read from the "
                   f"empirical Lipschitz constant on D: P1's Emp. L / L_data {r:.2f}; smooth read as at most 1.5):"),
                   "Fig. 4: the LipNet's field is smooth", f"P1 Emp. L / L_data {r:.2f}")
    for prefix, (setup, _text) in T2_SETUPS.items():
        rows = [k for k in T2_ROWS[prefix] if k in recs]
        low, high = f"{prefix}_0.001", f"{prefix}_1.0"
        if low in rows and high in rows:
            cost = _train(recs, high, "mse") / max(_train(recs, low, "mse"), 1e-300)
            certs = [recs[k]["certify"]["lipschitz"]["certified_upper"] for k in rows]
            out.append("- " + _verdict(cost > 100, f"Table II ({setup}), *\"does not yield certified Lipschitz "
                       f"bounds and comes at the cost of significantly worse interpolation performance\"* (train MSE at wd 1.0 / at wd 0.001: {cost:.3g}, costs read as more "
                       "than 100x; no certificate comes from the training, the a-posteriori bounds of `certify` are "
                       "at " + _span([c / recs[k]["certify"]["lipschitz"]["data"] for c, k in zip(certs, rows) if c],
                                     ".1f") + " L_data):"),
                       f"Table II ({setup}): weight decay costs interpolation", f"train MSE x{cost:.3g} from wd 0.001 to 1.0")
    spec = [k for k in ("p1_spectral", "p2_spectral_0.1", "p3_spectral_0.1") if k in recs]
    sand = {"p1_spectral": "p1_sandwich", "p2_spectral_0.1": "p2_sandwich_0.1", "p3_spectral_0.1": "p3_sandwich_0.1"}
    pairs = [(k, sand[k]) for k in spec if sand[k] in recs]
    if pairs:
        def worse(k: str, base: str) -> bool:
            ratio = (recs[k]["certify"]["lipschitz"]["certified_upper"] / recs[base]["certify"]["lipschitz"]["certified_upper"])
            return _train(recs, k, "mse") > 10 * _train(recs, base, "mse") or ratio > 1.2
        ok = [worse(k, b) for k, b in pairs]
        out.append("- " + _verdict(_agreement(ok), "Table III, *\"performance was significantly worse with the "
                   "spectral layer\"* (against the Sandwich row of the same method; read as a train MSE more than 10x or a "
                   "certificate more than 1.2x the Sandwich one: " + ", ".join(
                       f"{k} train MSE {_train(recs, k, 'mse'):.1e} vs {_train(recs, b, 'mse'):.1e}, Cert. "
                       f"{recs[k]['certify']['lipschitz']['certified_upper'] / recs[b]['certify']['lipschitz']['certified_upper']:.2f}x"
                       for k, b in pairs) + "):"),
                   "Table III: spectral layers are significantly worse", f"{sum(ok)} of {len(ok)} methods")


COMMANDS = {
    "record": lambda out, name, certify_json: _dump(record(Path(out), name, Path(certify_json))),
    "record-simulation": lambda sim_json: _dump(record_simulation(json.loads(Path(sim_json).read_text()))),
    "record-bound": lambda bound_json: _dump(record_bound(json.loads(Path(bound_json).read_text()))),
    "page": lambda records: page(Path(records)),
    # the model lists report.sh works through, one name a line (this file is their one source)
    "names": lambda which: print("\n".join({"models": MODELS, "plotted": PLOTTED, "simulated": SIM_ROWS}[which])),
}


def _dump(obj: dict) -> None:
    print(json.dumps(obj, indent=1, sort_keys=True))


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: make_results.py {{{'|'.join(COMMANDS)}}} ARGS...")
    COMMANDS[sys.argv[1]](*sys.argv[2:])
