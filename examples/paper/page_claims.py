"""The results page's verdicts on the paper's claims, computed from the records, each under a
stated reading and, for a comparison, run by run over every recorded draw and network seed.
"""

from __future__ import annotations

from page_rows import (
    DRAW_ROWS,
    PAPER_L_DATA,
    PAPER_T1,
    SEED_ROWS,
    SIMULATED,
    T2_ALL,
    T2_ROWS,
    T2_SETUPS,
    by_run,
    cell,
    cert_over_data,
    emp_ratio,
    mse_on_test,
    paired_runs,
    recorded_runs,
    run_label,
    runs_of,
    span,
    train_fig,
)
from page_theory import WORD, agreement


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
    rows = ["| claim | verdict | evidence |", "|---|---|---|"]
    rows += [f"| {c} | **{WORD[h]}** | {e} |" for c, h, e in verdicts.summary]
    return "\n".join(rows)


def _verdict(holds: bool | None, text: str) -> str:
    return f"{text} **{WORD[holds]}** here"


def _also(sims: dict[str, dict], keys: list[str], what: str) -> str:
    """"; N WHAT: largest MSE at 10 s V (key)" for the simulations of KEYS, or nothing."""
    if not keys:
        return ""
    worst = max(keys, key=lambda k: sims[k]["mse_end"] or 0.0)
    peak = max(keys, key=lambda k: sims[k]["mse_max"] or 0.0)
    return (f"; {len(keys)} {what}: largest MSE at 10 s {cell(sims[worst]['mse_end'])} ({worst}), over time "
            f"{cell(sims[peak]['mse_max'])} ({peak})")


