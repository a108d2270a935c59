"""`predict`: model outputs at user points, optionally with certified pointwise error bars.

The bar at x is the lesser of b(x) = min_i (||f(x) - y_i|| + l_g ||x - x_i||) + eps-bar (the
data-driven bound of the delivered value; it is never above Lemma 1's
min_i [(l_f + l_g) ||x - x_i|| + r_i] + eps-bar, so that one is not computed) and, for a
componentwise exact extension whose constant is at least l_g on noise-free data, the envelope
band: every such g lies between Whitney's l and McShane's u.  With a bound M on the Lipschitz
constant of g's derivative (``hessian_bound``) the second-order bar of
:mod:`lipfit.bounds.second_order` is taken too, where it is smaller.  Each row says whether its bar is certified (outside D it is not,
unless l_g is declared global).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.bounds.assumptions import labelled, noise_bound
from lipfit.bounds.data_bound import pointwise_data_bound
from lipfit.bounds.second_order import (
    Curvature,
    WeightFinder,
    check_metric,
    curvature,
    parse_hessian_bound,
    second_order_bars,
    taylor_rows,
)
from lipfit.bounds.stage import generator_constant, parse_lg
from lipfit.errors import LipfitError, UsageError
from lipfit.fitting.backend import load_predictor

FORMATS = (".csv", ".npy", ".h5")


def check_points(x: Any, n_in: int, where: str = "points") -> np.ndarray:
    """Points as a float64 (N, n_in) array: non-empty, finite, one column an input (a 1-D array
    is N points of a 1-input model, or one point of an n-input one)."""
    try:
        x = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LipfitError(f"{where}: not an array of numbers ({exc})") from None
    if x.ndim == 1:
        x = x[:, None] if n_in == 1 else x[None, :]
    if x.ndim != 2:
        raise LipfitError(f"{where}: expected an (N, {n_in}) array, got shape {x.shape}")
    if x.shape[1] != n_in:
        raise LipfitError(f"{where}: {x.shape[1]} columns, the model takes {n_in} inputs")
    if x.shape[0] == 0 or not np.all(np.isfinite(x)):
        raise LipfitError(f"{where}: points must be non-empty and finite")
    return np.ascontiguousarray(x)


@dataclass
class PredictContext:
    """What every chunk of a prediction shares: the loaded predictor and, with bars, l_g and the
    labels of the bound's assumptions (computed once, not per chunk)."""

    rec: Any
    pred: Any
    with_bound: bool
    lg_global: bool = False
    gc: Any = None
    labels: dict[str, Any] | None = None
    curvature: Curvature | None = None
    """M of the second-order bars (None: first-order bars only)."""
    finder: WeightFinder | None = None
    hessian_global: bool = False
    """M declared valid outside D too (else the second-order bar is used only inside D)."""
    data_inside: np.ndarray | None = None


def prepare_predictions(rec, with_bound: bool, lg: float | str | tuple[float, ...] | None = None,
                        lg_global: bool = False,
                        pred: Any = None, hessian_bound: float | str | None = None,
                        hessian_global: bool = False) -> PredictContext:
    """What every chunk shares (:class:`PredictContext`), the options checked once."""
    if lg_global and lg is None:
        raise UsageError("--lg-global declares a user's --lg valid outside D; give --lg L with it")
    if hessian_global and hessian_bound is None:
        raise UsageError("--hessian-global declares a user's --hessian-bound valid outside D; give --hessian-bound M "
                         "with it")
    pred = pred if pred is not None else load_predictor(rec)
    if not with_bound:
        return PredictContext(rec, pred, False)
    ds = rec.dataset
    gc = generator_constant(parse_lg(lg), ds.generator, ds.box, ds.lipschitz_data, data=ds)
    assumptions = [gc.assumption(), noise_bound(ds)]
    m = parse_hessian_bound(hessian_bound)
    if m is None:
        return PredictContext(rec, pred, True, lg_global, gc, labelled(assumptions))
    check_metric(ds.metric)
    if hessian_global and m == "estimate":
        raise UsageError("--hessian-global declares a given M valid outside D; an estimated M cannot be declared")
    curv = curvature(m, ds.x, ds.y, ds.noise_bound, gc.value)
    return PredictContext(rec, pred, True, lg_global, gc, labelled([*assumptions, curv.assumption()]), curv,
                          WeightFinder(ds.x), hessian_global, ds.box.contains(ds.x))


