"""A minimal third-party lipfit backend: y = A x + b by least squares.

Its certified Lipschitz constant is the spectral norm of A, bounded above with its rounding
charged and re-derived from A on load (never read from the file).  This is the whole plugin
protocol: ``name``, ``methods``, ``layers``, ``options``, ``fit`` and ``load``; the predictor's
optional ``evaluation_error`` (a proven bound on its float error over a box) lets the sup error
bounds of ``lipfit bound`` be certified for it.
"""

from __future__ import annotations

import numpy as np

from lipfit.plugin import Certificate, Graph, ModelRecord, affine, graph_evaluation_error, spectral_norm_upper


class AffinePredictor:
    def __init__(self, rec: ModelRecord):
        self.a = np.asarray(rec.parameters["A"], dtype=np.float64)
        self.b = np.asarray(rec.parameters["b"], dtype=np.float64)
        self.n_in, self.n_out = self.a.shape[1], self.a.shape[0]
        self.certified_lipschitz = spectral_norm_upper(self.a)

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.atleast_2d(x) @ self.a.T + self.b

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float:
        return graph_evaluation_error(Graph(self.n_in, self.n_out, (affine(self.a, self.b),), "affine"), lo, hi)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.a, (np.atleast_2d(x).shape[0], *self.a.shape)).copy()


class AffineBackend:
    name = "affine"
    methods = ("lstsq",)
    layers: tuple[str, ...] = ()
    options = frozenset()

    def fit(self, ds, method, options, progress) -> ModelRecord:
        design = np.hstack([ds.x, np.ones((ds.n_points, 1))])
        coef, *_ = np.linalg.lstsq(design, ds.y, rcond=None)
        a, b = coef[:-1].T, coef[-1]
        cert = Certificate(spectral_norm_upper(a), "spectral norm of A (a proven upper bound)")
        return ModelRecord("affine", method, None, {}, {"A": a, "b": b}, cert, ds)

    def load(self, rec: ModelRecord) -> AffinePredictor:
        return AffinePredictor(rec)


BACKEND = AffineBackend()