def claims(recs: dict[str, dict], sims: dict[str, dict]) -> Verdicts:
    """A verdict line for each of the paper's figures and claims that the records can check."""
    out = Verdicts()
    lip, mlps = "p1_sandwich", [k for k in ("mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu") if k in recs]
    if lip in recs and mlps:
        worse = {k: mse_on_test(recs, k) / mse_on_test(recs, lip) for k in mlps}
        holds = agreement(v > 10 for v in worse.values())
        out.append("- " + _verdict(holds, "*\"The test error of the MLP is significantly larger\"* (than LipNet-P1's; "
                   "test MSE ratio MLP / P1: " + ", ".join(f"{k} {v:.3g}" for k, v in worse.items()) +
                   "; *significantly* read as more than 10x):"),
                   "the MLP's test error is significantly larger than P1's",
                   f"MLP / P1 test MSE {min(worse.values()):.3g}–{max(worse.values()):.3g} over {len(worse)} "
                   "MLP setups")
        big = {name: emp_ratio(recs, name) for k in mlps for name in recorded_runs(recs, k)}
        holds = agreement(v > 2 for v in big.values())
        out.append("- " + _verdict(holds, "*\"consistent with its large Lipschitz bound\"* (Emp. L / L_data over "
                   f"every draw and seed, paper {76.1062 / PAPER_L_DATA:.1f}: " + ", ".join(
                       f"{k} {v:.2f}" for k, v in big.items()) + "; LipNet-P1 " + span(
                       [emp_ratio(recs, n) for n in recorded_runs(recs, lip)], ".2f")
                   + "; large read as more than 2):"),
                   "consistent with the MLP's large Lipschitz bound",
                   f"Emp. L / L_data {min(big.values()):.2f}–{max(big.values()):.2f} "
                   f"(paper {76.1062 / PAPER_L_DATA:.1f})")
    # Figs. 2-3 are about the interpolating networks: Table I's and the further draws' (the Table II
    # MLPs, regularised away from interpolation, are reported beside the verdict, not in it)
    drawn = [k for k in (*DRAW_ROWS, *SEED_ROWS) if k in sims]  # the further draws and network seeds
    trail = lambda keys: ", ".join(  # noqa: E731
        f"{k}: largest {cell(sims[k]['mse_max'])}, at 10 s {cell(sims[k]['mse_end'])}" for k in keys)
    lipnets = [k for k in SIMULATED if not k.startswith("mlp") and k in sims]
    if lipnets:
        judged = lipnets + [k for k in drawn if not k.startswith("mlp")]
        ok = [sims[k]["mse_max"] is not None and sims[k]["mse_max"] < 1e-3 and sims[k]["mse_end"] < sims[k]["mse_max"]
              for k in judged]
        out.append("- " + _verdict(agreement(ok),
                   "Fig. 2, *\"the MSE simulation error of LipNet remains below 1e-3 and decreases\"* ("
                   + trail(lipnets) + _also(sims, judged[len(lipnets):], "further draws and seeds") + "):"),
                   "Fig. 2: LipNet's simulation MSE stays below 1e-3 and decreases",
                   f"{sum(ok)} of {len(ok)} LipNet simulations")
    sim_mlps = [k for k in SIMULATED if k.startswith("mlp") and k in sims]
    if sim_mlps:
        judged = sim_mlps + [k for k in drawn if k.startswith("mlp")]
        ok = [sims[k]["mse_end"] is not None and sims[k]["mse_end"] >= 0.1 for k in judged]
        decayed = [k for k in T2_ALL if k in sims]
        out.append("- " + _verdict(agreement(ok),
                   "Figs. 2-3, *\"the MSE simulation error of MLP quickly increases to 0.1 and remains above\"* ("
                   + trail(sim_mlps) + _also(sims, judged[len(sim_mlps):], "further draws and seeds")
                   + _also(sims, decayed, "Table II MLPs, not in the verdict (weight decay)") + "):"),
                   "Figs. 2-3: the MLP's simulation MSE rises to 0.1 and stays above",
                   f"{sum(ok)} of {len(ok)} interpolating MLP simulations")
    if lip in recs and mlps:
        rough = {name: emp_ratio(recs, name) / emp_ratio(recs, p1) for k in mlps
                 for name, p1 in paired_runs(recs, k, lip)}
        holds = agreement(v > 2 for v in rough.values())
        out.append("- " + _verdict(holds, "Fig. 4, *\"the MLP produces a non-smooth field\"* (read from the "
                   "empirical Lipschitz constant on D, MLP / LipNet-P1 of the same draw and seed: " + ", ".join(
                       f"{k} {v:.2f}" for k, v in rough.items()) + "; the field plots are in the figures below):"),
                   "Fig. 4: the MLP's field is not smooth",
                   f"Emp. L MLP / P1 {min(rough.values()):.2f}–{max(rough.values()):.2f} (non-smooth read as > 2)")
    for prefix, (setup, _text) in T2_SETUPS.items():
        _weight_decay_claim(recs, prefix, setup, out)
    per_run = {k: [(data, net, mse_on_test(recs, name) / mse_on_test(recs, p1)) for (data, net, name), (_d, _n, p1)
                   in zip(runs_of(k), runs_of(lip)) if name in recs and p1 in recs] for k in ("mlp", "mlp_paper")}
    if any(len(v) > 1 for v in per_run.values()):
        flags = [r > 10 for v in per_run.values() for _d, _n, r in v]
        out.append("- " + _verdict(agreement(flags), "Over the data draws and network seeds, *\"the test error of "
                   "the MLP is significantly larger\"* (test MSE ratio MLP / P1 per run, the same data and network "
                   "seed for both: " + "; ".join(f"{k} " + ", ".join(f"data {d}, net {n}: {r:.3g}" for d, n, r in v)
                                                 for k, v in per_run.items() if v)
                   + "):"), "over the data draws and network seeds, the MLP's test error is significantly larger",
                   f"{sum(flags)} of {len(flags)} (setup, run) pairs above 10x")
    rivals = ("p1_sandwich", "p2_sandwich_0.1", "p3_sandwich_0.1")
    if all(k in recs for k in rivals):
        # every run (data seed, network seed) with a P1 row and at least one rival, judged run by run
        per_run = {run: {k: r["test"]["mse"] for k, r in got.items()} for run, got in by_run(recs, rivals).items()
                   if "p1_sandwich" in got and len(got) > 1}
        wins = [min(got, key=got.get) == "p1_sandwich" for got in per_run.values()]
        counts = {k: sum(1 for g in per_run.values() if k in g) for k in rivals}
        means = {k: sum(g[k] for g in per_run.values() if k in g) / counts[k] for k in rivals if counts[k]}
        out.append("- " + _verdict(agreement(wins), "*\"P1 achieves the best overall performance\"* (test MSE per "
                   "run, data seed and network seed: " + "; ".join(
                       f"{run_label(run)}: " + ", ".join(f"{k} {v:.2e}" for k, v in got.items())
                       for run, got in per_run.items())
                   + "; mean over the runs " + ", ".join(f"{k} {v:.2e}" for k, v in means.items())
                   + "; judged run by run):"),
                   "P1 achieves the best overall performance",
                   f"P1 lowest test MSE in {sum(wins)} of {len(wins)} runs (data and network seeds); mean P1 "
                   f"{means['p1_sandwich']:.2e}" + "".join(
                       f", {k.split('_')[0].upper()} {v:.2e}"
                       + ("" if counts[k] == len(per_run) else f" ({counts[k]} run{'s' * (counts[k] > 1)})")
                       for k, v in means.items() if k != "p1_sandwich"))
    _layer_claims(recs, out)
    _more_claims(recs, sims, out)
    return out


