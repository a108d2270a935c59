"""`predict`: model outputs at user points, optionally with certified pointwise error bars.

The bar at x is the least of b(x) = min_i (||f(x) - y_i|| + l_g ||x - x_i||) + eps-bar (the
data-driven bound of the delivered value; it is never above Lemma 1's
min_i [(l_f + l_g) ||x - x_i|| + r_i] + eps-bar, so that one is not computed), the data's
envelope bar max(u_k - f_k, f_k - l_k) per output (every admissible g lies between the data's
envelopes l_k <= g_k <= u_k: :mod:`lipfit.bounds.data_bound`; for one output never above b and up
to 2x below it) and, for a componentwise exact extension whose constant is at least l_g on
noise-free data, its own envelope band.  None of them needs more of the model than its values.  With a bound M on the Lipschitz
constant of g's derivative (``hessian_bound``) the second-order bar of
:mod:`lipfit.bounds.second_order` is taken too, where it is smaller.  Each row says whether its bar is certified (outside D it is not,
unless l_g is declared global).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.bounds.assumptions import labelled, noise_bound
from lipfit.bounds.data_bound import pointwise_bars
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
from lipfit.document import Document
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
    """What every chunk of a prediction shares: the dataset whose data the bars use, the values'
    source (a loaded predictor, or None where the values are given) and, with bars, l_g and the
    labels of the bound's assumptions (computed once, not per chunk)."""

    ds: Any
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


def _check_declarations(lg, lg_global: bool, hessian_bound, hessian_global: bool) -> None:
    if lg_global and lg is None:
        raise UsageError("--lg-global declares a user's --lg valid outside D; give --lg L with it")
    if hessian_global and hessian_bound is None:
        raise UsageError("--hessian-global declares a user's --hessian-bound valid outside D; give --hessian-bound M "
                         "with it")


def prepare_bars(ds, pred: Any = None, lg: float | str | tuple[float, ...] | None = None, lg_global: bool = False,
                 hessian_bound: float | str | None = None, hessian_global: bool = False) -> PredictContext:
    """What every chunk of bars around values shares, for the data ``ds`` (a
    :class:`~lipfit.data.dataset.Dataset`); ``pred`` gives the values (anything with
    ``predict(x)``; None where they are given to :func:`bars_at`); the options checked once."""
    _check_declarations(lg, lg_global, hessian_bound, hessian_global)
    gc = generator_constant(parse_lg(lg), ds.generator, ds.box, ds.lipschitz_data, data=ds)
    assumptions = [gc.assumption(), noise_bound(ds)]
    m = parse_hessian_bound(hessian_bound)
    if m is None:
        return PredictContext(ds, pred, True, lg_global, gc, labelled(assumptions))
    check_metric(ds.metric)
    if hessian_global and m == "estimate":
        raise UsageError("--hessian-global declares a given M valid outside D; an estimated M cannot be declared")
    curv = curvature(m, ds.x, ds.y, ds.noise_bound, gc.value)
    return PredictContext(ds, pred, True, lg_global, gc, labelled([*assumptions, curv.assumption()]), curv,
                          WeightFinder(ds.x), hessian_global, ds.box.contains(ds.x))


def prepare_predictions(rec, with_bound: bool, lg: float | str | tuple[float, ...] | None = None,
                        lg_global: bool = False,
                        pred: Any = None, hessian_bound: float | str | None = None,
                        hessian_global: bool = False) -> PredictContext:
    """What every chunk of a model's predictions shares (:class:`PredictContext`), the options
    checked once."""
    _check_declarations(lg, lg_global, hessian_bound, hessian_global)
    pred = pred if pred is not None else load_predictor(rec)
    if not with_bound:
        return PredictContext(rec.dataset, pred, False)
    return prepare_bars(rec.dataset, pred, lg, lg_global, hessian_bound, hessian_global)


@dataclass(frozen=True)
class Prediction(Document):
    """Predictions ``y`` (N, m) at the query rows and, with bars, each row's error ``bound``, whether
    that bar is certified (``certified_rows``) and, with second-order bars, its ``order`` (1 or 2).

    ``certified`` is whether the bars' assumptions hold (``reason``: the failing ones); a row's bar
    is certified when they do and the row is in D (anywhere with ``lg_global``); ``outside`` counts
    the rows outside D, ``second_order`` those whose bar is second-order; ``l_g`` (its source and
    norm) and ``hessian`` (M) are the constants the bars use."""

    y: np.ndarray
    bound: np.ndarray | None = None
    certified_rows: np.ndarray | None = None
    order: np.ndarray | None = None
    certified: bool | None = None
    reason: str | None = None
    outside: int = 0
    second_order: int = 0
    l_g: float | None = None
    l_g_source: str | None = None
    l_g_norm: str | None = None
    lg_global: bool = False
    hessian_global: bool = False
    hessian: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        arrays = {"y": self.y, "bound": self.bound, "certified_rows": self.certified_rows, "order": self.order}
        out: dict[str, Any] = {k: None if v is None else v.tolist() for k, v in arrays.items()}
        if self.bound is None:
            return out
        return {**out, "l_g": self.l_g, "l_g_source": self.l_g_source, "l_g_norm": self.l_g_norm,
                "certified": self.certified, "reason": self.reason, "outside": self.outside,
                "lg_global": self.lg_global, "second_order": self.second_order,
                "hessian_global": self.hessian_global, "hessian": self.hessian}


def evaluate_points(ctx: PredictContext, x: np.ndarray) -> Prediction:
    """Predictions (and bars, and per-row certified flags) at the rows of x."""
    y = ctx.pred.predict(x)
    return bars_at(ctx, x, y) if ctx.with_bound else Prediction(y)


def bars_at(ctx: PredictContext, x: np.ndarray, y: np.ndarray) -> Prediction:
    """Bars around the values y delivered at the rows of x (any model's: only the values are
    used, and a lipfit predictor's own envelope band where it offers one)."""
    ds, gc = ctx.ds, ctx.gc
    bar = pointwise_bars(x, y, ds.x, ds.y, gc.value, ds.site_noise, ds.metric)
    # a predictor's own, tighter certified bar, if it offers one (None: the values are given)
    b = None if ctx.pred is None else ctx.pred.band_bound(x, gc.value)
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
    return Prediction(y, bar, rows, order, ctx.labels["certified"], ctx.labels["not_certified_because"],
                      int((~inside).sum()), second, gc.value, gc.source, gc.norm, ctx.lg_global, ctx.hessian_global,
                      None if ctx.curvature is None else ctx.curvature.to_json())


def predict_with_bound(rec, x: np.ndarray, with_bound: bool = True,
                       lg: float | str | tuple[float, ...] | None = None, *, lg_global: bool = False, hessian_bound: float | str | None = None,
                       hessian_global: bool = False) -> Prediction:
    """Predictions at the rows of x and, with ``with_bound``, an error bar per row and whether it
    is certified (:class:`Prediction`).

    The bar is the least of the data-driven b(x) and the data's envelope bar
    (:func:`lipfit.bounds.data_bound.pointwise_bars`: they bound the error of the delivered value,
    need no l_f, and b is never above Lemma 1's bar) and the envelope band of exact componentwise
    extensions.  A row's bar is certified when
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
