"""The results page's theory sections, read from the records of theory.py and `lipfit bound`.

* the sup error against N (Corollary 1, Theorem 3, observed) and Theorem 3's sample plan;
* Theorem 1 for the exact Kirszbraun row, and why that row generalises worse than LipNet-P1;
* Theorem 2 for the LipNet rows: (2 l_g + rho) h + 2 eps with rho = Cert. - L_data, eps their train Max;
* Proposition 1: the simulation-error curves of `bound` beside the simulations' observed error.

Each section prints Markdown; the verdicts also go to the page's summary table.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

WORD = {True: "holds", False: "does not hold", None: "partly holds"}
VIOLATED = "THE BOUND IS VIOLATED: this is a bug; please report it."


def load(records: Path, name: str) -> dict | None:
    path = records / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def agreement(flags) -> bool | None:
    """True when every flag holds, False when none does, None (partly) otherwise."""
    flags = list(flags)
    return True if all(flags) else False if not any(flags) else None


def _grouped(records: Path, kind: str, key: str) -> dict:
    """theory.py's KIND records (theory_KIND_*.json) grouped by their KEY field, each group in
    increasing N."""
    out: dict = {}
    for p in sorted(records.glob(f"theory_{kind}_*.json")):
        r = json.loads(p.read_text())
        out.setdefault(r[key], []).append(r)
    return {k: sorted(v, key=lambda r: r["n"]) for k, v in out.items()}


def rate_records(records: Path) -> dict[str, list[dict]]:
    """theory.py's rate records, by method, in increasing N."""
    return _grouped(records, "rate", "method")


def noise_records(records: Path) -> dict[float, list[dict]]:
    """theory.py's noise records, by noise bound (increasing), in increasing N."""
    return dict(sorted(_grouped(records, "noise", "noise").items()))


def noise_section(records: Path) -> tuple[str, bool | None, str] | None:
    """Theorem 2's noise term against N beside the noiseless rate at the same N and data seeds;
    returns the summary row.  The paper's reading: more data gives limited gains when the noise is
    not reduced (the noisy observed error falls by less from the smallest to the largest N than the
    noiseless one), and vice versa (removing the noise gains less at the smallest N than at the
    largest)."""
    noisy = noise_records(records)
    clean = {r["n"]: r for r in rate_records(records).get("midpoint", [])}
    if not noisy:
        return None
    print("\n**Noise against data (Theorem 2's eps terms).** The rate's draws (the same N and data seeds) with "
          "every output moved by at most eps-bar, fitted by the midpoint extension within eps-bar of each output "
          "(eps = eps-bar), beside the noiseless rows:\n")
    lines = ["| eps-bar | N | l_f | Corollary 1 | observed | noiseless observed | noisy / noiseless |",
             "|---|---|---|---|---|---|---|"]
    verdicts = []
    for delta, rows in noisy.items():
        for r in rows:
            c = clean.get(r["n"])
            clean_err = "–" if c is None else format(c["observed_sup_error"], ".3f")
            cost = "–" if c is None else format(r["observed_sup_error"] / c["observed_sup_error"], ".2f")
            lines.append(f"| {delta:g} | {r['n']:,} | {r['l_f']:.3f} | {r['corollary_1']:.3f} | "
                         f"{r['observed_sup_error']:.3f} | {clean_err} | {cost} |")
        both = [r for r in rows if r["n"] in clean]
        if len(both) > 1:
            a, b = both[0], both[-1]
            gain_noisy = a["observed_sup_error"] / b["observed_sup_error"]
            gain_clean = clean[a["n"]]["observed_sup_error"] / clean[b["n"]]["observed_sup_error"]
            cost_small = a["observed_sup_error"] / clean[a["n"]]["observed_sup_error"]
            cost_large = b["observed_sup_error"] / clean[b["n"]]["observed_sup_error"]
            flags = (gain_noisy < gain_clean, cost_small < cost_large)
            verdicts.append((delta, a["n"], b["n"], gain_noisy, gain_clean, cost_small, cost_large, flags))
    print("\n".join(lines) + "\n")
    if not verdicts:
        return None
    holds = agreement(f for v in verdicts for f in v[-1])
    for delta, n0, n1, gn, gc, cs, cl, _f in verdicts:
        print(f"- eps-bar = {delta:g}: from N = {n0:,} to {n1:,} the observed error falls {gn:.2f}x with noise "
              f"against {gc:.2f}x without; the noise costs {cs:.2f}x at N = {n0:,} and {cl:.2f}x at N = {n1:,}.")
    print(f"- Theorem 2's reading, *\"arbitrarily increasing the size of the dataset will provide limited gains if "
          f"the measurement noise is not also addressed, and vice-versa\"* (read as a smaller gain from N with "
          f"noise, and a smaller cost of the noise at small N): **{WORD[holds]}** here.")
    d = verdicts[0]
    return ("more data gives limited gains unless the noise is also reduced, and vice versa", holds,
            f"eps-bar {d[0]:g}: gain from N {d[3]:.2f}x (noiseless {d[4]:.2f}x); noise costs {d[5]:.2f}x at N = "
            f"{d[1]:,}, {d[6]:.2f}x at N = {d[2]:,}")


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