def _more_claims(recs: dict[str, dict], sims: dict[str, dict], out: Verdicts) -> None:
    """The claims of the paper's text beyond its tables' headline comparisons, each under a stated reading."""
    nets = [n for k in ("p1_sandwich", "mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu")
            for n in recorded_runs(recs, k)]
    if "p1_sandwich" in nets and len(nets) > 1:
        ok = [train_fig(recs, k) <= 1e-3 for k in nets]
        out.append("- " + _verdict(agreement(ok), "*\"the dataset can be interpolated by both models\"* (LipNet-P1 "
                   f"and the MLPs; read as train Max <= 1e-3, the paper's MLP {PAPER_T1['mlp'][1]:.1e}: " + ", ".join(
                       f"{k} {train_fig(recs, k):.1e}" for k in nets) + "):"),
                   "LipNet-P1 and the MLP both interpolate", f"train Max <= 1e-3 for {sum(ok)} of {len(ok)}")
    mlps = [n for k in ("mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu") for _d, _n, n in runs_of(k) if n in sims]
    if mlps:
        ok = [(sims[k]["mse_end"] or 0.0) > 1e-2 for k in mlps]
        out.append("- " + _verdict(agreement(ok), "Fig. 3, *\"The MLP model converges to a different equilibrium "
                   "point\"* (read as a simulation MSE above 1e-2 at 10 s, where the true trajectories have settled: "
                   + ", ".join(f"{k} {cell(sims[k]['mse_end'])}" for k in mlps) + "):"),
                   "Fig. 3: the MLP converges to a different equilibrium",
                   f"MSE at 10 s above 1e-2 for {sum(ok)} of {len(ok)} MLP runs (setups, draws, seeds)")
    if "p1_sandwich" in recs:
        r = {n: emp_ratio(recs, n) for n in recorded_runs(recs, "p1_sandwich")}
        out.append("- " + _verdict(agreement(v <= 1.5 for v in r.values()), "Fig. 4, *\"LipNet preserves the smooth "
                   "structure across different x2\"* (read from the empirical Lipschitz constant on D: P1's Emp. L / "
                   "L_data over every draw and seed " + ", ".join(f"{k} {v:.2f}" for k, v in r.items())
                   + "; smooth read as at most 1.5):"),
                   "Fig. 4: the LipNet's field is smooth", f"P1 Emp. L / L_data {span(list(r.values()), '.2f')}")
    for prefix, (setup, _text) in T2_SETUPS.items():
        _decay_cost_claim(recs, prefix, setup, out)
    _validation_claim(recs, out)
    _spectral_claim(recs, out)


def _decay_runs(recs: dict[str, dict], prefix: str) -> dict[tuple[int, int], list[tuple[float, dict]]]:
    """{run: [(weight decay, certify row), ...]} of one Table II setup, the decays in Table II's order."""
    return {run: [(float(k[len(prefix) + 1:]), r) for k, r in rows.items()]
            for run, rows in by_run(recs, T2_ROWS[prefix]).items()}


def _weight_decay_claim(recs: dict[str, dict], prefix: str, setup: str, out: Verdicts) -> None:
    """Table II's trend on one MLP setup, judged in every run with three or more decays recorded
    (at least one at wd <= 0.01 and one at 0.05-1.0): the best test MSE and the least Emp. L of the
    larger decays lower than the small decays' by more than the page's noise thresholds (a factor
    1.5 and 10 %). A run with fewer decays than Table II's names the ones it read."""
    flags, parts = [], []
    for run, wd in _decay_runs(recs, prefix).items():
        small = [r for w, r in wd if w <= 0.01]
        mid = [r for w, r in wd if 0.05 <= w <= 1.0]
        if len(wd) < 3 or not small or not mid:
            continue
        t_small, t_mid = (min(r["test"]["mse"] for r in rows) for rows in (small, mid))
        e_small, e_mid = (min(r["lipschitz"]["empirical_lower"] for r in rows) for rows in (small, mid))
        flags += [t_mid < t_small / 1.5, e_mid < e_small / 1.1]
        read = "" if len(wd) == len(T2_ROWS[prefix]) else " (wd " + ", ".join(str(w) for w, _r in wd) + ")"
        parts.append(f"{run_label(run)}{read}: best test MSE {t_small:.1e} and {t_mid:.1e}, least Emp. L "
                     f"{e_small:.3f} and {e_mid:.3f}")
    if not flags:
        return
    out.append("- " + _verdict(agreement(flags), f"Table II ({setup}), *\"increasing the weight decay reduces the "
               "empirical Lipschitz bound and improves test accuracy\"* (wd <= 0.01 against 0.05-1.0, run by run: "
               + "; ".join(parts) + "; read as lower by more than a factor 1.5 and 10 %):"),
               f"Table II ({setup}): weight decay lowers Emp. L and the test error",
               f"{sum(flags)} of {len(flags)} readings (test MSE, Emp. L) over {len(parts)} "
               f"run{'s' * (len(parts) > 1)}")


