"""The ``kirszbraun`` method: one Euclidean L-Lipschitz map for vector outputs.

Kirszbraun's theorem needs a Hilbert norm, so the method takes weighted l2 only, fitted as the
Euclidean extension of the points diag(w) x_i (its constant checked against those points' own
L_data).  Each value solves a QP (:mod:`.kirszbraun`), so the model has no fixed graph to export.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lipfit.plugin import UNIT_ROUNDOFF, Certificate, LipfitError, Metric, ModelRecord, UsageError, inflate, lipschitz_data

from .kirszbraun import KKT_TOLERANCE, Kirszbraun
from .model import ExtensionModel, FitRequest, Fitted, chosen_constant
from .tolerance import smooth_targets

LABEL = (f"Kirszbraun extension (exact constant by the Azagra-Le Gruyer-Mudarra theorem; "
         f"values from a QP solved to KKT tolerance {KKT_TOLERANCE:g} of its scale)")
METRIC_REASON = ("Kirszbraun's theorem holds in Euclidean (Hilbert) norms only, so no vector-valued extension "
                 "with the same constant need exist; use mcshane, whitney or midpoint, or --metric l2 with "
                 "input weights")


def kirszbraun_need(x: np.ndarray, z: np.ndarray, metric: Metric) -> float:
    """The least constant of a Kirszbraun extension of targets z: L_data in the metric, and in a
    weighted metric also that of the scaled points diag(w) x_i the extension is built on."""
    if x.shape[0] < 2:
        return 0.0
    need = lipschitz_data(x, z, metric=metric).upper
    if metric.weights is not None:
        need = max(need, lipschitz_data(metric.scaled(x), z).upper)
    return need


class KirszbraunModel(ExtensionModel):
    target_keys = ("targets",)
    supported_metrics = ("l2",)

    def __init__(self, rec: ModelRecord):
        if not rec.dataset.metric.hilbert:
            raise LipfitError(f"{rec.name}: a Kirszbraun extension in the {rec.dataset.metric.label} metric (the file "
                              "is inconsistent: Kirszbraun's theorem needs a Euclidean norm)")
        super().__init__(rec)
        self._kirszbraun = Kirszbraun(self.metric.scaled(self._x), np.asarray(self._params["targets"], dtype=np.float64),
                                      float(self._constants[0]))

    @classmethod
    def fit_parameters(cls, req: FitRequest) -> Fitted:
        ds = req.dataset
        if req.output_norm != "2":
            raise UsageError("--output-norm inf applies to the componentwise methods; kirszbraun is Euclidean")
        config: dict[str, Any] = {}
        if req.eps > 0:
            req.progress({"stage": "smoothing targets"})
            steps = int(req.options.get("smoothing_steps", 600))
            if steps < 1:
                raise UsageError(f"smoothing_steps must be >= 1, got {steps}")
            sm = smooth_targets(ds.metric.scaled(ds.x), ds.y, req.tol, steps=steps)
            z, needed = sm.z, sm.lipschitz
            config.update(lipschitz_reached=sm.lipschitz, lipschitz_lower_bound=sm.lower)
        else:
            z, needed = ds.y.copy(), ds.lipschitz_data_upper
        if ds.metric.weights is not None:  # the extension is built on diag(w) x_i: their L_data too
            needed = max(needed, kirszbraun_need(ds.x, z, ds.metric))
        L = chosen_constant(req.lipschitz, needed, "L_data" if req.eps == 0 else "the smoothed targets' L_data")
        return Fitted(config, {"targets": z, "constants": np.array([L])}, Certificate(L, LABEL))

    def n_constants(self) -> int:
        return 1

    def check_targets(self, rec: ModelRecord, tol: np.ndarray) -> None:
        """The targets must lie within each sample's tolerance of y."""
        off = np.linalg.norm(np.asarray(rec.parameters["targets"], dtype=np.float64) - rec.dataset.y, axis=1)
        if not np.all(off <= tol * (1 + 1e-12)):
            raise LipfitError(f"{rec.name}: the stored targets lie up to {off.max():.6g} from the embedded "
                              f"dataset's y, beyond the recorded eps {float(tol.max()):g} (the file is inconsistent)")

    @staticmethod
    def certificate_of(name: str, x: np.ndarray, params: dict, constants: np.ndarray, metric: Any) -> float:
        """L, once it is at least the targets' L_data: the theorem then gives the extension
        constant exactly L (compared in float64, to within the 1e-12 the QP works to).  A file
        whose constant is below what its own targets need is refused."""
        need = kirszbraun_need(x, np.asarray(params["targets"], dtype=np.float64), metric)
        L = float(constants[0])
        if L < need * (1 - 1e-12):
            raise LipfitError(f"{name}: stored constant {L:.6g} is below the L_data {need:.6g} of the model's "
                              "own targets; no extension with that constant exists (the file is inconsistent)")
        return L

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self._kirszbraun(self.metric.scaled(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)))

    def export_graph(self):
        raise LipfitError("kirszbraun cannot be exported: each of its values solves a quadratic program "
                          "over the data, which no fixed torch or ONNX graph computes; export mcshane, "
                          "whitney or midpoint (same data, explicit formulas) or a LipNet instead")

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """The budget every delivered value is checked against (the QP's duality gap,
        :mod:`.kirszbraun_error`), with the rounding of the input scaling charged."""
        corners = self.metric.scaled(np.stack([lo, hi]))
        radius = inflate(float(np.sqrt((np.abs(corners).max(axis=0) ** 2).sum())), 2 * lo.size + 2)
        return inflate(self._kirszbraun.budget(radius) + self._scaling_error(radius), 1)

    def _scaling_error(self, radius: float) -> float:
        """In a weighted l2 metric the extension is built on the float points fl(w x_i) and
        evaluated at fl(w q); the certified function is K(w q), K the exact extension of those
        points, so each delivered value (and each training residual) is off by at most
        L ||fl(w q) - w q|| <= L u ||w q|| (one rounded product per coordinate), with ||w q|| <=
        ``radius``.  0 without weights (no scaling is done)."""
        if self.metric.weights is None or self._kirszbraun.constant is not None:
            return 0.0
        return inflate(self._kirszbraun.L * UNIT_ROUNDOFF * radius, 3)