def theory_section(records: Path, p1_test_mse: float | None = None) -> list[tuple[str, bool | None, str]]:
    """The rate of the sup error in N, the noise's share, Theorem 1 for the Kirszbraun row, why that
    row generalises worse than P1, and Theorem 3's sample plan (theory.py's records); P1_TEST_MSE is
    Table I's.  Returns the summary rows of the exact extension's rate and of the noise."""
    rates = rate_records(records)
    plan_path = records / "theory_plan.json"
    if not rates and not plan_path.exists():
        return []
    summary = []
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
            print(f"- {method}: from N = {rows[0]['n']:,} to {rows[-1]['n']:,} the certified bound falls like "
                  f"N^{slope:.3f}, the theorem's shape like N^{want:.3f} over the same range (within 25 % "
                  f"read as the theorem's rate): **{WORD[holds]}** here; every bound is above the observed error: "
                  f"{'yes' if all(r['observed_sup_error'] <= r['corollary_1'] for r in rows) else 'NO (a bug)'}.")
            if method == "midpoint":
                summary.append(("Theorem 3: the sup error bound shrinks like (log N / N)^(1/n)", holds,
                                f"exact extension, N = {rows[0]['n']:,}–{rows[-1]['n']:,}: N^{slope:.3f} against "
                                f"N^{want:.3f} ([theory](#theory-the-sup-error-against-n-and-a-sample-plan))"))
    if "p1" not in rates:
        print("- LipNet-P1 at N = 300 and 1,000: not run yet (`make full` fits them).")
    if (records.parent / "figs" / "theory_rate.png").exists():
        print("\n![the sup error against N](figs/theory_rate.png)")
    row = noise_section(records)
    summary += [row] if row is not None else []
    t1_path = records / "theory_theorem1.json"
    if t1_path.exists():
        t = json.loads(t1_path.read_text())
        ok = t["observed_sup_error"] <= t["bound"]
        print(f"\n**Theorem 1 for Table I's Kirszbraun row.** The exact Lipschitz-minimal interpolant of draw 0 "
              f"(constant L_data = {t['lipschitz_data']:.4f}): its sup error on D is at most (L_data + l_g) h = "
              f"({t['l_f']:.4f} + {t['l_g']:.4f}) x {t['covering_radius']['upper']:.4f} plus its residual and "
              f"evaluation error = {t['bound']:.3f} ({'certified' if t['certified'] else 'not certified'}); observed "
              f"{t['observed_sup_error']:.3f}: " + ("the bound holds." if ok else VIOLATED))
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
            if p1_test_mse is not None:
                print(f"(The three models are fitted again for this measurement, outside the sweep that fitted "
                      f"Table I: P1's test MSE here is {p1['test_mse']:.2e}, Table I's record {p1_test_mse:.2e}.)")
    if plan_path.exists():
        p = json.loads(plan_path.read_text())
        ok = p["observed_sup_error"] <= p["theorem_3"] and p["theorem_3"] <= p["target"]
        print(f"\n**The sample plan.** For a target sup error {p['target']:g}, Theorem 3 read backwards (any "
              f"interpolant with constant at most l_g = {p['plan_constant'] / 2:.4f}, so c = 2 l_g, probability 0.95) "
              f"asks for N = {p['planned_n']:,} uniform points (`lipfit bound --plan --target`). Sampled, fitted "
              f"by the midpoint extension (l_f = {p['l_f']:.3f} <= l_g): Theorem 3's bound {p['theorem_3']:.3f}, "
              f"Corollary 1 {p['corollary_1']:.3f} (certified), observed {p['observed_sup_error']:.3f}: "
              + ("the plan holds." if ok else "THE PLAN DID NOT HOLD: this is a bug; please report it."))
    return summary