def _decay_cost_claim(recs: dict[str, dict], prefix: str, setup: str, out: Verdicts) -> None:
    """Table II's cost of weight decay on one setup, in every run with wd 0.001 and 1.0 recorded: the
    train MSE at 1.0 more than 100x the one at 0.001; beside it the a-posteriori certificates."""
    costs, certs = {}, []
    for run, wd in _decay_runs(recs, prefix).items():
        rows = dict(wd)
        if 0.001 in rows and 1.0 in rows:
            costs[run] = rows[1.0]["train"]["mse"] / max(rows[0.001]["train"]["mse"], 1e-300)
        certs += [cert_over_data(r) for _w, r in wd
                  if r["lipschitz"]["certified_upper"]]
    if not costs:
        return
    out.append("- " + _verdict(agreement(c > 100 for c in costs.values()), f"Table II ({setup}), *\"does not yield "
               "certified Lipschitz bounds and comes at the cost of significantly worse interpolation performance\"* "
               "(train MSE at wd 1.0 / at wd 0.001, run by run: " + ", ".join(
                   f"{run_label(run)} {c:.3g}" for run, c in costs.items()) + "; costs read as more than 100x; no "
               "certificate comes from the training, the a-posteriori bounds of `certify` are at "
               + span(certs, ".1f") + " L_data):"),
               f"Table II ({setup}): weight decay costs interpolation",
               f"train MSE x{span(list(costs.values()), '.3g')} from wd 0.001 to 1.0 over {len(costs)} "
               f"run{'s' * (len(costs) > 1)}")


def _validation_claim(recs: dict[str, dict], out: Verdicts) -> None:
    """Weight decay needs a validation set to choose its coefficient, Lipschitz-minimal interpolation
    only the training data: read as P1 (no hyperparameter) within a factor 1.5 of the best test MSE
    of each Table II setup (the decay a validation set would pick at best), run by run (P1 of the
    same data and network seed), in every run with three or more of the setup's decays recorded."""
    p1 = {run: got["p1_sandwich"]["test"]["mse"] for run, got in by_run(recs, ["p1_sandwich"]).items()}
    ok, parts = [], []
    for prefix, (setup, _t) in T2_SETUPS.items():
        for run, wd in _decay_runs(recs, prefix).items():
            tests = [r["test"]["mse"] for _w, r in wd if r.get("test")]
            if run not in p1 or len(tests) < 3:
                continue
            ok.append(p1[run] <= 1.5 * min(tests))
            parts.append(f"{setup}, {run_label(run)}: P1 {p1[run]:.2e}, best {min(tests):.2e}, worst "
                         f"{max(tests):.2e} over {len(tests)} decays")
    if not ok:
        return
    out.append("- " + _verdict(agreement(ok), "*\"choosing the right regularization hyperparameter requires a "
               "separate validation data set, whereas Lipschitz-minimal interpolation can be applied with access only "
               "to training data\"* (read as LipNet-P1, with no hyperparameter, within a factor 1.5 of the best "
               "weight decay of each Table II setup, run by run: " + "; ".join(parts) + "):"),
               "weight decay needs a validation set; Lipschitz-minimal interpolation only the training data",
               f"P1 within 1.5x of the best decay in {sum(ok)} of {len(ok)} (Table II setup, run) pairs")


LAYERS = ("sandwich", "orthogonal", "spectral")
LAYER_ROWS = {"P1": "p1_{}", "P2": "p2_{}_0.1", "P3": "p3_{}_0.1"}  # Table III's row of each method and layer


def _layer_runs(recs: dict[str, dict]) -> dict[tuple[int, int], dict[str, dict[str, dict]]]:
    """{run: {method: {layer: certify row}}} of Table III's rows over every recorded run."""
    runs: dict[tuple[int, int], dict[str, dict[str, dict]]] = {}
    for method, row in LAYER_ROWS.items():
        for run, got in by_run(recs, [row.format(layer) for layer in LAYERS]).items():
            runs.setdefault(run, {})[method] = {layer: got[row.format(layer)] for layer in LAYERS
                                                if row.format(layer) in got}
    return runs


