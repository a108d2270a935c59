"""A model plus the extension of its training residuals, as one loaded model
(:mod:`lipfit.fitting.residual` makes it)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lipfit.errors import LipfitError
from lipfit.exact.rigor import UNIT_ROUNDOFF, inflate
from lipfit.fitting.certificates import best_certificate
from lipfit.fitting.sdk import Predictor

if TYPE_CHECKING:
    from lipfit.exact.graph import Graph


class ResidualCorrected(Predictor):
    """A model ``base`` plus the extension ``residual`` of its training residuals."""

    def __init__(self, base: Predictor, residual: Predictor):
        if (base.n_in, base.n_out) != (residual.n_in, residual.n_out) or base.metric != residual.metric:
            raise LipfitError("the residual extension does not match its model (inputs, outputs or metric)")
        self.base, self.residual = base, residual
        self.n_in, self.n_out, self.metric = base.n_in, base.n_out, base.metric

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self.base.predict(x) + self.residual.predict(x)

    def parts(self) -> list[tuple[str, float | None]]:
        """The proven Lipschitz bound of each part: the model's best, then the extension's."""
        out = []
        for name, pred in (("model", self.base), ("residual extension", self.residual)):
            best = best_certificate(pred)
            out.append((name, None if best is None else best["value"]))
        return out

    @property
    def certified_lipschitz(self) -> float | None:
        values = [v for _, v in self.parts()]
        return None if None in values else inflate(sum(values), 1)  # type: ignore[arg-type]

    def jacobian(self, x: np.ndarray) -> np.ndarray | None:
        a, b = self.base.jacobian(x), self.residual.jacobian(x)
        return None if a is None or b is None else a + b

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """The parts' proven evaluation errors, plus the float addition's: each output's sum is
        rounded by at most u |a_j + b_j|, so by u ||a + b|| in all, and ||a + b|| <= M, where M
        bounds the exact sum on [lo, hi] through its value at the centre c and its certificate:
        ||F(x)|| <= ||F(c)|| + L ||x - c||, ||x - c|| <= ||(hi - lo) / 2|| in the metric."""
        e1, e2, lip = self.base.evaluation_error(lo, hi), self.residual.evaluation_error(lo, hi), self.certified_lipschitz
        if e1 is None or e2 is None or lip is None:
            return None
        c = 0.5 * (np.asarray(lo, dtype=float) + np.asarray(hi, dtype=float))
        radius = float(self.metric.norm(((np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)) / 2)[None, :])[0])
        at_centre = float(np.linalg.norm(self.predict(c[None, :])[0]))
        bound = inflate(at_centre + 2 * (e1 + e2) + lip * inflate(radius, self.n_in + 2), 6)
        return inflate(e1 + e2 + UNIT_ROUNDOFF * bound, 4)

    def export_graph(self) -> Graph | None:
        raise LipfitError("a model with a residual extension is not exported (export the model without it)")
