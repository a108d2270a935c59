"""`certify`: certified upper bounds, empirical lower bounds and fit metrics for one model.

The certified upper bound is the smallest of the bounds the model proves about itself: the
backend's own (``Predictor.certified_lipschitz``, e.g. eta for a LipNet, L for an exact
extension) and any extra global bounds it offers (``Predictor.certificates()``, e.g. LipSDP for a
plain MLP).  Each is global (valid on all of R^n).  The empirical lower bound is an estimate on
the domain D (:mod:`lipfit.empirical`).  No number is called certified unless it is proven.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


from .backend import load_predictor
from .dataset import Dataset
from .empirical import empirical_lipschitz, summary
from .errors import LipfitError
from .metrics import fit_metrics
from .model import ModelRecord


@dataclass(frozen=True)
class Effort:
    n_uniform: int = 20000
    n_starts: int = 16
    iters: int = 30


EFFORTS = {"quick": Effort(5000, 8, 15), "normal": Effort(), "thorough": Effort(200000, 64, 100)}


def setup_label(rec: ModelRecord) -> str:
    """The paper's "setup" column: P1, P2 rho=0.1, MLP wd=0.01, kirszbraun, ..."""
    c = rec.config
    if rec.backend == "lipnet":
        label = rec.method.upper()
        if c.get("rho") is not None:
            label += f" rho={c['rho']:g}"
        if c.get("eps"):
            label += f" eps={c['eps']:g}"
        return label
    if rec.backend == "mlp":
        return f"MLP wd={c.get('weight_decay', 0):g}"
    return rec.method + (f" eps={c['eps']:g}" if c.get("eps") else "")


def certified_bounds(pred: Any) -> list[dict[str, Any]]:
    bounds = []
    if pred.certified_lipschitz is not None:
        bounds.append({"value": float(pred.certified_lipschitz), "method": "backend certificate",
                       "domain": "global", "certified": True})
    extra = getattr(pred, "certificates", None)
    if callable(extra):
        for b in extra():
            if b.get("value") is not None:
                bounds.append({**b, "domain": "global", "certified": True})
    return bounds


def best_certificate(pred: Any) -> dict[str, Any] | None:
    """The least proven global Lipschitz bound of a model, among its backend certificate and any
    extra ones it offers (an MLP's product / ECLipsE-Fast / LipSDP-Neuron), or None."""
    return min(certified_bounds(pred), key=lambda b: b["value"], default=None)


def certify_record(rec: ModelRecord, test: Dataset | None = None, seed: int = 0,
                   effort: str = "normal", generator: str | None = None) -> dict[str, Any]:
    """One row of the paper's tables, as a JSON-ready dict (keys as in the design contract).

    With ``generator`` (a registered name, ``module:function`` or ``file.py:function``: the true
    function, imported because it was named), ``truth`` holds the largest error against it
    observed on dense uniform points of D and a local search: an observed lower bound on the sup
    error, not a certificate."""
    if effort not in EFFORTS:
        from .errors import unknown_choice

        raise unknown_choice("effort", effort, EFFORTS)
    pred = load_predictor(rec)
    ds = rec.dataset
    if test is not None and (test.n_in != ds.n_in or test.n_out != ds.n_out):
        raise LipfitError(f"test set is {test.n_in} -> {test.n_out}, the model is {ds.n_in} -> {ds.n_out}")
    train_pred = pred.predict(ds.x)
    train = fit_metrics(train_pred, ds.y)
    test_m = fit_metrics(pred.predict(test.x), test.y) if test is not None else None
    bounds = certified_bounds(pred)
    upper = min((b["value"] for b in bounds), default=None)
    e = EFFORTS[effort]
    est = empirical_lipschitz(pred, ds.box, [ds.x] + ([test.x] if test is not None else []),
                              seed, e.n_uniform, e.n_starts, e.iters)
    if upper is not None and est.value > upper * (1 + 1e-9):
        raise LipfitError(f"internal inconsistency: empirical {est.value} exceeds certified {upper}")
    row = {
        "model": rec.name,
        "backend": rec.backend,
        "method": rec.method,
        "layer": rec.layer,
        "setup": setup_label(rec),
        "status": rec.status,
        "lipschitz": {"certified_upper": upper, "empirical_lower": est.value, "data": ds.lipschitz_data},
        "certified_bounds": bounds,
        "empirical": summary(est),
        "train": train,
        "test": test_m,
    }
    if generator is not None:
        from .bounds import check_bound, true_function

        system = true_function(generator, None)
        if system.n_in is not None and system.n_in != ds.n_in:
            raise LipfitError(f"generator '{system.name}' takes {system.n_in} inputs, the model {ds.n_in}")
        row["truth"] = {"generator": system.name, **check_bound(pred, system, ds.box, seed),
                        "label": "observed on dense uniform points of D and a local search: a lower bound "
                                 "on the sup error, not certified"}
    return row


def rows_as_table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    from .report import fmt

    header = ["model", "setup", "layer", "train MSE", "train Max", "test MSE", "test Max", "Emp. L", "Cert. L"]
    body = []
    for r in rows:
        t = r["test"] or {}
        cert = r["lipschitz"]["certified_upper"]
        body.append([r["model"], r["setup"], r["layer"] or "-", f"{r['train']['mse']:.1e}",
                     f"{r['train']['max']:.1e}", f"{t['mse']:.1e}" if t else "-",
                     fmt(t["max"], 2) if t else "-", fmt(r["lipschitz"]["empirical_lower"]),
                     fmt(cert) if cert is not None else "none"])
    return header, body


def caption(rows: list[dict[str, Any]]) -> str:
    datas = sorted({round(r["lipschitz"]["data"], 4) for r in rows})
    return "L_data = " + ", ".join(f"{d:.4f}" for d in datas) + \
        " (certified bounds are global; empirical ones are on D)"


def to_markdown(rows: list[dict[str, Any]]) -> str:
    from .report import markdown_table

    return markdown_table(*rows_as_table(rows)) + f"\n{caption(rows)}\n"


def to_csv(rows: list[dict[str, Any]]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["model", "backend", "method", "layer", "setup", "train_n", "train_mse", "train_max",
                "test_n", "test_mse", "test_max", "empirical_lower", "certified_upper", "data"])
    for r in rows:
        t = r["test"] or {}
        lip = r["lipschitz"]
        w.writerow([r["model"], r["backend"], r["method"], r["layer"] or "", r["setup"],
                    r["train"]["n"], r["train"]["mse"], r["train"]["max"], t.get("n", ""),
                    t.get("mse", ""), t.get("max", ""), lip["empirical_lower"],
                    "" if lip["certified_upper"] is None else lip["certified_upper"], lip["data"]])
    return buf.getvalue()