def _layer_claims(recs: dict[str, dict], out: Verdicts) -> None:
    """Table III's claims, run by run (data seed, network seed), under the reading the paper's own
    table supports: the certificate (P1's Cert. / L_data; P2 and P3 fix it at 1.1 L_data by
    construction) and the fit of the training data (each method's train MSE). Test MSE is shown,
    not judged: there the paper's own spectral P1 row (7.2e-4) beats its Sandwich one (1.2e-3)."""
    first, second, parts = [], [], []
    misses: dict[str, list[str]] = {"first": [], "second": []}  # the readings where the order differs
    for run, methods in _layer_runs(recs).items():
        readings = [("P1 Cert. / L_data", {k: cert_over_data(r) for k, r in methods.get("P1", {}).items()}, ".3f")]
        readings += [(f"{m} train MSE", {k: r["train"]["mse"] for k, r in layers.items()}, ".1e")
                     for m, layers in methods.items()]
        readings = [(what, vals, fmt) for what, vals, fmt in readings if len(vals) > 1]
        for what, vals, fmt in readings:
            order = sorted(vals, key=vals.get)
            first.append(order[0] == "sandwich")
            if len(order) == 3:
                second.append(order[1] == "orthogonal")
            ranked = f"{run_label(run)}, {what} " + " < ".join(f"{k} {format(vals[k], fmt)}" for k in order)
            if order[0] != "sandwich":
                misses["first"].append(ranked)
            if len(order) == 3 and order[1] != "orthogonal":
                misses["second"].append(ranked)
        test = {k: r["test"]["mse"] for k, r in methods.get("P1", {}).items() if r.get("test")}
        if readings:
            parts.append(f"{run_label(run)}: " + "; ".join(
                f"{what} " + ", ".join(f"{k} {format(v, fmt)}" for k, v in vals.items())
                for what, vals, fmt in readings)
                + ("; P1 test MSE, not judged, " + ", ".join(f"{k} {v:.2e}" for k, v in test.items()) if len(test) > 1
                   else ""))
    if first:
        out.append("- " + _verdict(agreement(first), "Table III, *\"Sandwich layers produce tightest Lipschitz "
                   "bounds and best approximation accuracy\"* (accuracy read as the fit of the training data, the "
                   "reading under which the paper's own table holds; Sandwich lowest, run by run: "
                   + " | ".join(parts) + "):"),
                   "Table III: Sandwich layers give the tightest bounds and the best accuracy",
                   f"Sandwich first on {sum(first)} of {len(first)} (P1's Cert. / L_data, each method's train MSE; "
                   f"{len(parts)} run{'s' * (len(parts) > 1)})" + "".join(f"; not on {m}" for m in misses["first"]))
    if second:
        out.append("- " + _verdict(agreement(second), "Table III, *\"closely followed by Orthogonal\"* (Orthogonal "
                   "second by the same readings, in every run and method with all three layers, figures above):"),
                   "Table III: closely followed by Orthogonal", f"Orthogonal second on {sum(second)} of {len(second)}"
                   + "".join(f"; not on {m}" for m in misses["second"]))


def _spectral_claim(recs: dict[str, dict], out: Verdicts) -> None:
    """Table III's spectral rows against the Sandwich row of the same method and run: worse read as
    a train MSE more than 10x or a certificate more than 1.2x the Sandwich one."""
    ok, parts = [], []
    for run, methods in _layer_runs(recs).items():
        for m, layers in methods.items():
            if "spectral" in layers and "sandwich" in layers:
                sp, sw = layers["spectral"], layers["sandwich"]
                ratio = sp["lipschitz"]["certified_upper"] / sw["lipschitz"]["certified_upper"]
                ok.append(sp["train"]["mse"] > 10 * sw["train"]["mse"] or ratio > 1.2)
                parts.append(f"{m} {run_label(run)} train MSE {sp['train']['mse']:.1e} vs {sw['train']['mse']:.1e}, "
                             f"Cert. {ratio:.2f}x")
    if ok:
        out.append("- " + _verdict(agreement(ok), "Table III, *\"performance was significantly worse with the "
                   "spectral layer\"* (against the Sandwich row of the same method and run; read as a train MSE more "
                   "than 10x or a certificate more than 1.2x the Sandwich one: " + "; ".join(parts) + "):"),
                   "Table III: spectral layers are significantly worse",
                   f"{sum(ok)} of {len(ok)} (method, run) pairs")
