"""Write RESULTS.md: lipfit's measured numbers beside the paper's (Tables I-III, Figs. 2-4).

Usage (called by report.sh):
    python make_results.py record OUT NAME CERTIFY_JSON > results/NAME.json
    python make_results.py record-simulation SIM_JSON > results/sim_NAME.json
    python make_results.py record-bound BOUND_JSON > results/bound_NAME.json
    python make_results.py page RESULTS_DIR > RESULTS.md
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

# The paper's reported rows: (train MSE, train Max, test MSE, test Max, Emp. L, Cert. L)
PAPER_T1 = {
    "mlp": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "mlp_relu": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),  # the paper does not name its activation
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


PAPER_L_DATA = 4.3282  # L_data of the paper's draw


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
            "fit_argv": prov.get("argv"), "lipfit_version": prov.get("lipfit_version"),
            "libraries": prov.get("libraries"), "machine": _machine()}


def record_simulation(sim: dict) -> dict:
    """The summary of a `simulate --json` run that the page reports (not the whole curves)."""
    finite = [v for v in sim["mse"] if v is not None]
    return {"n": sim["n"], "t_final": sim["t"][-1], "method": sim["method"], "dt": sim["dt"],
            "mse_end": sim["mse"][-1], "mse_max": max(finite) if finite else None,
            "left_domain": sim["left_domain"], "blown_up": sim["blown_up"], "machine": _machine()}


def record_bound(b: dict) -> dict:
    """The Corollary-1 figures of a `bound --check --json` run."""
    keep = ("l_f", "l_g", "l_g_source", "covering_radius", "sup_error_bound", "sup_error_bound_tight")
    data = b.get("sup_error_bound_data")
    return {**{k: b[k] for k in keep}, "sup_error_bound_data": None if data is None else data["upper"],
            "observed_sup_error": b["check"]["observed_sup_error"], "machine": _machine()}


def _machine() -> str:
    from lipfit.provenance import cpu_description

    return f"{platform.machine()}, {cpu_description()}, Python {platform.python_version()}"


def table(recs: dict[str, dict], paper: dict, l_data: float | None) -> str:
    """One line per paper row: lipfit's measured numbers (or "not run") beside the paper's."""
    lines = ["| model | train MSE | train Max | test MSE | test Max | Emp. L | Cert. L | Cert. / L_data | "
             "fit time | paper: train MSE / test MSE / Emp. L / Cert. L |", "|---" * 10 + "|"]
    for key, p in paper.items():
        ref = "– (not in the paper)" if p is None else (
            f"{_f(p[0])} / {_f(p[2])} / {p[4]:.4f} / {_f(p[5] if len(p) > 5 else None, '.4f')}")
        rec = recs.get(key)
        if rec is None:
            lines.append(f"| {key} | not run | | | | | | | | {ref} |")
            continue
        r = rec["certify"]
        lip, test = r["lipschitz"], r["test"] or {}
        cert = lip["certified_upper"]
        ratio = "–" if cert is None or not l_data else f"{cert / l_data:.3f}"
        t = rec.get("fit_seconds")
        lines.append(f"| {key} | {_f(r['train']['mse'])} | {_f(r['train']['max'])} | {_f(test.get('mse'))} | "
                     f"{_f(test.get('max'), '.2f')} | {lip['empirical_lower']:.4f} | {_f(cert, '.4f')} | {ratio} | "
                     f"{'–' if t is None else f'{t / 60:.1f} min'} | {ref} |")
    return "\n".join(lines)


def page(records: Path) -> None:
    """Print RESULTS.md from the records in RECORDS."""
    recs = {k: rec for k in (*PAPER_T1, "kirszbraun", *PAPER_T2_ROWS, *PAPER_T3)
            if (rec := _load(records, k)) is not None}
    l_data = next((r["certify"]["lipschitz"]["data"] for r in recs.values()), None)
    total = len({**PAPER_T1, **PAPER_T2_ROWS, **PAPER_T3}) + 1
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
              "Cert. / L_data with the paper's (P1: 5.3692 / 4.3282 = 1.24).\n")
    if len(machines) > 1:
        print("The records come from more than one machine (each record names its own): fit times compare "
              "only between rows of the same machine.\n")
    at_once = sorted({r["fits_at_once"] for r in recs.values() if r.get("fits_at_once")})
    print("Fit times are the wall-clock time of each `lipfit fit` as run by full.sh, one torch thread per fit"
          + (f", {' or '.join(map(str, at_once))} fits at a time" if at_once else
             ", two fits at a time (full.sh's default)") + "; they are as run, not benchmarks "
          "(`benchmarks/bench_fit.py` times a fit alone).\n")
    print("## Table I (Sandwich layers; MLP baseline; exact Kirszbraun extension as an extra row)\n")
    print(table(recs, {**PAPER_T1, "kirszbraun": None}, l_data))
    print("\n## Table II (MLP, weight decay)\n")
    print(table(recs, PAPER_T2_ROWS, l_data))
    print("\n## Table III (layers; rho = 0.1 for P2 and P3)\n")
    print(table(recs, PAPER_T3, l_data))
    diffs = differences(recs, {**PAPER_T1, **PAPER_T2_ROWS, **PAPER_T3})
    if diffs:
        print("\n## Where lipfit differs from the paper\n")
        print("Beyond the different random draw (L_data 4.1062 here, 4.3282 in the paper), which shifts every "
              "Lipschitz column, these rows differ by more than noise (test MSE by more than a factor 1.5, "
              "train Max by more than a factor 10, Cert. / L_data by more than 10 %):\n")
        print("\n".join(diffs))
    print("\n## Simulation (Figs. 2-4)\n")
    for key in ("p1_sandwich", "mlp"):
        sim = _load(records, f"sim_{key}")
        if sim is None:
            print(f"- {key}: not simulated yet.")
            continue
        print(f"- {key}: {sim['n']} test initial conditions over {sim['t_final']:g} s ({sim['method']}, dt = "
              f"{sim['dt']:g}); MSE at the end {_f(sim['mse_end'])}, largest MSE over time {_f(sim['mse_max'])}; "
              f"{sim['left_domain']} trajectories left D, {sim['blown_up']} blew up.")
        for fig in ("error", "trajectory", "field_mid", "field_high"):
            if (records.parent / "figs" / f"{key}_{fig}.png").exists():
                print(f"  ![{key} {fig}](figs/{key}_{fig}.png)")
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


WHY = {  # the likely reason for each family's difference; the figures are in the line itself
    "mlp": "lipfit's MLP baseline (tanh, 6,000 Adam steps, then a Levenberg-Marquardt polish) is trained to "
           "interpolation as the paper's was (train MSE ~1e-12 here, 1e-9 in the paper), and generalises far "
           "better than the paper's MLP and than every LipNet: a smooth interpolant of 527 well-spread points of "
           "this smooth field. The paper does not name its MLP's activation or optimiser; the failure mode it "
           "reports does not appear here.",
    "mlp_relu": "The same MLP with ReLU (lipfit's default before; L-BFGS polish, since Levenberg-Marquardt "
                "needs a smooth network) stops short of interpolation (train MSE ~6e-7) and does not show "
                "the paper's failure mode either.",
    "mlp_wd": "lipfit's weight decay is AdamW's decoupled decay during the 6,000 Adam steps, with no polish "
              "after it (a polish of the plain MSE would undo the decay). Like the paper's, the train error "
              "grows with wd, but this short Adam phase stops near train MSE 2e-4 where the paper's training, "
              "of unstated length, reached 1e-9 to 1e-5 at wd <= 0.1; and lipfit's MLP did not overfit in "
              "the first place (see the mlp row), so weight decay has no test error to win back.",
    "p2": "Lipfit's P2 meets the constraint eta <= (1 + rho) L_data exactly but interpolates loosely: the "
          "augmented Lagrangian plus the polish at fixed eta leave larger worst training residuals than the "
          "paper reports.",
    "p3": "P3 fixes eta = (1 + rho) L_data and minimises the MSE; lipfit's Adam + L-BFGS training leaves larger "
          "worst training residuals than the paper reports.",
    "p1": "P1 minimises max(eta, L_data) subject to interpolation, a non-convex problem: with another "
          "random draw and another optimiser (Adam, augmented Lagrangian, L-BFGS polish) lipfit reaches "
          "another local solution than the paper's.",
    "p1_orthogonal": "With orthogonal layers the certificate is eta itself (each Cayley layer has norm 1 "
                     "exactly), and lipfit's P1 ends at a larger eta than the paper's: the same "
                     "non-convex problem as for the other layers, another local solution.",
}


def _family(key: str) -> str:
    return key if key in WHY else "mlp_wd" if key.startswith("mlp_wd") else key.split("_")[0]


def differences(recs: dict[str, dict], paper: dict) -> list[str]:
    """Rows whose test MSE differs from the paper's by more than a factor 1.5, whose train Max
    differs by more than a factor 10, or whose Cert. / L_data differs by more than 10 %, with the
    numbers and the likely reason."""
    out = []
    for key, rec in recs.items():
        p, r = paper.get(key), rec["certify"]
        if p is None or r.get("test") is None:
            continue
        test, train_max = r["test"]["mse"], r["train"]["max"]
        notes = []
        if not (p[2] / 1.5 <= test <= p[2] * 1.5):
            notes.append(f"test MSE {test:.1e} vs {p[2]:.1e} ({'lower' if test < p[2] else 'higher'})")
        if not (p[1] / 10 <= train_max <= p[1] * 10):
            notes.append(f"train Max {train_max:.1e} vs {p[1]:.1e} ({'lower' if train_max < p[1] else 'higher'})")
        lip = r["lipschitz"]
        if p[5] is not None and lip["certified_upper"] is not None:  # compare Cert. / L_data
            ours, theirs = lip["certified_upper"] / lip["data"], p[5] / PAPER_L_DATA
            if abs(ours / theirs - 1) > 0.1:
                notes.append(f"Cert. / L_data {ours:.3f} vs {theirs:.3f} ({'lower' if ours < theirs else 'higher'})")
        if notes:
            out.append(f"- **{key}**: {'; '.join(notes)}. {WHY.get(_family(key), '')}".rstrip())
    return out


PAPER_T2_ROWS = {f"mlp_wd_{k}": v + (None,) for k, v in PAPER_T2.items()}

COMMANDS = {
    "record": lambda out, name, certify_json: _dump(record(Path(out), name, Path(certify_json))),
    "record-simulation": lambda sim_json: _dump(record_simulation(json.loads(Path(sim_json).read_text()))),
    "record-bound": lambda bound_json: _dump(record_bound(json.loads(Path(bound_json).read_text()))),
    "page": lambda records: page(Path(records)),
}


def _dump(obj: dict) -> None:
    print(json.dumps(obj, indent=1, sort_keys=True))


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        sys.exit(f"usage: make_results.py {{{'|'.join(COMMANDS)}}} ARGS...")
    COMMANDS[sys.argv[1]](*sys.argv[2:])