def evaluate_points(ctx: PredictContext, x: np.ndarray) -> dict[str, Any]:
    """Predictions (and bars, and per-row certified flags) at the rows of x."""

    y = ctx.pred.predict(x)
    out: dict[str, Any] = {"y": y, "bound": None, "certified_rows": None, "order": None}
    if not ctx.with_bound:
        return out
    rec, gc = ctx.rec, ctx.gc
    ds = rec.dataset
    bar = pointwise_data_bound(x, y, ds.x, ds.y, gc.value, ds.site_noise, ds.metric)
    b = ctx.pred.band_bound(x, gc.value)  # a predictor's own, tighter certified bar, if it offers one
    if b is not None:
        bar = np.minimum(bar, b)
    second, order = 0, None
    if ctx.curvature is not None and ctx.finder is not None:
        m, noise = ctx.curvature.value, ds.noise_bound
        weights = ctx.finder.weights(x, lambda r2: noise + 0.5 * m * r2)
        b2 = second_order_bars(x, y, ds.x, ds.y, weights, m, noise, gc.value, bar)
        b2 = np.where(taylor_rows(x, weights, ds.box, ctx.data_inside, ctx.hessian_global), b2, np.inf)
        used = b2 < bar
        second = int(used.sum())
        order = np.where(used, 2, 1).astype(np.int8)
        bar = np.minimum(bar, b2)
    inside = ds.box.contains(x)
    rows = np.full(x.shape[0], ctx.labels["certified"]) & (inside | ctx.lg_global)
    out.update(bound=bar, certified_rows=rows, l_g=gc.value, l_g_source=gc.source, l_g_norm=gc.norm,
               certified=ctx.labels["certified"], reason=ctx.labels["not_certified_because"],
               outside=int((~inside).sum()), lg_global=ctx.lg_global, second_order=second, order=order,
               hessian_global=ctx.hessian_global,
               hessian=None if ctx.curvature is None else ctx.curvature.to_json())
    return out


def predict_with_bound(rec, x: np.ndarray, with_bound: bool, lg: float | None,
                       lg_global: bool = False, hessian_bound: float | str | None = None,
                       hessian_global: bool = False) -> dict[str, Any]:
    """Predictions at the rows of x and, with ``with_bound``, an error bar per row and whether it
    is certified.

    The bar is the lesser of the data-driven b(x) (:mod:`lipfit.bounds.data_bound`, which bounds the
    error of the delivered value, needs no l_f and is never above Lemma 1's bar) and the envelope
    band of exact componentwise extensions.  A row's bar is certified when
    the bound's assumptions hold (:mod:`lipfit.bounds.assumptions`: l_g proven or given, the noise bound
    given) and the row lies in D, where l_g is known to hold, unless ``lg_global`` declares l_g
    valid everywhere (only with a user-given ``lg``).  ``hessian_bound`` (M, or ``"estimate"``)
    adds the second-order bar where it is smaller and Taylor's segments stay in D (everywhere with
    ``hessian_global``), with its assumption in the labels; ``order`` says which bar each row
    carries (1 or 2)."""
    return evaluate_points(prepare_predictions(rec, with_bound, lg, lg_global, hessian_bound=hessian_bound,
                                               hessian_global=hessian_global), x)


def bound_note(res: dict[str, Any]) -> str:
    """The one-line stderr summary of ``predict --with-bound`` (``res``: the totals of
    :func:`lipfit.predict.stream.stream_predict`)."""
    n, k = res["rows"], res["certified"]
    metric = res.get("metric", "l2")
    text = (f"error bars with l_g = {res['l_g']:.6g} ({res['l_g_source']}"
            f"{'' if metric == 'l2' else f'; in the {metric} metric'}): {k} of {n} certified")
    if res.get("hessian"):
        h = res["hessian"]
        text += (f"; second-order (M = {h['value']:.6g}, {h['source']}; the data imply M >= "
                 f"{h['lower_from_data']['value']:.6g}) at {res['second_order']} row(s)")
    if not res["certified_all"]:
        text += f"; NOT certified: {res['reason']}"
    elif res["outside"] and not res["lg_global"]:
        text += f"; {res['outside']} point(s) outside D, where l_g is not known to hold (--lg L --lg-global declares it global)"
    return text


def table_header(in_names, out_names, with_bound: bool, with_order: bool = False) -> list[str]:
    """CSV columns: inputs, outputs, then ``bound`` and ``certified`` with bars, and ``order``
    (1: first-order bar, 2: second-order) with second-order bars."""
    return (list(in_names) + list(out_names) + (["bound", "certified"] if with_bound else [])
            + (["order"] if with_bound and with_order else []))


def table_rows(x: np.ndarray, y: np.ndarray, bound: np.ndarray | None, certified_rows: np.ndarray | None,
               order: np.ndarray | None = None) -> list:
    cols = [x, y] + ([bound[:, None]] if bound is not None else [])
    rows = np.hstack(cols).tolist()
    if bound is not None and certified_rows is not None:
        for row, ok in zip(rows, certified_rows):
            row.append(int(ok))
        if order is not None:
            for row, k in zip(rows, order):
                row.append(int(k))
    return rows