UP = 1 + 1e-12  # the page's sums of recorded float64 figures, rounded up (a few ulps of relative error)


def corollary1_section(records: Path, names) -> None:
    """`lipfit bound --check` of each model in NAMES that has a bound record: Corollary 1 (certified)."""
    got = [(k, b) for k in names if (b := load(records, f"bound_{k}")) is not None]
    if not got:
        return
    print("\n## A-priori bounds of the LipNets (Corollary 1)\n")
    print("`lipfit bound --check` on each model: the covering radius h (a certified bracket), the model's "
          "certificate l_f, the paper's system's proven l_g, and the certified sup-error bound "
          "(l_f + l_g) h + eps, with its tight form and the data-driven bound b(x), against the observed sup "
          "error (20,000 uniform points and a local search).\n")
    rows = ["| model | h | l_f | l_g | Corollary 1 | tight form | b(x), max | observed | holds |",
            "|---|---|---|---|---|---|---|---|---|"]
    for k, b in got:
        h = b["covering_radius"]
        data = b.get("sup_error_bound_data")
        ok = b["observed_sup_error"] <= b["sup_error_bound"]
        rows.append(f"| {k} | [{h['lower']:.4f}, {h['upper']:.4f}] | {b['l_f']:.4f} | {b['l_g']:.4f} "
                    f"({b['l_g_source']}) | {b['sup_error_bound']:.3f} | {b['sup_error_bound_tight']:.3f} | "
                    f"{'–' if data is None else format(data, '.3f')} | {b['observed_sup_error']:.3f} | "
                    f"{'yes' if ok else 'NO'} |")
    print("\n".join(rows) + "\n")
    if all(b["observed_sup_error"] <= b["sup_error_bound"] for _k, b in got):
        print("Every bound holds and, for a domain this size, is conservative, as the theorem's form predicts.")
    else:
        print(VIOLATED)


def theorem2_rows(recs: dict[str, dict], keys, h: float, lg: float) -> list[dict]:
    """Theorem 2's bound for each LipNet row of KEYS on the draw whose covering radius's upper end
    is H, for the true field's constant LG: rho = Cert. - L_data (L_data is the least constant of
    an interpolant) and eps the train Max, so that (l_g + Cert.) h + eps <= (2 l_g + rho) h + 2 eps
    follows from Corollary 1 because L_data <= l_g on noiseless data."""
    rows = []
    for key in keys:
        rec = recs.get(key)
        if rec is None or rec["certify"].get("test") is None or rec["certify"]["lipschitz"]["certified_upper"] is None:
            continue
        r = rec["certify"]
        cert, data, eps = r["lipschitz"]["certified_upper"], r["lipschitz"]["data"], r["train"]["max"]
        rho = cert - data
        rows.append({"key": key, "rho": rho, "rho_rel": rho / data, "eps": eps,
                     "corollary_1": ((lg + cert) * h + eps) * UP, "theorem_2": ((2 * lg + rho) * h + 2 * eps) * UP,
                     "observed": r["test"]["max"]})
    return rows


