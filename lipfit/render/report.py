"""Human-readable rendering (rich) of summaries; JSON output is produced elsewhere from the same dicts."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table


def fmt(v: Any, digits: int = 4) -> str:
    """Numbers as a person reads them in a table: 2 significant digits in e-notation when small."""
    if v is None:
        return "-"
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v == 0:
            return "0"
        if abs(v) < 1e-2 or abs(v) >= 1e5:
            return f"{v:.1e}"
        return f"{v:.{digits}f}"
    return str(v)


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table (cells' | escaped), ending with a newline."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def render_info(summary: dict[str, Any], console: Console) -> None:
    table = Table(title=f"{summary['file']}  ({summary['format']} {summary['format_version']})",
                  show_header=False)
    table.add_column("key", style="bold")
    table.add_column("value")
    exported = summary.get("export")
    if exported:
        cert = exported.get("certified_lipschitz")
        table.add_row("exported as", f"{exported.get('export_format')} ({exported.get('dtype', '')})")
        table.add_row("backend / method", f"{exported.get('backend')} / {exported.get('method')}"
                      + (f" ({exported['layer']})" if exported.get("layer") else ""))
        table.add_row("certified Lipschitz", "none" if cert is None else
                      f"{fmt(cert)} ({exported.get('certificate_method')}); the model's {fmt(exported.get('model_certified_lipschitz'))}")
        if exported.get("certificate_scope"):
            table.add_row("certificate covers", exported["certificate_scope"])
        table.add_row("L_data", fmt(exported.get("lipschitz_data")))
        dom = exported.get("domain") or {}
        table.add_row("domain", ", ".join(f"{n} in [{fmt(lo)}, {fmt(hi)}]" for n, lo, hi in
                                          zip(dom.get("names", []), dom.get("lower", []), dom.get("upper", []))))
        check = exported.get("check") or {}
        table.add_row("check", f"outputs within {fmt(check.get('max_relative_difference'))} of the model at "
                      f"{check.get('points')} points (tolerance {fmt(check.get('tolerance'))})")
    model = summary.get("model")
    if model:
        cert = model["certificate"]
        table.add_row("backend / method", f"{model['backend']} / {model['method']}")
        table.add_row("layer", model["layer"] or "-")
        table.add_row("status", model["status"])
        if cert.get("rederived", True):
            table.add_row("certified Lipschitz",
                          f"{fmt(cert['lipschitz_upper'])} ({cert['method']}, {cert['domain']}; re-derived from "
                          "the parameters)" if cert["lipschitz_upper"] is not None
                          else f"none ({cert['method'] or 'not certified'})")
        else:
            table.add_row("stored Lipschitz", f"{fmt(cert['stored'])} (stored in the file, unchecked: {cert['note']})")
        if cert.get("rederived") and cert.get("note"):
            table.add_row("stored certificate", cert["note"])
        table.add_row("parameters", str(model["n_parameters"]))
        auto = (model.get("config") or {}).get("auto")
        if isinstance(auto, dict):
            curve = auto.get("curve", {})
            asked = auto.get("requested", auto["parameter"])
            how = f" (searched by {auto['parameter']})" if asked != auto["parameter"] else ""
            table.add_row(f"{asked} auto", f"{auto['parameter']} = {fmt(auto['chosen'], 6)}{how}: "
                          f"{auto['folds']}-fold CV MSE {fmt(auto['cv_mse'])} ± {fmt(auto['fold_std'])} over folds; "
                          f"{len(curve.get('values', []))} values tried from {fmt(min(curve.get('values', [0])))} "
                          f"to {fmt(max(curve.get('values', [0])))}; scored by {auto['scored_by']}, seed {auto['seed']}")
        for ph in model.get("history") or []:
            parts = [f"{k.replace('_', ' ')} {fmt(ph[k])}" for k in ("loss", "mse", "max_residual", "eta")
                     if ph[k] is not None]
            table.add_row(f"phase {ph['phase']}", f"{ph['records']} records; last: " + ", ".join(parts))
    ds = summary.get("dataset")
    if ds:
        prefix = "training " if model else ""
        table.add_row(f"{prefix}points", f"{ds['n']} ({ds['n_inputs']} -> {ds['n_outputs']})")
        table.add_row("inputs", ", ".join(ds["input_names"]))
        table.add_row("outputs", ", ".join(ds["output_names"]))
        table.add_row("domain", " x ".join(f"[{fmt(lo)}, {fmt(hi)}]" for lo, hi in
                                           zip(ds["domain"]["lower"], ds["domain"]["upper"]))
                      + f"  ({ds['domain']['source']})")
        exact = "exact" if ds["lipschitz_data_exact"] else f"bracket up to {fmt(ds['lipschitz_data_upper'])}"
        table.add_row("L_data", f"{fmt(ds['lipschitz_data'], 6)} ({exact}; pair {ds['lipschitz_data_pair']})")
        metric = ds.get("metric") or {}
        if metric.get("label", "l2") != "l2":
            weights = metric.get("weights")
            table.add_row("metric", metric["label"] + (" (w = " + ", ".join(fmt(w) for w in weights) + ")"
                                                       if weights else "")
                          + ": every Lipschitz number is in ||diag(w) x||_p on the inputs")
        table.add_row("noise bound", f"{fmt(ds['noise_bound'])} ({ds['noise_source']})")
        per = ds.get("noise_bounds")
        if per:
            table.add_row("per-sample eps_i", ", ".join(f"{k} {fmt(v)}" for k, v in per.items()))
        traj = (ds.get("design") or {}).get("trajectories")
        if traj:
            dropped = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in traj["dropped"].items() if v) or "none"
            table.add_row("from trajectories", f"{traj['n_trajectories']} trajectories, {traj['n_measured']} states; "
                          f"sensor noise {fmt(traj['noise'])}, l_g {fmt(traj['lg'])} ({traj['lg_source']}); "
                          f"stride {traj['stride']}; dropped: {dropped}")
        table.add_row("generator", ds["generator"] or "-")
    for kind in ("trajectories", "predictions", "points"):
        for k, v in (summary.get(kind) or {}).items():
            table.add_row(k, str(v))
    prov = summary.get("provenance") or {}
    if prov:
        table.add_row("made by", f"lipfit {prov.get('lipfit_version', '?')} {prov.get('command', '')}")
        table.add_row("seed", str(prov.get("seed")))
        for name, digest in (prov.get("inputs") or {}).items():
            table.add_row("input", f"{name}  sha256 {digest[:12]}…")
    table.add_row("sha256", summary["sha256"])
    check = summary.get("checksum")
    if check is not None:
        table.add_row("checksum", f"sha256, {check['items_verified']} items verified" if check["present"]
                      else "none (written before lipfit 0.4: damage cannot be detected)")
    console.print(table)


def render_bound(b: dict[str, Any], console: Console) -> None:
    table = Table(title="lipfit bound", show_header=False)
    table.add_column("term", style="bold")
    table.add_column("value")
    table.add_column("meaning")
    h = b["covering_radius"]
    metric = (b.get("metric") or {}).get("label", "l2")
    if metric != "l2":
        table.add_row("metric", metric, "every distance and Lipschitz constant below is in this input norm")
    table.add_row("covering radius h", f"[{fmt(h['lower'])}, {fmt(h['upper'])}]", "sup over D of the distance to the nearest training input (certified bracket)")
    table.add_row("l_f", fmt(b["l_f"]), "the model's certified Lipschitz bound")
    table.add_row("l_g", f"{fmt(b['l_g'])} ({b['l_g_source']})", b.get("l_g_note", ""))
    low = b.get("l_g_lower")
    if low is not None:
        table.add_row("l_g lower bound", fmt(low["value"]),
                      "max (||y_i - y_j|| - 2 eps-bar) / ||x_i - x_j||: what the data prove "
                      + ("(certified)" if low["certified"] else f"only if the noise bound holds; NOT certified: "
                                                               f"{low['not_certified_because']}"))
    table.add_row("noise", fmt(b["noise"]), "eps-bar: ||y_i - g(x_i)|| <= it")
    table.add_row("train residual", fmt(b["train_residual"]), "eps: max ||f(x_i) - y_i||")
    table.add_row("sup error bound", fmt(b["sup_error_bound"]), "Corollary 1: (l_f + l_g) h + eps-bar + eps")
    if b.get("sup_error_bound_tight") is not None:
        table.add_row("tight sup error bound", fmt(b["sup_error_bound_tight"]), "sup_x min_i [(l_f + l_g)||x - x_i|| + r_i] + eps-bar")
    data = b.get("sup_error_bound_data")
    if data:
        table.add_row("data sup error bound", f"{fmt(data['upper'])}  (b >= {fmt(data['lower'])} somewhere)",
                      "sup_x min_i [||f(x) - y_i|| + l_g||x - x_i||] + eps-bar, branch and bound"
                      + ("" if data["converged"] else " (cell budget spent; the upper end holds)"))
        table.add_row("best sup error bound", fmt(b["sup_error_bound_best"]), "the least of the three")
    for a in b.get("assumptions") or []:
        mark = "holds" if a["status"] in ("proven", "given") else a["status"].upper()
        table.add_row(f"assumes ({a['status']})", a["text"], a["detail"] if mark == "holds" else f"{mark}: {a['detail']}")
    if b.get("certified") is False:
        table.add_row("certified", "NO", b.get("reason", ""))
    p = b.get("probability")
    if p:
        table.add_row(f"h w.p. >= {1 - p['delta']:g}", fmt(p["covering_radius"]), f"{p['n_uniform']} i.i.d. uniform points, grid {p['grid']}")
        table.add_row("sup error w.p.", fmt(p["sup_error_bound"]), "the same bound with that h; "
                      + _certified_label(p))
    sim = b.get("simulation")
    if sim:
        for name, c in sim["curves"].items():
            label = _certified_label(c)
            table.add_row(f"simulation: {name}", f"{fmt(c['values'][-1])} at t = {sim['t'][-1]:g}", label)
    c = b.get("check")
    if c:
        table.add_row("observed sup error", fmt(c["observed_sup_error"]),
                      f"{c['n']} dense points + local search (an observation); "
                      + ("below the best bound" if c.get("within_best_bound", True) else "ABOVE the best bound"))
    so = b.get("second_order")
    if so:
        label = _certified_label(so)
        table.add_row("M (derivative's constant)", f"{fmt(so['value'])} ({so['source']})",
                      f"the data imply M >= {fmt(so['lower_from_data']['value'])}"
                      + ("; CONTRADICTED by the data" if so["contradicted"] else ""))
        table.add_row("median pointwise bar", f"{fmt(so['median_bar_first_order'])} -> {fmt(so['median_bar_second_order'])}",
                      f"first order -> with the second-order bar, at {so['points']} uniform points of D "
                      f"(pointwise bars only; {label})")
        if "check_violations" in so:
            table.add_row("bars violated", str(so["check_violations"]), "against the true function at those points")
    if b.get("plan"):
        pl = b["plan"]
        table.add_row("plan: samples N", str(pl["n"]), f"for sup error <= {pl['target']:g} w.p. >= {1 - pl['delta']:g}; "
                      + _certified_label(pl))
    console.print(table)


def _certified_label(doc: dict) -> str:
    """'certified', or 'NOT certified: why' (``doc``: a labelled JSON part; ``conditional`` ones
    say so)."""
    if doc.get("certified", True):
        return "certified"
    head = "CONDITIONAL, NOT certified: " if doc.get("conditional") else "NOT certified: "
    return head + (doc.get("not_certified_because") or "")
