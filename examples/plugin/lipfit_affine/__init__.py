"""A minimal third-party lipfit backend: y = A x + b by least squares.

Its certified Lipschitz constant is exact: the spectral norm of A.  This is the whole plugin
protocol: ``name``, ``methods``, ``layers``, ``options``, ``fit`` and ``load``.
"""

from __future__ import annotations

import numpy as np

from lipfit.model import Certificate, ModelRecord


class AffinePredictor:
    def __init__(self, rec: ModelRecord):
        self.a = np.asarray(rec.parameters["A"], dtype=np.float64)
        self.b = np.asarray(rec.parameters["b"], dtype=np.float64)
        self.n_in, self.n_out = self.a.shape[1], self.a.shape[0]
        self.certified_lipschitz = rec.certificate.upper

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.atleast_2d(x) @ self.a.T + self.b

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
        cert = Certificate(float(np.linalg.norm(a, 2)), "spectral norm of A (exact)")
        return ModelRecord("affine", method, None, {}, {"A": a, "b": b}, cert, ds)

    def load(self, rec: ModelRecord) -> AffinePredictor:
        return AffinePredictor(rec)


BACKEND = AffineBackend()