def theorem2_section(recs: dict[str, dict], keys, bound: dict | None) -> tuple[str, bool | None, str] | None:
    """Theorem 2 for the LipNet rows of KEYS (draw 0), with h and l_g from BOUND (that draw's
    `bound` record); returns the summary row."""
    if bound is None:
        return None
    h, lg = bound["covering_radius"]["upper"], bound["l_g"]
    rows = theorem2_rows(recs, keys, h, lg)
    if not rows:
        return None
    print("\n## Theorem 2 for the LipNet rows\n")
    print(f"A network within rho of the least Lipschitz constant has sup error at most (2 l_g + rho) h + 2 eps "
          f"(Theorem 2). For each LipNet row of draw 0: rho = Cert. - L_data (L_data is the least constant of "
          f"an interpolant; for P2 and P3 it is their cap's rho times L_data), eps the train Max, h = "
          f"{h:.4f} (the covering radius's certified upper end) and l_g = {lg:.4f} (the system's proven constant). "
          "The bound follows from Corollary 1's (l_g + Cert.) h + eps, shown beside it, because L_data <= l_g. "
          "Both are sums of the records' figures rounded up; the observed figure is the test Max (the largest "
          "error at 10,000 test points, a lower estimate of the sup error).\n")
    lines = ["| model | rho (/ L_data) | eps (train Max) | Corollary 1 | Theorem 2 | test Max | Theorem 2 / test Max |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        rho = f"{r['rho']:.4f} ({r['rho_rel']:.3f})".replace("-0.0000 (-0.000)", "0.0000 (0.000)")  # cap = L_data
        lines.append(f"| {r['key']} | {rho} | {r['eps']:.1e} | {r['corollary_1']:.3f} | "
                     f"{r['theorem_2']:.3f} | {r['observed']:.3f} | {r['theorem_2'] / r['observed']:.1f} |")
    print("\n".join(lines) + "\n")
    ok = [r["observed"] <= r["theorem_2"] for r in rows]
    holds = True if all(ok) else False
    spread = [r["theorem_2"] / r["observed"] for r in rows]
    print(f"- Theorem 2, *the sup error is at most (2 l_g + rho) h + 2 eps*: **{WORD[holds]}** here for "
          f"{sum(ok)} of {len(ok)} rows (the bound {min(spread):.1f}–{max(spread):.1f}x the observed error; it "
          f"is {min(r['theorem_2'] / r['corollary_1'] for r in rows):.2f}–"
          f"{max(r['theorem_2'] / r['corollary_1'] for r in rows):.2f}x Corollary 1's, the price of l_g in place "
          "of L_data)." + ("" if holds else " " + VIOLATED))
    return ("Theorem 2: sup error <= (2 l_g + rho) h + 2 eps for the LipNets", holds,
            f"{sum(ok)} of {len(ok)} LipNet rows; bound {min(spread):.1f}–{max(spread):.1f}x the test Max "
            "([Theorem 2](#theorem-2-for-the-lipnet-rows))")


CURVES = {"contraction": "Proposition 1 (delta-BIBO gain of a verified contraction metric)",
          "gain": "a given incremental gain", "gronwall": "Grönwall (needs no stability of g)"}


def proposition1_records(records: Path, names) -> list[tuple[str, dict, dict]]:
    """(name, its bound record's simulation curves, its simulation record) of each model of NAMES
    whose records both have the curves (`bound`'s and the largest error over the trajectories)."""
    got = []
    for k in names:
        b, sim = load(records, f"bound_{k}"), load(records, f"sim_{k}")
        if b and b.get("simulation") and sim and sim.get("max_error"):
            got.append((k, b["simulation"], sim))
    return got


def proposition1_section(records: Path, names) -> tuple[str, bool | None, str] | None:
    """Proposition 1's simulation-error curves (`bound`'s, with delta its best certified sup bound)
    beside the largest error over the simulated trajectories, for each model of NAMES with both
    records; returns the summary row."""
    got = proposition1_records(records, names)
    if not got:
        return None
    print("\n## Proposition 1: the simulation error\n")
    print("If the true system is delta-BIBO stable and the learned field keeps D forward-invariant, the "
          "simulation error from any initial condition in D stays below the stability gain of the field's sup "
          "error delta on D (Proposition 1). `lipfit bound` verifies the gain for the paper's system with a "
          "contraction metric (LMIs proven at the box's vertices; the system's Jacobian is affine) and checks "
          "the box's invariance under the true and the learned fields by certified face tests; the Grönwall "
          "curve needs no stability but grows exponentially. delta is the best certified sup bound; the curve "
          "with the observed sup error as delta is an estimate, not certified. Beside them, the largest "
          "||x_f - x_g|| over the simulated test initial conditions.\n")
    verdicts = []
    for k, s, sim in got:
        t, seen = s["t"], sim["max_error"]["max"]
        names_ = [c for c in CURVES if c in s["curves"]]
        head = ["t", "observed (largest)", *(f"{c} ({'certified' if s['curves'][c]['certified'] else 'not certified'})"
                                          for c in names_), "contraction, delta observed (estimate)"]
        lines = [f"**{k}** (delta = {s['delta']:.3f}; {sim['n']} initial conditions):\n",
                 "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        emp = s.get("empirical") or [None] * len(t)
        for i, ti in enumerate(t):
            vals = [s["curves"][c]["values"][i] for c in names_]
            lines.append(f"| {ti:g} | {seen[i]:.2e} | " + " | ".join(f"{v:.3g}" for v in vals)
                         + f" | {'–' if emp[i] is None else format(emp[i], '.3g')} |")
        print("\n".join(lines) + "\n")
        for c in names_:
            why = s["curves"][c]["not_certified_because"]
            print(f"- {c}: " + ("certified." if why is None else f"not certified: {why}."))
        certified = [c for c in names_ if s["curves"][c]["certified"]]
        below = {c: all(o is not None and o <= v for o, v in zip(seen, s["curves"][c]["values"])) for c in names_}
        prop = "contraction" in names_ and s["curves"]["contraction"]["certified"]
        holds = (False if any(not below[c] for c in certified) else True if prop and below["contraction"] else None)
        verdicts.append((k, holds, below.get("contraction"), prop))
        print(f"- {k}: the observed error stays below " + ", ".join(
            f"{c} {'yes' if below[c] else 'NO'}" for c in names_) + ("" if holds is not False else ". " + VIOLATED)
            + ".\n")
    if (records.parent / "figs" / "proposition1.png").exists():
        print("![Proposition 1's curve and the observed simulation error](figs/proposition1.png)\n")
    if any(not p for _k, _h, _b, p in verdicts):
        print("D itself is forward-invariant for a learned field only if that field points into D on every face. "
              "Where the true field is tangent to a face (for the paper's system, v1 = -x1 + x3 vanishes on the face "
              "x1 = 2 where x3 = 2), a field within delta of it may point out, so Proposition 1 then needs a smaller "
              "forward-invariant set D_f inside D, which `lipfit bound` does not construct: where that is the case "
              "the curve is shown, but its hypothesis is not proven.\n")
    flags = [h for _k, h, _b, _p in verdicts]
    holds = False if False in flags else True if all(f is True for f in flags) else None
    why = "; ".join(f"{k}: " + ("hypotheses proven, observed below" if h else
                                "D not proven invariant under the learned field" if not p else "observed above")
                    for k, h, _b, p in verdicts)
    print(f"- Proposition 1, *the simulation error stays within the stability gain of the sup error*: "
          f"**{WORD[holds]}** here ({why}).")
    return ("Proposition 1: the simulation error stays within the delta-BIBO bound", holds,
            f"{why} ([Proposition 1](#proposition-1-the-simulation-error))")
