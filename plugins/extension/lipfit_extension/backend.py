"""The ``extension`` backend: exact minimal-Lipschitz interpolants, no training.

Methods: ``mcshane`` (upper envelope), ``whitney`` (lower), ``midpoint`` (their mean) — scalar
outputs, or componentwise for vectors — and ``kirszbraun`` (one Euclidean L-Lipschitz map for
vector outputs).  Certificates are exact: L for scalar outputs and for Kirszbraun;
sqrt(sum_k L_k^2) for componentwise vectors in the Euclidean norm (max_k L_k in the l-inf norm).

Every constant is in the fit's metric on the inputs (the dataset's :class:`Metric`): the cone
envelopes are exact in any weighted l1, l2 or l-inf norm; Kirszbraun's theorem needs a Hilbert
norm, so ``kirszbraun`` takes weighted l2 only, fitted as the Euclidean extension of the points
diag(w) x_i (its constant checked against those points' own L_data).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lipfit.plugin import (
    EUCLIDEAN,
    UNIT_ROUNDOFF,
    Backend,
    Certificate,
    ConeEnvelope,
    Dataset,
    LipfitError,
    Metric,
    ModelRecord,
    Predictor,
    Progress,
    Tuning,
    UsageError,
    data_factor,
    gamma,
    inflate,
    lipschitz_data,
    unknown_choice,
)

from . import __version__
from .kirszbraun import KKT_TOLERANCE, Kirszbraun
from .tolerance import envelope_gap_ratio, smooth_targets, tolerant_lower_bound

OUTPUT_NORMS = ("2", "inf")


def _component_constants(x: np.ndarray, z: np.ndarray, metric: Metric) -> np.ndarray:
    return np.array([lipschitz_data(x, z[:, [k]], metric=metric).value for k in range(z.shape[1])])


def _kirszbraun_need(x: np.ndarray, z: np.ndarray, metric: Metric) -> float:
    """The least constant of a Kirszbraun extension of targets z: L_data in the metric, and in a
    weighted metric also that of the scaled points diag(w) x_i the extension is built on."""
    if x.shape[0] < 2:
        return 0.0
    need = lipschitz_data(x, z, metric=metric).upper
    if metric.weights is not None:
        need = max(need, lipschitz_data(metric.scaled(x), z).upper)
    return need


KIRSZBRAUN_LABEL = (f"Kirszbraun extension (exact constant by the Azagra-Le Gruyer-Mudarra theorem; "
                    f"values from a QP solved to KKT tolerance {KKT_TOLERANCE:g} of its scale)")


def _rederived_certificate(name: str, method: str, x: np.ndarray, p: dict, constants: np.ndarray,
                           metric: Metric = EUCLIDEAN) -> float:
    """The model's Lipschitz certificate from its own parameters, never read from the file.

    Componentwise envelopes min_i (z_i + L_k ||x - x_i||) (and the max, and their mean) are
    L_k-Lipschitz for any targets, so the Euclidean certificate is sqrt(sum_k L_k^2); the
    Kirszbraun extension has constant L when the targets' L_data is at most L.  A file whose
    constants are below what its own targets need (its envelopes would not fit the data, or no
    L-Lipschitz extension exists) is refused."""
    if method == "kirszbraun":
        z = np.asarray(p["targets"], dtype=np.float64)
        need = _kirszbraun_need(x, z, metric)
        L = float(constants[0])
        if L < need * (1 - 1e-12):
            raise LipfitError(f"{name}: stored constant {L:.6g} is below the L_data {need:.6g} of the model's "
                              "own targets; no extension with that constant exists (the file is inconsistent)")
        # the extension is built with L; the theorem gives it constant exactly L once L >= L_data(z)
        # (compared in float64, to within the 1e-12 the QP works to)
        return L
    up, lo = (np.asarray(p[k], dtype=np.float64) for k in ("upper_targets", "lower_targets"))
    for k in range(constants.size):
        need = envelope_gap_ratio(x, lo[:, k], up[:, k], metric=metric)
        if constants[k] < need * (1 - 1e-12):
            raise LipfitError(f"{name}: stored constant {constants[k]:.6g} of output {k + 1} is below the "
                              f"{need:.6g} its own targets need; the envelopes would not fit the data "
                              "(the file is inconsistent)")
    if constants.size == 1:
        return float(constants[0])
    return inflate(float(np.sqrt((constants**2).sum())), 2 * constants.size + 2)


def _check_targets(rec: ModelRecord) -> None:
    """The stored envelope targets must be what the fit makes of the embedded dataset: y shifted
    by the recorded eps (y itself when eps = 0), bit for bit, since the envelope band of
    ``predict --with-bound`` takes them for the data.  Kirszbraun's targets must lie within eps
    of y.  A file whose targets were changed is refused, not believed."""
    y = rec.dataset.y
    eps = float(rec.config.get("eps", 0.0))
    if not (np.isfinite(eps) and eps >= 0):
        raise LipfitError(f"{rec.name}: the recorded eps {eps!r} is not a number >= 0 (the file is inconsistent)")
    factor = rec.config.get("eps_data")
    if factor is not None:  # per-sample tolerances: the factor times the dataset's eps_i
        if not (isinstance(factor, (int, float)) and np.isfinite(factor) and factor >= 0):
            raise LipfitError(f"{rec.name}: the recorded eps_data {factor!r} is not a number >= 0 (the file is inconsistent)")
        tol = per_sample_tolerance(rec.dataset, float(factor))
        if float(tol.max()) != eps:
            raise LipfitError(f"{rec.name}: the recorded eps {eps:g} is not the largest per-sample tolerance "
                              "(the file is inconsistent)")
    else:
        tol = np.full(y.shape[0], eps)
    p = rec.parameters
    if rec.method == "kirszbraun":
        off = np.linalg.norm(np.asarray(p["targets"], dtype=np.float64) - y, axis=1)
        if not np.all(off <= tol * (1 + 1e-12)):
            raise LipfitError(f"{rec.name}: the stored targets lie up to {off.max():.6g} from the embedded "
                              f"dataset's y, beyond the recorded eps {eps:g} (the file is inconsistent)")
        return
    for key, want in (("upper_targets", y + tol[:, None]), ("lower_targets", y - tol[:, None])):
        if not np.array_equal(np.asarray(p[key], dtype=np.float64), want):
            raise LipfitError(f"{rec.name}: the stored {key} are not the embedded dataset's y "
                              + (f"shifted by the recorded eps {eps:g}" if eps else "")
                              + " (the file is inconsistent)")


def per_sample_tolerance(ds: Dataset, factor: float) -> np.ndarray:
    """``--eps data:F``: F times each sample's noise bound eps_i (eps-bar where the dataset has
    no per-sample bounds), the same float64 numbers at the fit and on every load."""
    return factor * np.broadcast_to(np.asarray(ds.site_noise, dtype=np.float64), (ds.n_points,))


class ExtensionPredictor(Predictor):
    """Evaluates a fitted extension; ``band`` gives the certified half-width (u - l)/2 of the
    set of all L-Lipschitz fits (componentwise methods)."""

    def __init__(self, rec: ModelRecord):
        self.method = rec.method
        x = rec.dataset.x
        self.metric = metric = rec.dataset.metric
        self.n_in, self.n_out = rec.dataset.n_in, rec.dataset.n_out
        p = rec.parameters
        constants = np.asarray(p.get("constants", np.empty(0)), dtype=np.float64).ravel()
        names = ("targets",) if self.method == "kirszbraun" else ("upper_targets", "lower_targets")
        for key in names:
            if key not in p or np.shape(p[key]) != rec.dataset.y.shape:
                raise LipfitError(f"{rec.name}: extension parameter '{key}' is missing or has the wrong shape")
        if constants.size != (1 if self.method == "kirszbraun" else self.n_out) or not np.all(constants >= 0):
            raise LipfitError(f"{rec.name}: extension parameter 'constants' does not match the dataset")
        _check_targets(rec)
        if self.method == "kirszbraun" and not metric.hilbert:
            raise LipfitError(f"{rec.name}: a Kirszbraun extension in the {metric.label} metric (the file is "
                              "inconsistent: Kirszbraun's theorem needs a Euclidean norm)")
        self._certified = _rederived_certificate(rec.name, self.method, x, p, constants, metric)
        self._x, self._params, self._constants = x, p, constants
        self._noisy = rec.dataset.noise_bound != 0 or bool(rec.config.get("eps", 0))
        if self.method == "kirszbraun":
            self._kirszbraun = Kirszbraun(metric.scaled(x), np.asarray(p["targets"], dtype=np.float64),
                                          float(constants[0]))
        else:
            up, lo = (np.asarray(p[k], dtype=np.float64) for k in names)
            self._upper = [ConeEnvelope(x, up[:, k], float(constants[k]), metric=metric) for k in range(self.n_out)]
            self._lower = [ConeEnvelope(x, lo[:, k], float(constants[k]), metric=metric) for k in range(self.n_out)]

    @property
    def certified_lipschitz(self) -> float | None:
        return self._certified

    def _envelopes(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = np.stack([c.upper(x) for c in self._upper], axis=1)
        l = np.stack([c.lower(x) for c in self._lower], axis=1)
        return u, l

    def predict(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        if self.method == "kirszbraun":
            return self._kirszbraun(self.metric.scaled(x))
        if self.method == "mcshane":
            return np.stack([c.upper(x) for c in self._upper], axis=1)
        if self.method == "whitney":
            return np.stack([c.lower(x) for c in self._lower], axis=1)
        u, l = self._envelopes(x)
        return 0.5 * (u + l)

    def export_graph(self):
        """The envelopes as one explicit graph operation over the stored data, for ``lipfit
        export``; the Kirszbraun extension has no fixed graph (each value solves a QP)."""
        from lipfit.plugin import Graph, Op

        if self.method == "kirszbraun":
            raise LipfitError("kirszbraun cannot be exported: each of its values solves a quadratic program "
                              "over the data, which no fixed torch or ONNX graph computes; export mcshane, "
                              "whitney or midpoint (same data, explicit formulas) or a LipNet instead")
        if not self.metric.euclidean:
            raise LipfitError(f"an extension in the {self.metric.label} metric cannot be exported: the exported "
                              "envelope graph computes Euclidean distances; export a LipNet, or fit with --metric l2 "
                              "and no input weights")
        arrays = {"points": self._x, "upper": np.asarray(self._params["upper_targets"], dtype=np.float64),
                  "lower": np.asarray(self._params["lower_targets"], dtype=np.float64),
                  "constants": self._constants}
        return Graph(self.n_in, self.n_out, (Op("envelope", arrays, {"kind": self.method}),), "envelope")

    @staticmethod
    def certify_graph(graph) -> dict | None:
        """The exported envelopes' certificate, re-derived from the graph's data and constants."""
        (op,) = graph.ops
        targets = {"upper_targets": op["upper"], "lower_targets": op["lower"]}
        value = _rederived_certificate("the exported graph", op["kind"], op["points"], targets, op["constants"])
        return {"value": value, "method": "McShane/Whitney envelopes: the component constants "
                                          "(re-derived from the exported data)"}

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """A proven bound on the float64 evaluation error of the envelopes over [lo, hi]
        (:func:`lipfit.exact.forward_error.graph_evaluation_error` of their graph),
        and for Kirszbraun the budget every delivered value is checked against (the QP's duality
        gap, :mod:`.kirszbraun_error`)."""
        if self.method == "kirszbraun":
            corners = self.metric.scaled(np.stack([lo, hi]))
            radius = inflate(float(np.sqrt((np.abs(corners).max(axis=0) ** 2).sum())), 2 * lo.size + 2)
            return inflate(self._kirszbraun.budget(radius) + self._scaling_error(radius), 1)
        if not self.metric.euclidean:
            return _envelope_error(self.metric, self._x, self._params, self._constants, lo, hi)
        from lipfit.plugin import graph_evaluation_error

        return graph_evaluation_error(self.export_graph(), lo, hi)

    def _scaling_error(self, radius: float) -> float:
        """In a weighted l2 metric the extension is built on the float points fl(w x_i) and
        evaluated at fl(w q); the certified function is K(w q), K the exact extension of those
        points, so each delivered value (and each training residual) is off by at most
        L ||fl(w q) - w q|| <= L u ||w q|| (one rounded product per coordinate), with ||w q|| <=
        ``radius``.  0 without weights (no scaling is done)."""
        if self.metric.weights is None or self._kirszbraun.constant is not None:
            return 0.0
        return inflate(self._kirszbraun.L * UNIT_ROUNDOFF * radius, 3)

    def band_bound(self, x: np.ndarray, l_g: float) -> np.ndarray | None:
        """A certified bound on ||f(x) - g(x)|| for every g with component constants at most
        ``l_g`` that interpolates the data exactly (no noise, eps = 0), when ``l_g`` is at most
        every component constant of the fit: such a g lies between the envelopes [l, u], so the
        midpoint is within (u - l)/2 of it and McShane/Whitney within u - l.  Each delivered
        value is within the evaluation error E of the exact one (three charges: u, l and f),
        and the norm's rounding is charged by (1 + gamma_4).  None for Kirszbraun, with noise or
        a tolerance, or when E is not known."""
        if (self.method == "kirszbraun" or self._noisy or not self._constants.size
                or l_g > self._constants.min()):
            return None
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        lo, hi = np.minimum(x.min(axis=0), self._x.min(axis=0)), np.maximum(x.max(axis=0), self._x.max(axis=0))
        e = self.evaluation_error(lo, hi)
        if e is None or not np.isfinite(e):
            return None
        half = self.band(x)
        return ((half if self.method == "midpoint" else 2 * half) + 3 * e) * (1 + gamma(4))

    def band(self, x: np.ndarray) -> np.ndarray | None:
        """Per point, the Euclidean norm over outputs of (u - l)/2: every function with the
        fit's component constants that fits the data (within eps) lies in [l, u].
        None for Kirszbraun."""
        if self.method == "kirszbraun":
            return None
        u, l = self._envelopes(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64))
        return np.sqrt((((u - l) / 2) ** 2).sum(axis=1))


def _envelope_error(metric: Metric, x: np.ndarray, params: dict, constants: np.ndarray,
                    lo: np.ndarray, hi: np.ndarray) -> float:
    """A proven bound on the float64 evaluation error of the envelopes over [lo, hi] in a metric
    other than the plain Euclidean one: each term U_ik + L_k d(q, x_i) is within
    gamma_{n+8} (|U_ik| + L_k far) of its exact value, far bounding every distance from the box
    to a data point (its computed value rounded up), and a min, max or mean of such terms is
    within the same of its exact value (the mean's one extra rounding is in the margin)."""
    far_each = metric.gap_norm(np.maximum(np.abs(x - lo), np.abs(x - hi)))
    far = inflate(float(far_each.max()), metric.operations(x.shape[1]) + 2)
    top = float(max(np.abs(params["upper_targets"]).max(), np.abs(params["lower_targets"]).max()))
    term = gamma(x.shape[1] + 8) * (top + constants * far)
    return inflate(float(np.sqrt((term**2).sum())), constants.size + 2)


class ExtensionBackend(Backend):
    name = "extension"
    methods = ("mcshane", "whitney", "midpoint", "kirszbraun")
    #: the input metrics each method is exact and certified in (any weights)
    metrics = {**{m: ("l2", "l1", "linf") for m in ("mcshane", "whitney", "midpoint")}, "kirszbraun": ("l2",)}
    metric_reasons = {"kirszbraun": "Kirszbraun's theorem holds in Euclidean (Hilbert) norms only, so no "
                                    "vector-valued extension with the same constant need exist; use mcshane, "
                                    "whitney or midpoint, or --metric l2 with input weights"}
    layers: tuple[str, ...] = ()
    options = frozenset({"lipschitz", "eps", "output_norm", "smoothing_steps"})
    #: ``--eps data[:F]``: each sample's tolerance is F eps_i (its own noise bound)
    per_sample_eps = True
    #: every method takes --eps auto and --lipschitz auto, scored by its own fits; a Kirszbraun
    #: tolerance fit smooths its targets iteratively (about 1 s for 240 points in 3-D at 150
    #: steps, within 1e-4 of the final fit's constant at 600), so it gets a coarser search, and
    #: its least tolerance for a given L has no closed form, so L is searched through eps
    tuning = {**{m: Tuning(m, lipschitz=True, fold_keeps=("output_norm",))
                 for m in ("mcshane", "whitney", "midpoint")},
              "kirszbraun": Tuning("kirszbraun", lipschitz=True, lipschitz_through_eps=True, grid=7, rounds=1,
                                   per_round=3, fold_options={"smoothing_steps": 150}, fold_keeps=("output_norm",))}
    version = __version__

    def fit(self, ds: Dataset, method: str, options: dict[str, Any], progress: Progress) -> ModelRecord:
        if method not in self.methods:
            raise unknown_choice("method", method, self.methods)
        factor = data_factor(options.get("eps"))
        if factor is not None:
            tol = per_sample_tolerance(ds, factor)
            eps = float(tol.max())
        else:
            eps = float(options.get("eps", 0.0))
            if not eps >= 0:
                raise UsageError(f"--eps must be >= 0, got {eps}")
            tol = eps
        norm = str(options.get("output_norm", "2"))
        if norm not in OUTPUT_NORMS:
            raise unknown_choice("output norm", norm, OUTPUT_NORMS)
        if not np.isfinite(ds.lipschitz_data_upper):
            raise LipfitError("L_data of this dataset is only bracketed with no finite upper end; "
                              "resample without a time limit")
        user_l = options.get("lipschitz")
        x, y, metric = ds.x, ds.y, ds.metric
        config: dict[str, Any] = {"eps": eps, "output_norm": norm}
        if factor is not None:
            config["eps_data"] = factor
        if method == "kirszbraun":
            if norm != "2":
                raise UsageError("--output-norm inf applies to the componentwise methods; kirszbraun is Euclidean")
            if eps > 0:
                progress({"stage": "smoothing targets"})
                steps = int(options.get("smoothing_steps", 600))
                if steps < 1:
                    raise UsageError(f"smoothing_steps must be >= 1, got {steps}")
                sm = smooth_targets(metric.scaled(x), y, tol, steps=steps)
                z, needed = sm.z, sm.lipschitz
                config.update(lipschitz_reached=sm.lipschitz, lipschitz_lower_bound=sm.lower)
            else:
                z, needed = y.copy(), ds.lipschitz_data_upper
            if metric.weights is not None:  # the extension is built on diag(w) x_i: their L_data too
                needed = max(needed, _kirszbraun_need(x, z, metric))
            L = self._constant(user_l, needed, "L_data" if eps == 0 else "the smoothed targets' L_data")
            params = {"targets": z, "constants": np.array([L])}
            cert = Certificate(L, KIRSZBRAUN_LABEL)
        else:
            if eps > 0:  # shifted data: the envelopes stay within eps of every y_i
                lks = np.array([tolerant_lower_bound(x, y[:, [k]], tol, metric=metric) for k in range(y.shape[1])])
                shift = np.broadcast_to(np.asarray(tol, dtype=np.float64), (y.shape[0],))[:, None]
                upper_t, lower_t = y + shift, y - shift
            else:
                lks = _component_constants(x, y, metric) if y.shape[1] > 1 else np.array([ds.lipschitz_data_upper])
                upper_t = lower_t = y
            if user_l is not None:
                lks = np.full(y.shape[1], self._constant(user_l, float(lks.max()),
                                                         "the largest component's L_data"))
            config["lipschitz_inf"] = float(lks.max())
            euclid = float(np.sqrt((lks**2).sum()))
            how = ("McShane/Whitney extension (exact)" if y.shape[1] == 1
                   else "componentwise extension: sqrt(sum of component constants^2)")
            cert = Certificate(euclid, how)
            params = {"upper_targets": upper_t, "lower_targets": lower_t, "constants": lks}
        return ModelRecord(
            backend=self.name, method=method, layer=None, config=config,
            parameters=params, certificate=cert, dataset=ds,
        )

    @staticmethod
    def _constant(user_l: Any, needed: float, what: str) -> float:
        if user_l is None:
            return float(needed)
        L = float(user_l)
        if not L >= needed * (1 - 1e-12):
            raise UsageError(f"--lipschitz {L:g} is below {what} = {needed:.6g}; an interpolant needs L >= it")
        return max(L, float(needed))

    def load(self, rec: ModelRecord) -> ExtensionPredictor:
        return ExtensionPredictor(rec)


BACKEND = ExtensionBackend()
