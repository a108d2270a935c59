"""The commands' tables. `certify` (the paper's columns), `sweep` (one row a task) and
`backends`, each a :class:`~lipfit.render.tabular.TableView` built from the records the
command's function returns (so JSON, Markdown, CSV and the rich table show the same rows)."""

from __future__ import annotations

from typing import Any

from lipfit.render.report import fmt
from lipfit.render.tabular import TableView

# --- certify -------------------------------------------------------------------------------------
CERTIFY_HEADER = ["model", "setup", "layer", "train MSE", "train Max", "test MSE", "test Max", "Emp. L", "Cert. L"]
CERTIFY_CSV_HEADER = ["model", "backend", "method", "layer", "setup", "train_n", "train_mse", "train_max",
              "test_n", "test_mse", "test_max", "empirical_lower", "certified_upper", "data", "metric"]


def _certify_row(r: dict[str, Any]) -> list[str]:
    t = r["test"] or {}
    cert = r["lipschitz"]["certified_upper"]
    return [r["model"], r["setup"], r["layer"] or "-", f"{r['train']['mse']:.1e}", f"{r['train']['max']:.1e}",
            f"{t['mse']:.1e}" if t else "-", fmt(t["max"], 2) if t else "-",
            fmt(r["lipschitz"]["empirical_lower"]), fmt(cert) if cert is not None else "none"]


def _certify_csv_row(r: dict[str, Any]) -> list[Any]:
    t, lip = r["test"] or {}, r["lipschitz"]
    return [r["model"], r["backend"], r["method"], r["layer"] or "", r["setup"], r["train"]["n"],
            r["train"]["mse"], r["train"]["max"], t.get("n"), t.get("mse"), t.get("max"),
            lip["empirical_lower"], lip["certified_upper"], lip["data"], lip.get("metric", "l2")]


def certify_caption(rows: list[dict[str, Any]]) -> str:
    datas = sorted({round(r["lipschitz"]["data"], 4) for r in rows})
    metrics = sorted({r["lipschitz"].get("metric", "l2") for r in rows})
    return "L_data = " + ", ".join(f"{d:.4f}" for d in datas) + \
        " (certified bounds are global; empirical ones are on D)" + \
        ("" if metrics == ["l2"] else "; every constant in the input metric: " + ", ".join(metrics))


def _certify_notes(rows: list[dict[str, Any]]) -> list[str]:
    """Under the rich table: each method of a model with several certificates, and the error
    observed against a named true function."""
    out = []
    for row in rows:
        m = row.get("metric") or {}
        if m.get("weights"):
            out.append(f"{row['model']}: metric {m['label']}, weights " + ", ".join(f"{w:.4g}" for w in m["weights"]))
        if len(row["certified_bounds"]) > 1:
            out.append(f"{row['model']}: certified bounds by method: " + "; ".join(
                f"{b['method']} {b['value']:.4f}" for b in row["certified_bounds"]))
        if "truth" in row:
            t = row["truth"]
            out.append(f"{row['model']}: largest error against '{t['generator']}' observed at {t['n']} points "
                       f"and a local search: {t['observed_sup_error']:.4g} (not certified)")
    return out


def certify_view(rows: list[dict[str, Any]]) -> TableView:
    return TableView("lipfit certify", CERTIFY_HEADER, [_certify_row(r) for r in rows], CERTIFY_CSV_HEADER, [_certify_csv_row(r) for r in rows],
                     left=("model", "setup", "layer"), caption=certify_caption(rows), notes=_certify_notes(rows))


# --- sweep ---------------------------------------------------------------------------------------
SWEEP_COLUMNS = ["task", "status", "setup", "certified L", "empirical L", "L_data", "train MSE", "train max",
           "test MSE", "test max", "sup bound", "seconds"]


def _sweep_values(r: dict[str, Any]) -> list[Any]:
    c = r.get("certify") or {}
    lip = c.get("lipschitz") or {}
    train, test = c.get("train") or {}, c.get("test") or {}
    status = r["status"] if r["status"] == "done" else f"failed: {r.get('error', '')}"
    return [r["task"], status, c.get("setup", r.get("method", "")), lip.get("certified_upper"),
            lip.get("empirical_lower"), lip.get("data"), train.get("mse"), train.get("max"), test.get("mse"),
            test.get("max"), (r.get("bound") or {}).get("sup_error_bound_best"), r.get("seconds")]


def sweep_view(records: list[dict[str, Any]]) -> TableView:
    """Numbers formatted for reading in the table and Markdown; full precision in the CSV."""
    values = [_sweep_values(r) for r in records]
    return TableView("lipfit sweep", SWEEP_COLUMNS, [[v if isinstance(v, str) else fmt(v) for v in row] for row in values],
                     SWEEP_COLUMNS, values, left=("task", "status", "setup"))


# --- backends ------------------------------------------------------------------------------------
BACKEND_COLUMNS = ["backend", "distribution", "version", "methods", "layers"]


def backends_view(rows: list[dict[str, Any]]) -> TableView:
    """``rows``: :func:`lipfit.fitting.backend.backend_rows`."""
    shown = [[r["name"] + (" (broken)" if r.get("ok") is False else ""), r["distribution"], r["version"],
              ", ".join(r["methods"]), ", ".join(r["layers"]) or "-"] for r in rows]
    return TableView("lipfit backends", BACKEND_COLUMNS, shown, BACKEND_COLUMNS, shown, left=tuple(BACKEND_COLUMNS))


# --- simulate --against ----------------------------------------------------------------------------
AGAINST_HEADER = ["trajectory", "samples", "span", "RMSE", "max error", "final error", "certified bound (final)",
                  "holds"]


def against_view(summary: dict[str, Any]) -> TableView:
    """One row a measured trajectory: learned versus measured, and the certified bound."""
    rows, csv_rows = [], []
    for r in summary["trajectories"]:
        b = r.get("bound_final")
        rows.append([r["id"], str(r["n"]), fmt(r["t_span"]), fmt(r["rmse"]), fmt(r["max_error"]),
                     fmt(r["final_error"]) if r["final_error"] is not None else "blew up",
                     fmt(b) if b is not None else "-",
                     "-" if "bound_holds" not in r else ("yes" if r["bound_holds"] else "NO")])
        csv_rows.append([r["id"], r["n"], r["t_span"], r["rmse"], r["max_error"], r["final_error"], b,
                         r.get("bound_holds")])
    label = summary["bound"]
    note = ("bound certified" if label["certified"]
            else f"bound NOT certified: {label['not_certified_because']}")
    return TableView("simulate --against: learned model versus measurements", AGAINST_HEADER, rows,
                     ["trajectory", "n", "t_span", "rmse", "max_error", "final_error", "bound_final", "bound_holds"],
                     csv_rows, left=("trajectory", "holds"),
                     caption=f"sensor noise {fmt(summary['noise']) if summary['noise'] is not None else 'not given'}",
                     notes=[note])
