"""A minimal third-party lipfit backend: y = A x + b by least squares.

Its certified Lipschitz constant is the spectral norm of A, bounded above with its rounding
charged and re-derived from A on load (never read from the file).  It is written against
:mod:`lipfit.plugin` only: a :class:`~lipfit.plugin.Backend` with ``fit`` and ``load``, and a
:class:`~lipfit.plugin.Predictor` with ``predict`` and ``certified_lipschitz``; it also offers
two optional hooks, ``evaluation_error`` (a proven bound on its float error over a box, which lets
the sup error bounds of ``lipfit bound`` be certified for it) and ``jacobian``.
"""

from __future__ import annotations

import numpy as np

from lipfit.plugin import (
    Backend,
    Certificate,
    Graph,
    ModelRecord,
    Predictor,
    affine,
    graph_evaluation_error,
    spectral_norm_upper,
)


class AffinePredictor(Predictor):
    def __init__(self, rec: ModelRecord):
        self.a = np.asarray(rec.parameters["A"], dtype=np.float64)
        self.b = np.asarray(rec.parameters["b"], dtype=np.float64)
        self.n_in, self.n_out = self.a.shape[1], self.a.shape[0]
        self._certified = spectral_norm_upper(self.a)

    @property
    def certified_lipschitz(self) -> float:
        return self._certified

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.atleast_2d(x) @ self.a.T + self.b

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float:
        return graph_evaluation_error(Graph(self.n_in, self.n_out, (affine(self.a, self.b),), "affine"), lo, hi)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.a, (np.atleast_2d(x).shape[0], *self.a.shape)).copy()


class AffineBackend(Backend):
    name = "affine"
    version = "0.4.0"
    methods = ("lstsq",)

    def fit(self, ds, method, options, progress) -> ModelRecord:
        design = np.hstack([ds.x, np.ones((ds.n_points, 1))])
        coef, *_ = np.linalg.lstsq(design, ds.y, rcond=None)
        a, b = coef[:-1].T, coef[-1]
        cert = Certificate(spectral_norm_upper(a), "spectral norm of A (a proven upper bound)")
        return ModelRecord("affine", method, None, {}, {"A": a, "b": b}, cert, ds)

    def load(self, rec: ModelRecord) -> AffinePredictor:
        return AffinePredictor(rec)


BACKEND = AffineBackend()
