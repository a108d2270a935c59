"""The envelope methods: ``mcshane`` (upper envelope), ``whitney`` (lower) and ``midpoint``
(their mean), for scalar outputs or componentwise for vectors.

Each is exact in any weighted l1, l2 or l-inf input norm.  The certificate is L for a scalar
output and sqrt(sum_k L_k^2) for componentwise vectors in the Euclidean norm (max_k L_k in the
l-inf norm).  The three share their parameters (the upper and lower targets and the component
constants) and differ in what they deliver from the two envelopes u and l.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any, ClassVar

import numpy as np

from lipfit.plugin import (
    EUCLIDEAN,
    Certificate,
    ConeEnvelope,
    Graph,
    LipfitError,
    Metric,
    ModelRecord,
    Op,
    gamma,
    graph_evaluation_error,
    inflate,
    lipschitz_data,
)

from .model import ExtensionModel, FitRequest, Fitted, chosen_constant
from .tolerance import envelope_gap_ratio, tolerant_lower_bound


def _component_constants(x: np.ndarray, z: np.ndarray, metric: Metric) -> np.ndarray:
    return np.array([lipschitz_data(x, z[:, [k]], metric=metric).value for k in range(z.shape[1])])


def envelope_certificate(name: str, x: np.ndarray, params: dict, constants: np.ndarray,
                         metric: Metric = EUCLIDEAN) -> float:
    """Componentwise envelopes min_i (z_i + L_k ||x - x_i||) (and the max, and their mean) are
    L_k-Lipschitz for any targets, so the Euclidean certificate is sqrt(sum_k L_k^2).  A file
    whose constants are below what its own targets need (its envelopes would not fit the data)
    is refused."""
    up, lo = (np.asarray(params[k], dtype=np.float64) for k in ("upper_targets", "lower_targets"))
    for k in range(constants.size):
        need = envelope_gap_ratio(x, lo[:, k], up[:, k], metric=metric)
        if constants[k] < need * (1 - 1e-12):
            raise LipfitError(f"{name}: stored constant {constants[k]:.6g} of output {k + 1} is below the "
                              f"{need:.6g} its own targets need; the envelopes would not fit the data "
                              "(the file is inconsistent)")
    if constants.size == 1:
        return float(constants[0])
    return inflate(float(np.sqrt((constants**2).sum())), 2 * constants.size + 2)


class Envelopes(ExtensionModel):
    """The McShane and Whitney envelopes of the stored targets, and what a method delivers from
    them; ``band`` gives the certified half-width (u - l)/2 of the set of all L-Lipschitz fits."""

    target_keys = ("upper_targets", "lower_targets")
    supported_metrics = ("l2", "l1", "linf")
    band_multiple: ClassVar[int]
    """The delivered value is within this many half-widths (u - l)/2 of every fit in [l, u]."""

    def __init__(self, rec: ModelRecord):
        super().__init__(rec)
        up, lo = (np.asarray(self._params[k], dtype=np.float64) for k in self.target_keys)
        c, m = self._constants, self.metric
        self._upper = [ConeEnvelope(self._x, up[:, k], float(c[k]), metric=m) for k in range(self.n_out)]
        self._lower = [ConeEnvelope(self._x, lo[:, k], float(c[k]), metric=m) for k in range(self.n_out)]

    @classmethod
    def fit_parameters(cls, req: FitRequest) -> Fitted:
        ds = req.dataset
        x, y, metric = ds.x, ds.y, ds.metric
        if req.eps > 0:  # shifted data: the envelopes stay within eps of every y_i
            lks = np.array([tolerant_lower_bound(x, y[:, [k]], req.tol, metric=metric) for k in range(y.shape[1])])
            shift = np.broadcast_to(np.asarray(req.tol, dtype=np.float64), (y.shape[0],))[:, None]
            upper_t, lower_t = y + shift, y - shift
        else:
            lks = _component_constants(x, y, metric) if y.shape[1] > 1 else np.array([ds.lipschitz_data_upper])
            upper_t = lower_t = y
        if req.lipschitz is not None:
            lks = np.full(y.shape[1], chosen_constant(req.lipschitz, float(lks.max()), "the largest component's L_data"))
        how = ("McShane/Whitney extension (exact)" if y.shape[1] == 1
               else "componentwise extension: sqrt(sum of component constants^2)")
        return Fitted({"lipschitz_inf": float(lks.max())},
                      {"upper_targets": upper_t, "lower_targets": lower_t, "constants": lks},
                      Certificate(float(np.sqrt((lks**2).sum())), how))

    def n_constants(self) -> int:
        return self.n_out

    def check_targets(self, rec: ModelRecord, tol: np.ndarray) -> None:
        """The stored targets must be y shifted by each sample's tolerance, bit for bit, since the
        envelope band of ``predict --with-bound`` takes them for the data."""
        y, eps = rec.dataset.y, float(tol.max()) if tol.size else 0.0
        for key, want in (("upper_targets", y + tol[:, None]), ("lower_targets", y - tol[:, None])):
            if not np.array_equal(np.asarray(rec.parameters[key], dtype=np.float64), want):
                raise LipfitError(f"{rec.name}: the stored {key} are not the embedded dataset's y "
                                  + (f"shifted by the recorded eps {eps:g}" if eps else "")
                                  + " (the file is inconsistent)")

    certificate_of = staticmethod(envelope_certificate)

    def _envelopes(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # every envelope is on the same data points: few queries share one distance matrix
        d = self._upper[0].distances(x)
        u = np.stack([c.upper(x, d) for c in self._upper], axis=1)
        l = np.stack([c.lower(x, d) for c in self._lower], axis=1)
        return u, l

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self.deliver(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64))

    @abstractmethod
    def deliver(self, x: np.ndarray) -> np.ndarray:
        """The method's value at the rows of x (float64, C-contiguous)."""

    def export_graph(self) -> Graph:
        """The envelopes as one explicit graph operation over the stored data."""
        if not self.metric.euclidean:
            raise LipfitError(f"an extension in the {self.metric.label} metric cannot be exported: the exported "
                              "envelope graph computes Euclidean distances; export a LipNet, or fit with --metric l2 "
                              "and no input weights")
        arrays = {"points": self._x, "upper": np.asarray(self._params["upper_targets"], dtype=np.float64),
                  "lower": np.asarray(self._params["lower_targets"], dtype=np.float64),
                  "constants": self._constants}
        return Graph(self.n_in, self.n_out, (Op("envelope", arrays, {"kind": self.method}),), "envelope")

    def certify_graph(self, graph: Graph) -> dict[str, Any]:
        """The exported envelopes' certificate, re-derived from the graph's data and constants."""
        (op,) = graph.ops
        targets = {"upper_targets": op["upper"], "lower_targets": op["lower"]}
        value = envelope_certificate("the exported graph", op["points"], targets, op["constants"])
        return {"value": value, "method": "McShane/Whitney envelopes: the component constants "
                                          "(re-derived from the exported data)"}

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """A proven bound on the float64 evaluation error of the envelopes over [lo, hi]
        (:func:`lipfit.exact.forward_error.graph_evaluation_error` of their graph)."""
        if not self.metric.euclidean:
            return _envelope_error(self.metric, self._x, self._params, self._constants, lo, hi)
        return graph_evaluation_error(self.export_graph(), lo, hi)

    def band_bound(self, x: np.ndarray, l_g: float) -> np.ndarray | None:
        """A certified bound on ||f(x) - g(x)|| for every g with component constants at most
        ``l_g`` that interpolates the data exactly (no noise, eps = 0), when ``l_g`` is at most
        every component constant of the fit: such a g lies between the envelopes [l, u], so the
        delivered value is within ``band_multiple`` half-widths (u - l)/2 of it.  Each delivered
        value is within the evaluation error E of the exact one (three charges: u, l and f),
        and the norm's rounding is charged by (1 + gamma_4).  None with noise or a tolerance, or
        when E is not known."""
        if self._noisy or not self._constants.size or l_g > self._constants.min():
            return None
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        lo, hi = np.minimum(x.min(axis=0), self._x.min(axis=0)), np.maximum(x.max(axis=0), self._x.max(axis=0))
        e = self.evaluation_error(lo, hi)
        if e is None or not np.isfinite(e):
            return None
        return (self.band_multiple * self.band(x) + 3 * e) * (1 + gamma(4))

    def band(self, x: np.ndarray) -> np.ndarray:
        """Per point, the Euclidean norm over outputs of (u - l)/2: every function with the
        fit's component constants that fits the data (within eps) lies in [l, u]."""
        u, l = self._envelopes(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64))
        return np.sqrt((((u - l) / 2) ** 2).sum(axis=1))


class McShane(Envelopes):
    """The upper envelope min_i (y_i + L d(x, x_i)): the largest L-Lipschitz fit."""

    band_multiple = 2

    def deliver(self, x: np.ndarray) -> np.ndarray:
        return np.stack([c.upper(x) for c in self._upper], axis=1)


class Whitney(Envelopes):
    """The lower envelope max_i (y_i - L d(x, x_i)): the smallest L-Lipschitz fit."""

    band_multiple = 2

    def deliver(self, x: np.ndarray) -> np.ndarray:
        return np.stack([c.lower(x) for c in self._lower], axis=1)


class Midpoint(Envelopes):
    """The mean of the two envelopes: within (u - l)/2 of every L-Lipschitz fit."""

    band_multiple = 1

    def deliver(self, x: np.ndarray) -> np.ndarray:
        u, l = self._envelopes(x)
        return 0.5 * (u + l)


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
