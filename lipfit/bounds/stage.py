"""A-priori error bounds from the paper's theorems, computed rigorously.

For a model f with certified Lipschitz bound l_f, a generator g with Lipschitz constant l_g,
training residuals r_i = ||f(x_i) - y_i|| (max eps) and noise bound eps-bar (||y_i - g(x_i)|| <= it):

* Lemma 1, pointwise: ||g(x) - f(x)|| <= min_i [(l_f + l_g) ||x - x_i|| + r_i] + eps-bar;
* Corollary 1 / Theorems 1-2, on D: sup_D ||g - f|| <= (l_f + l_g) h + eps-bar + eps, with h the
  covering radius (its certified upper end), and the tighter global form, the sup over D of the
  pointwise bound (same branch-and-bound with per-point offsets);
* Theorem 3 style, for N i.i.d. uniform points in the box: an explicit h that holds with
  probability >= 1 - delta (grid union bound, every constant explicit), and its inverse (plan N);
* beyond the paper, the certified maximum over D of the data-driven bound
  b(x) = min_i (||f(x) - y_i|| + l_g ||x - x_i||) + eps-bar (:mod:`lipfit.bounds.data_bound`);
* simulation error (the paper's delta-BIBO proposition): Groenwall's bound, a user gain, and a
  contraction-metric gain verified at the box vertices for systems with an affine Jacobian.

Every bound lists its assumptions (:mod:`lipfit.bounds.assumptions`): l_f proven; l_g given by the user
or known exactly; the noise bound given (not defaulted); for the simulation curves, trajectories
that stay in D (certified face tests, :mod:`lipfit.bounds.invariance`).  A bound is ``certified`` only
when all of them hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache, partial
from typing import Any

import numpy as np

from lipfit.bounds import second_order
from lipfit.bounds.assumptions import (
    Assumption,
    certified,
    evaluation_accuracy,
    labelled,
    lipschitz_of_model,
    lipschitz_of_truth,
    noise_bound,
    stays_in_domain,
    union,
)
from lipfit.bounds.contraction import contraction_metric
from lipfit.bounds.covering import covering_radius, weighted_covering
from lipfit.bounds.data_bound import certified_sup, data_bound_summary
from lipfit.bounds.invariance import box_invariance
from lipfit.bounds.report import BoundReport, CoveringPlan, SamplePlan
from lipfit.bounds.lg_estimate import ESTIMATOR, data_lower_bound, estimate, lower_bound_summary
from lipfit.bounds.second_order import parse_hessian_bound
from lipfit.certify.truth import check_bound, true_function
from lipfit.domain import Box
from lipfit.errors import LipfitError, UsageError, number_or_keyword
from lipfit.exact.cones import ConeEnvelope
from lipfit.exact.rigor import gamma, inflate
from lipfit.fitting.backend import evaluation_error, load_predictor
from lipfit.fitting.certificates import best_certificate
from lipfit.metric import EUCLIDEAN, Metric, parse_lg_vector
from lipfit.systems.registry import evaluate, registered_systems, resolve_generator


@dataclass(frozen=True)
class GeneratorConstant:
    """l_g as a bound uses it (in the model's metric), where it came from, and ``refuted``: why
    the data prove it false ('' when they do not)."""

    value: float
    source: str  # user | system | estimated | data
    note: str = ""
    refuted: str = ""
    norm: str = "l2"
    """The input norm ``value`` is a constant in (the model's metric)."""

    @property
    def proven(self) -> bool:
        """Given or proven, and not refuted by the data."""
        return self.source in ("user", "system") and not self.refuted

    def assumption(self) -> Assumption:
        """The bound's assumption on l_g: ``violated`` (with both values) when the data refute it."""
        a = lipschitz_of_truth(self.value, self.source, self.note)
        return Assumption(a.key, a.text, "violated", self.refuted) if self.refuted else a

    def to_json(self) -> dict[str, Any]:
        """The JSON fields every document with an l_g carries."""
        return {"l_g": self.value, "l_g_source": self.source, "l_g_note": self.note,
                "l_g_refuted": self.refuted or None, "l_g_norm": self.norm}


def parse_lg(value: Any) -> float | str | tuple[float, ...] | None:
    """``--lg``: a number >= 0 (a constant in the Euclidean norm of the raw inputs, whatever the
    model's metric: :func:`generator_constant` converts it), ``estimate``, per-input constants
    l_1,...,l_n (|g(x) - g(x')| <= sum_j l_j |x_j - x'_j|, in the user's units), or None."""
    vector = parse_lg_vector(value)
    if vector is not None:
        return vector
    return number_or_keyword("lg", value, "estimate")


def generator_constant(lg: float | str | tuple[float, ...] | None, generator, box: Box, l_data: float,
                       seed: int = 0, data=None) -> GeneratorConstant:
    """:func:`resolve_constant`, checked against the data: a given or proven l_g below the lower
    bound the data prove (:func:`lipfit.bounds.lg_estimate.data_lower_bound`: L_data without noise)
    is false, so it comes back ``refuted`` and every bound built on it is not certified."""
    gc = resolve_constant(lg, generator, box, l_data, seed, data)
    if data is not None:
        gc = replace(gc, norm=data.metric.label)
    if data is None or gc.source not in ("user", "system"):
        return gc
    if isinstance(lg, tuple):  # the per-input claim itself: no pair may rise faster than sum_j l_j |dx_j|
        ratio = data_lower_bound(data, Metric("l1", tuple(max(v, np.finfo(float).tiny) for v in lg))).value
        if ratio > 1.0:
            return replace(gc, refuted=f"the per-input constants ({', '.join(f'{v:g}' for v in lg)}) are below what "
                                       f"the data prove: a pair's slope against sum_j l_j |x_j - x'_j| is {ratio:.6g} > 1")
    low = data_lower_bound(data)
    if gc.value < low.value:
        where = "" if data.metric.euclidean else f" (in the {data.metric.label} metric)"
        return replace(gc, refuted=f"l_g = {gc.value:.6g}{where} is below {low.what}")
    return gc


def resolve_constant(lg: float | str | tuple[float, ...] | None, generator, box: Box, l_data: float,
                     seed: int = 0, data=None) -> GeneratorConstant:
    """l_g from the user, a proven system constant, an estimate (max Jacobian norm on D, or with
    ``lg="estimate"`` the statistical estimate of :mod:`lipfit.bounds.lg_estimate` from ``data``), or
    L_data (a lower bound on l_g only: the resulting bound is then not certified); for a dataset made
    from trajectories, the l_g its derivative bounds were proven with.  ``generator``
    is a registered name, a resolved :class:`~lipfit.systems.registry.System`, or None.

    Every value is a constant in the metric of ``data`` (the model's): a per-input vector and the
    Euclidean constants of systems and trajectories are converted exactly
    (:meth:`~lipfit.metric.Metric.lipschitz_of_per_input`, :meth:`~lipfit.metric.Metric.to_l2`)."""
    metric = data.metric if data is not None else EUCLIDEAN
    n = box.dim
    suffix = "" if metric.euclidean else f" (in the {metric.label} metric)"
    if isinstance(lg, tuple):
        if len(lg) != n:
            raise UsageError(f"--lg has {len(lg)} per-input constants; the model takes {n} inputs")
        how = {"l1": "max_j l_j / w_j", "l2": "(sum_j (l_j / w_j)^2)^(1/2)", "linf": "sum_j l_j / w_j"}[metric.name]
        return GeneratorConstant(metric.lipschitz_of_per_input(lg), "user",
                                 f"per-input constants ({', '.join(f'{v:g}' for v in lg)}) given with --lg, "
                                 f"converted exactly to the {metric.label} metric: {how}")
    if lg == "estimate":
        if data is None:
            raise UsageError("--lg estimate needs the model's training data")
        e = estimate(data.x, data.y, data.noise_bound, seed, metric=metric)
        proof = (f"the data prove only l_g >= {e['lower_certified']:.6g}" if not data.noise_assumed else
                 f"the data give l_g >= {e['lower_certified']:.6g} only if every ||y_i - g(x_i)|| <= "
                 f"{data.noise_bound:g}, a noise bound nobody gave")
        return GeneratorConstant(float(e["value"]), "estimated",
                                 f"not certified: l_g estimated ({ESTIMATOR}); {proof}")
    if lg is not None:
        if not lg >= 0:
            raise UsageError(f"--lg must be >= 0, got {lg}")
        if metric.euclidean:
            return GeneratorConstant(float(lg), "user", "given with --lg (Euclidean norm of the raw inputs)")
        return GeneratorConstant(_from_euclidean(float(lg), metric, n), "user",
                                 f"given with --lg as {float(lg):g} in the Euclidean norm of the raw inputs, converted "
                                 f"to the {metric.label} metric: x ||I||_(M->2) = {metric.to_l2(n):.6g}, rounded up")
    traj = (data.design or {}).get("trajectories") if data is not None else None
    if traj and traj.get("lg_source") == "given":
        return GeneratorConstant(_from_euclidean(float(traj["lg"]), metric, n), "user",
                                 "given with sample --from-trajectories --lg" + suffix)
    if generator is not None and not isinstance(generator, str):
        system, generator = generator, generator.name
    elif generator:
        system = registered_systems().get(generator)
    else:
        system = None
    if system is not None:
        exact = system.known_lipschitz(box)
        if exact is not None:
            return GeneratorConstant(_from_euclidean(float(exact), metric, n), "system",
                                     f"proven constant of '{generator}' on D (closed form, rounding charged)" + suffix)
        if system.jacobian is not None:
            return GeneratorConstant(estimate_generator_constant(system, box, seed, metric=metric), "estimated",
                                     f"max Jacobian norm of '{generator}' over dense points of D (an estimate)"
                                     + suffix)
    why = (f"the generator '{generator}' has no known constant or Jacobian" if generator
           else "no --lg was given and the data name no known generator")
    return GeneratorConstant(float(l_data), "data",
                             f"{why}: used L_data = {l_data:.6g}, which only bounds l_g from below, so the "
                             "bound is not certified (give --lg L, or --lg estimate)")


def euclidean_constant(value: float, metric: Metric, n: int) -> float:
    """A constant in ``metric`` as a Euclidean one: ||a - b|| <= from_l2 ||a - b||_2 (rounded up)."""
    return value if metric.euclidean else inflate(value * metric.from_l2(n), 1)


def _from_euclidean(value: float, metric: Metric, n: int) -> float:
    """A Euclidean constant as one in ``metric``: ||a - b||_2 <= to_l2 ||a - b|| (rounded up)."""
    return value if metric.euclidean else inflate(value * metric.to_l2(n), 1)


def estimate_generator_constant(system, box: Box, seed: int = 0, n: int = 200_000,
                                metric: Metric = EUCLIDEAN) -> float:
    rng = np.random.default_rng(seed)
    pts = np.vstack([box.lo + rng.random((n, box.dim)) * box.widths, box.vertices()])
    jac = system.jacobian(pts)
    norms = np.linalg.norm(jac, ord=2, axis=(1, 2)) if metric.euclidean else metric.operator_norms(jac)
    return float(norms.max())


def pointwise_bound(q: np.ndarray, x: np.ndarray, residuals: np.ndarray, c: float, noise: float,
                    metric: Metric = EUCLIDEAN) -> np.ndarray:
    """min_i [c ||q - x_i|| + r_i] + eps-bar at each row of q (exact)."""

    return ConeEnvelope(x, residuals, c, metric=metric).upper(q) + noise


# --- Theorem 3: explicit high-probability covering radius -------------------------------------
def _grid_bound(widths: np.ndarray, n: int, delta: float, metric: Metric = EUCLIDEAN) -> tuple[float, list[int]]:
    """Smallest cell diameter (in ``metric``, rounded up) over congruent grids with M(1 - 1/M)^N <= delta."""
    best, best_m = math.inf, [1] * widths.size
    if n < 1:
        return best, best_m
    scaled = widths if metric.weights is None else widths * metric.w(widths.size)
    for s in np.geomspace(scaled.max(), scaled.max() * 1e-4, 2000):
        m = np.maximum(1, np.floor(scaled / s)).astype(int)
        cells = float(np.prod(m.astype(float)))
        if cells > 1 and cells * math.exp(n * math.log1p(-1.0 / cells)) > delta:
            continue
        diam = (float(np.sqrt(((widths / m) ** 2).sum())) if metric.euclidean
                else inflate(float(metric.norm(widths / m)), widths.size + 3))
        if diam < best:
            best, best_m = diam, m.tolist()
    return best, best_m


def probable_covering_radius(box: Box, n: int, delta: float, metric: Metric = EUCLIDEAN) -> CoveringPlan:
    """h that holds with probability >= 1 - delta for n i.i.d. uniform points in the box: if every
    one of M congruent cells holds a point, h <= the cell diameter, and
    P[some cell empty] <= M (1 - 1/M)^n (union bound)."""
    if not 0 < delta < 1:
        raise UsageError(f"--delta must be in (0, 1), got {delta}")
    h, m = _grid_bound(box.widths, n, delta, metric)
    return CoveringPlan(delta, n, h, m)


def plan_samples(box: Box, c: float, budget: float, delta: float, metric: Metric = EUCLIDEAN) -> SamplePlan:
    """Smallest N whose probable covering radius satisfies c * h <= budget."""
    if budget <= 0:
        raise LipfitError("the target is not above the noise and residual terms: no N can reach it")
    lo, hi = 1, 1
    while _grid_bound(box.widths, hi, delta, metric)[0] * c > budget:
        hi *= 2
        if hi > 10**12:
            raise LipfitError("the target needs more than 10^12 samples")
    while lo < hi:
        mid = (lo + hi) // 2
        if _grid_bound(box.widths, mid, delta, metric)[0] * c <= budget:
            hi = mid
        else:
            lo = mid + 1
    h, m = _grid_bound(box.widths, lo, delta, metric)
    return SamplePlan(lo, h, m, delta)


# --- simulation error --------------------------------------------------------------------------
def simulation_bounds(delta_fit: float, l_f: float, t: np.ndarray, gain: float | None = None,
                      contraction=None, metric: Metric = EUCLIDEAN, dim: int = 1) -> dict[str, Any]:
    """Curves bounding ||x_f(t) - x_g(t)||_2 given sup_D ||f - g||_2 <= delta_fit, each with the keys
    of the assumptions it needs (see :func:`curve_assumptions`), every value rounded upwards.

    * Groenwall: delta (e^{l_f t} - 1) / l_f, from ||d/dt (x_f - x_g)|| <= l_f ||x_f - x_g|| + delta,
      which needs x_g(t) in D (there ||f - g|| <= delta) and l_f global.  With l_f in another input
      ``metric`` (outputs Euclidean) the same argument runs in the metric, with a = ||I||_{2->M} and
      b = ||I||_{M->2} (``dim`` the state's dimension): a b delta (e^{a l_f t} - 1) / (a l_f).
    * A user-supplied incremental gain K of the true system: K delta; the learned trajectory is the
      true system driven by u = f(x_f) - g(x_f), with ||u|| <= delta only while x_f is in D.
    * A contraction metric verified at the box vertices: sqrt(kappa) (1 - e^{-ct}) / c * delta,
      the same argument, with both trajectories in the convex D where the metric is verified."""
    a, b = metric.state_factors(dim)
    with np.errstate(over="ignore"):
        gron = b * (delta_fit * np.expm1(a * l_f * t) / l_f if l_f > 0 else a * delta_fit * t)
    curves = {"gronwall": {"values": gron, "needs": ["true_in_D"]}}
    if gain is not None:
        curves["gain"] = {"values": np.full_like(t, gain * delta_fit), "needs": ["gain", "learned_in_D", "true_in_D"]}
    if contraction is not None:
        curves["contraction"] = {"values": delta_fit * contraction.curve(t),
                                 "needs": ["contraction", "learned_in_D", "true_in_D"]}
    for c in curves.values():  # a handful of rounded operations per value
        c["values"] = np.asarray(c["values"], dtype=float) * (1 + gamma(10))
    return {"t": t, "curves": curves}


def _minimum(sim: dict[str, Any]) -> np.ndarray:
    """The pointwise minimum of a :func:`simulation_bounds` result's curves."""
    return np.minimum.reduce([c["values"] for c in sim["curves"].values()])


def curve_assumptions(sim: dict[str, Any], base: list[Assumption], extra: dict[str, Assumption]) -> dict[str, Any]:
    """The JSON ``simulation`` document: each curve labelled with all it assumes (the sup bound's
    own assumptions ``base`` and its ``needs``), the minimum over all curves with the union, and
    the minimum over the certified curves alone."""
    out: dict[str, Any] = {"curves": {}}
    every: list[list[Assumption]] = []
    proven = []
    for name, c in sim["curves"].items():
        needs = union(base, [extra[k] for k in c["needs"]])
        every.append(needs)
        out["curves"][name] = {"values": _finite(c["values"]), **labelled(needs)}
        if certified(needs):
            proven.append(c["values"])
    out["minimum"] = _finite(_minimum(sim))
    out["minimum_labels"] = labelled(union(*every))
    out["minimum_certified"] = _finite(np.minimum.reduce(proven)) if proven else None
    return out


def sup_error(x: np.ndarray, box: Box, residuals: np.ndarray, l_f: float, l_g: float, noise: float,
              tolerance: float, evaluation: float = 0.0, metric: Metric = EUCLIDEAN) -> dict[str, Any]:
    """Corollary 1 and its tight form for the certified function (``residuals``: its residuals
    at the data, bounded above), plus ``evaluation`` (the delivered values' distance to it), so
    both bound the error of what ``predict`` returns."""
    h = covering_radius(x, box, tolerance, metric=metric)
    c = l_f + l_g
    eps = float(residuals.max())
    tight = weighted_covering(x, box, c, residuals, tolerance, metric=metric)
    return {
        "covering_radius": {"lower": h.lower, "upper": h.upper, "argmax": list(h.argmax)},
        # (l_f + l_g) h + eps-bar + eps + evaluation: four rounded operations on non-negative terms
        "sup_error_bound": inflate(c * h.upper + noise + eps + evaluation, 5),
        "sup_error_bound_tight": inflate(tight.upper + noise + evaluation, 2),
        "tight_bracket": {"lower": tight.lower + noise, "upper": inflate(tight.upper + noise + evaluation, 2)},
    }


@lru_cache(maxsize=32)
def _contraction(generator: str, box: Box):
    """The verified contraction metric of a registered system on a box (cached per process)."""

    return contraction_metric(registered_systems()[generator].jacobian, box)


def _finite(values: np.ndarray) -> list[float | None]:
    """JSON-safe: an overflowing bound (inf) becomes null."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def metric_chosen_before_draw(rec) -> Assumption:
    """Theorem 3's probability is over the draw of the points, so the metric its covering radius
    is measured in must not depend on them: input weights chosen from the same data (``std``,
    ``auto``, or unrecorded) make every probability statement conditional on the metric the draw
    chose, so not certified."""
    text = "the input metric was fixed before the points were drawn"
    metric = rec.dataset.metric
    source = (rec.config or {}).get("input_weights_source")
    if metric.weights is None or source == "given":
        return Assumption("metric_fixed", text, "given", "no input weights" if metric.weights is None
                          else "input weights given with --input-weights")
    how = {"std": "the inputs' standard deviations", "auto": "cross-validation"}.get(
        source, "a rule the file does not record")
    return Assumption("metric_fixed", text, "violated",
                      f"the input weights were chosen from these same points ({how}), so the probability is "
                      "conditional on the metric the draw chose, not over the draw; give the weights with "
                      "--input-weights W1,...,Wn fixed in advance (or chosen on other data)")


def _uniform_count(rec_dataset) -> int | None:
    """How many of the dataset's points were drawn i.i.d. uniformly (from its design record)."""
    d = rec_dataset.design or {}
    if d.get("scheme") == "uniform" and isinstance(d.get("n"), int) and d["n"] > 0:
        return int(d["n"])
    return None


def _invariance_assumptions(ds, pred, l_f: float, gc: GeneratorConstant, system) -> dict[str, Assumption]:
    """Whether the true field ``system`` (None: unknown) and the learned model keep trajectories
    in D (certified face tests)."""

    square = ds.n_in == ds.n_out
    if not square:
        why = "the model is not a vector field on D (inputs and outputs differ)"
        return {"true_in_D": stays_in_domain("true_in_D", "true", None, why),
                "learned_in_D": stays_in_domain("learned_in_D", "learned", None, why)}
    if system is None:
        true = stays_in_domain("true_in_D", "true", None, "no known generator to test")
    else:
        lg = euclidean_constant(gc.value, ds.metric, ds.n_in) if gc.proven else None
        jac = system.jacobian if system.affine_jacobian else None
        true = stays_in_domain("true_in_D", "true", box_invariance(
            lambda p: evaluate(system, p), ds.box, lg, jacobian=jac, rational_field=system.func), "")
    learned = stays_in_domain("learned_in_D", "learned", box_invariance(
        pred.predict, ds.box, euclidean_constant(l_f, ds.metric, ds.n_in), max_cells=5000), "")
    return {"true_in_D": true, "learned_in_D": learned}


def _sup_bounds(pred, ds, residuals: np.ndarray, l_f: float, gc: GeneratorConstant, tolerance: float,
                data_tolerance: float, data_cells: int, data_bound: bool = True
                ) -> tuple[dict[str, Any], list[Assumption], np.ndarray, float]:
    """Corollary 1, its tight form and the data-driven sup bound of a model with certified l_f,
    the least of them, and what they assume (with the certified function's residuals and the
    evaluation-error charge, for the bounds built on them)."""
    lo, hi = np.minimum(ds.box.lo, ds.x.min(axis=0)), np.maximum(ds.box.hi, ds.x.max(axis=0))
    e_eval = evaluation_error(pred, lo, hi)
    base = [lipschitz_of_model(l_f), gc.assumption(), noise_bound(ds),
            evaluation_accuracy(e_eval)]
    charge = 0.0 if e_eval is None else e_eval
    # the certified function's residuals: the float ones rounded up, plus the evaluation error
    exact_res = residuals * (1 + gamma(ds.n_out + 3)) + charge
    out: dict[str, Any] = {"evaluation_error": e_eval}
    out.update(sup_error(ds.x, ds.box, exact_res, l_f, gc.value, ds.noise_bound, tolerance, charge, ds.metric))
    best = min(out["sup_error_bound"], out["sup_error_bound_tight"])
    if data_bound:
        data = certified_sup(pred.predict, ds.x, ds.y, ds.box, l_f, gc.value, ds.site_noise, exact_res,
                             data_tolerance, data_cells, charge, ds.metric)
        out["sup_error_bound_data"] = data_bound_summary(data)
        best = min(best, data.upper)
    out["sup_error_bound_best"] = best
    out.update(labelled(base))
    return out, base, exact_res, charge


def certified_sup_bound(rec, lg: float | str | None = None, seed: int = 0, tolerance: float = 1e-3,
                        data_tolerance: float = 1e-2, data_cells: int = 300_000, data=None,
                        pred=None, data_bound: bool = True) -> dict[str, Any]:
    """The least certified bound on sup_D ||f - g|| of a model (``sup_error_bound_best`` of
    ``bound``, with the bounds it is the least of and what they assume), without the rest of
    ``bound``'s document; ``data`` replaces the model's training data as the sites of the bound
    (the model is the same); ``pred``: the record's predictor, if the caller has loaded it;
    ``data_bound=False`` leaves out the data-driven b(x) (a cell search costing cells x N, where
    Corollary 1 and its tight form cost about N log N).
    Raises :class:`LipfitError` for a model with no certified l_f."""
    pred = load_predictor(rec) if pred is None else pred
    ds = rec.dataset if data is None else data
    cert = best_certificate(pred)
    if cert is None:
        raise LipfitError(f"model '{rec.name}' has no certified Lipschitz bound l_f, so no sup error bound follows")
    gc = generator_constant(parse_lg(lg), ds.generator, ds.box, ds.lipschitz_data, seed, data=ds)
    residuals = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    out, _, _, _ = _sup_bounds(pred, ds, residuals, cert["value"], gc, tolerance, data_tolerance, data_cells,
                               data_bound)
    return {"l_f": cert["value"], **gc.to_json(), **out}


@dataclass(frozen=True)
class BoundRequest:
    """What ``lipfit bound`` is asked (the CLI's options, the API's keywords); checked on
    construction, so a bad value is refused before any work.

    ``generator`` names the true function (a registered name, ``module:function`` or
    ``file.py:function``, imported because the caller named it); by default the dataset's
    recorded generator, if registered.  ``target`` adds ``plan``: the uniform sample size that
    guarantees that sup error (the `--plan --target` of the CLI).  ``hessian_bound`` (M, or
    ``"estimate"``) adds ``second_order``: M, the data's lower bound on it, and the pointwise
    second-order bars at uniform points of D (:func:`lipfit.bounds.second_order.summary`)."""

    lg: float | str | None = None
    delta: float = 0.05
    tolerance: float = 1e-3
    check: bool = False
    gain: float | None = None
    t_final: float = 10.0
    seed: int = 0
    data_tolerance: float = 1e-2
    data_cells: int = 300_000
    generator: str | None = None
    target: float | None = None
    hessian_bound: float | str | None = None

    def __post_init__(self) -> None:
        if not 0 < self.tolerance < 1:
            raise UsageError(f"--tolerance must be in (0, 1), got {self.tolerance}")
        if not (self.t_final > 0 and np.isfinite(self.t_final)):
            raise UsageError(f"--t-final must be a finite number > 0, got {self.t_final}")
        if self.gain is not None and not self.gain >= 0:
            raise UsageError(f"--gain must be >= 0, got {self.gain}")
        if self.target is not None and not (self.target > 0 and np.isfinite(self.target)):
            raise UsageError(f"--target must be a finite number > 0, got {self.target}")


def bound_model(rec, request: BoundRequest | None = None, /, **options: Any) -> BoundReport:
    """The `bound --json` report of a model record (:class:`~lipfit.bounds.report.BoundReport`;
    its keys as in the design contract), for a :class:`BoundRequest` (or its fields as keywords).

    Besides Corollary 1 (``sup_error_bound``) and its tighter global form
    (``sup_error_bound_tight``), ``sup_error_bound_data`` is the certified maximum of the
    data-driven bound b(x) (:mod:`lipfit.bounds.data_bound`) and ``sup_error_bound_best`` the least of
    the three; every bound lists what it assumes (:mod:`lipfit.bounds.assumptions`)."""

    if request is not None and options:
        raise TypeError("bound_model takes a BoundRequest or its fields as keywords, not both")
    req = request if request is not None else BoundRequest(**options)
    pred = load_predictor(rec)
    ds = rec.dataset
    residuals = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    lg = parse_lg(req.lg)
    system = true_function(req.generator, ds.generator)
    gc = generator_constant(lg, system if system is not None else ds.generator, ds.box, ds.lipschitz_data,
                            req.seed, data=ds)
    cert = best_certificate(pred)
    l_f = None if cert is None else cert["value"]
    report = partial(BoundReport, l_f, None if cert is None else cert["method"], gc.to_json(), ds.metric.to_json(),
                     ds.noise_bound, ds.noise_source, float(residuals.max()))
    out: dict[str, Any] = {}
    if lg == "estimate":
        low = lower_bound_summary(ds)
        out["l_g_lower"] = low
        out["l_g_lower_certified"] = low["value"] if low["certified"] else None
    m = parse_hessian_bound(req.hessian_bound)
    if m is not None:
        out["second_order"] = _second_order(pred, ds, m, gc, system, req)
    if l_f is None:
        if req.target is not None:
            raise UsageError("--plan needs a model with a certified l_f")
        return report(False, None, reason="the model has no certified Lipschitz bound l_f, so no error bound follows",
                      sections={**out, **_uncertified(ds, req.tolerance)})
    sups, base, exact_res, charge = _sup_bounds(pred, ds, residuals, l_f, gc, req.tolerance, req.data_tolerance,
                                                req.data_cells)
    out.update(sups)
    best = out.pop("sup_error_bound_best")
    metric_fixed = metric_chosen_before_draw(rec)
    out.update(_probability(ds, l_f, gc, (float(exact_res.max()), charge), base, metric_fixed, req.delta))
    t = np.linspace(0, req.t_final, 11)
    contraction, extra = _system_assumptions(ds, pred, l_f, gc, system, req.gain)
    sim = simulation_bounds(best, l_f, t, req.gain, contraction, ds.metric, ds.n_in)
    out["simulation"] = {"t": t.tolist(), "delta": best, **curve_assumptions(sim, base, extra)}
    out["check"] = None
    if req.check:
        out["check"] = _checked_against_truth(pred, ds, system, best, req.seed)
        sim_emp = simulation_bounds(out["check"]["observed_sup_error"], l_f, t, req.gain, contraction, ds.metric,
                                    ds.n_in)
        out["simulation"]["empirical_delta"] = {
            "delta": out["check"]["observed_sup_error"], "label": "empirical (observed sup error), not certified",
            "minimum": _finite(_minimum(sim_emp))}
    if req.target is not None:
        budget = req.target - ds.noise_bound - float(residuals.max())
        plan = plan_samples(ds.box, l_f + gc.value, budget, req.delta, ds.metric)
        out["plan"] = {"target": req.target, **plan.to_json(), **labelled(base + [metric_fixed]),
                       "conditional": not metric_fixed.holds}
    ok = bool(out.pop("certified"))
    return report(ok, out.pop("sup_error_bound"), best, None if ok else out["not_certified_because"], sections=out)


def _second_order(pred, ds, m, gc: GeneratorConstant, system, req: BoundRequest) -> dict[str, Any]:
    """The ``second_order`` section: M, the data's lower bound on it, and the bars it gives."""
    second_order.check_metric(ds.metric)
    truth = (lambda q: evaluate(system, q)) if (req.check and system is not None) else None
    return second_order.summary(
        pred.predict, ds, second_order.curvature(m, ds.x, ds.y, ds.noise_bound, gc.value, req.seed), gc.value,
        [gc.assumption(), noise_bound(ds)], req.seed, truth=truth)


def _uncertified(ds, tolerance: float) -> dict[str, Any]:
    """The document's rest for a model without a certified l_f: the covering radius only."""
    h = covering_radius(ds.x, ds.box, tolerance, metric=ds.metric)
    return {"covering_radius": {"lower": h.lower, "upper": h.upper, "argmax": list(h.argmax)},
            "probability": None, "check": None}


def _probability(ds, l_f: float, gc: GeneratorConstant, residual: tuple[float, float], base: list[Assumption],
                 metric_fixed: Assumption, delta: float) -> dict[str, Any]:
    """Theorem 3's statement over the draw of the dataset's uniform points, if it has any
    (``residual``: the largest exact training residual and the evaluation error's charge)."""
    n_uni = _uniform_count(ds)
    if not n_uni:
        return {"probability": None, "probability_note": "the dataset's points are not (all known to be) i.i.d. uniform"}
    p = probable_covering_radius(ds.box, n_uni, delta, ds.metric).to_json()
    p["sup_error_bound"] = inflate((l_f + gc.value) * p["covering_radius"] + ds.noise_bound + residual[0] + residual[1], 5)
    p.update(labelled(base + [Assumption(
        "uniform", f"the dataset's {n_uni} uniform points are i.i.d. uniform on D; the bound then holds "
        f"with probability >= {1 - delta:g} over their draw", "given", "recorded by lipfit's sampler"),
        metric_fixed]))
    p["conditional"] = not metric_fixed.holds
    return {"probability": p}


def _system_assumptions(ds, pred, l_f: float, gc: GeneratorConstant, system, gain: float | None):
    """(a verified contraction metric of the true system, or None; the simulation curves' further
    assumptions: D's invariance, the gain, the contraction)."""
    contraction = None
    extra = _invariance_assumptions(ds, pred, l_f, gc, system)
    if gain is not None:
        extra["gain"] = Assumption("gain", f"K = {gain:g} is an incremental gain of the true system on D", "given",
                                   "given with --gain")
    if system is not None and ds.n_in == ds.n_out and system.affine_jacobian and system.jacobian is not None:
        contraction = _contraction(system.name, ds.box)
        if contraction is not None:
            extra["contraction"] = Assumption(
                "contraction", f"g contracts on D in a verified metric (rate {contraction.rate:.3g}, "
                f"gain {contraction.gain:.3g})", "proven",
                f"LMIs proven at the box vertices; '{system.name}' is registered with an affine Jacobian")
    return contraction, extra


def _checked_against_truth(pred, ds, system, best: float, seed: int) -> dict[str, Any]:
    """``--check``: the observed sup error against the true function, and whether the best bound
    holds; refused when no true function is known."""
    if system is None:
        if ds.generator:  # user code: resolving it says to name it with --generator
            resolve_generator(ds.generator, allow_import=False)
        raise UsageError("--check needs a known generator; the model's dataset records none: "
                         "give --generator NAME")
    found = check_bound(pred, system, ds.box, seed)
    found["within_best_bound"] = found["observed_sup_error"] <= best
    return found
