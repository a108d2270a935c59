"""The ``smooth`` method: a C^{1,1} interpolant with a certified Lipschitz constant of its gradient.

Per output, F = q + E: q a quadratic trend fitted to the data by least squares (``trend:
quadratic``, the default with enough points; ``none`` for the pure extension: an affine trend,
which the extension commutes with), and E the
Azagra-Le Gruyer-Mudarra extension of a jet of the residuals (:mod:`.smooth`), whose gradients a
cone program chooses from the values (least Lip(grad) first, then nearest to local quadratic
fits within 5 % of that least value).  F interpolates the data (within eps), and

    Lip(grad F_k) <= ||Hess q_k||_2 + M_k,   M_k >= Gamma of the stored residual jet,

re-derived on every load from the stored jet over all pairs (rounding charged), never read from
the file.  For several outputs the bound of the Jacobian's variation in the operator norm is
sqrt(sum_k (||Hess q_k|| + M_k)^2).  F grows quadratically away from the data, so it has no
global Lipschitz constant: its ``certified_lipschitz`` is None, and the certified numbers are the
gradient's constant and the bars (the data's, for any model).

Inputs in l2, plain or weighted (Wells' condition is a Hilbert-space fact, and ||diag(w) x||_2 is
a Hilbert norm): with weights the model is F(z) with z = diag(w) x, fitted on the scaled data
points, so Lip(grad F) is in the weighted metric (||grad F(z) - grad F(z')|| <= M ||z - z'||, the
gradient in the dual norm), and ``evaluation_error`` charges the rounding of the scaling.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lipfit.plugin import (
    Certificate,
    LipfitError,
    ModelRecord,
    UNIT_ROUNDOFF,
    UsageError,
    exact_curvature_lower,
    gamma,
    inflate,
    spectral_norm_upper,
)

from .model import ExtensionModel, FitRequest, Fitted
from .smooth import fit_jet, local_jet, wells_gamma
from .smooth_conv import Pieces, conv_values, pieces

TRENDS = ("quadratic", "none")
#: how the gradients at the data are chosen: the least-M cone program, or local quadratic fits
JET_NAMES = {"program": "cone-program", "local": "local-fit"}
JETS = tuple(JET_NAMES)
#: --jet auto: the cone program up to this many points, local fits above (the program's
#: interior-point solves grow like a dense system in the N d gradients)
JET_PROGRAM_MAX = 1000
LABEL = ("C^{1,1} extension (Azagra-Le Gruyer-Mudarra) of a {jet} jet: no global Lipschitz bound "
         "(it grows quadratically); its gradient's constant is certified")
#: each delivered value's duality gap must be below this share of the values' scale
GAP_BUDGET = 1e-8
#: data points of the proven lower bound on the truth's Lip(grad g) (a seeded subset above it: ~5 ms a point)
CURVATURE_POINTS = 500


def _monomials(x: np.ndarray, trend: str) -> np.ndarray:
    """Columns 1 and x_j, and x_j x_l (j <= l) for a quadratic trend.  ``none`` still removes an
    affine trend: the extension commutes with adding affine functions (exactly, in exact
    arithmetic), and the residuals' small gradients keep the pieces z_i = x_i/2 - g_i/(2M) of the
    data's scale when M is small (an affine field's jet has Gamma ~ 0)."""
    cols = [np.ones((x.shape[0], 1)), x]
    if trend == "quadratic":
        iu = np.triu_indices(x.shape[1])
        cols.append(x[:, iu[0]] * x[:, iu[1]])
    return np.hstack(cols)


def _trend_parts(coef: np.ndarray, d: int) -> tuple[float, np.ndarray, np.ndarray]:
    """(c, b, H) of q(x) = c + b.x + x^T H x / 2 from its monomial coefficients."""
    h = np.zeros((d, d))
    if coef.size > 1 + d:
        iu = np.triu_indices(d)
        h[iu] = coef[1 + d:]
        h = h + h.T  # x_j^2 has coefficient h_jj / 2 after doubling the diagonal
    return float(coef[0]), coef[1 : 1 + d], h


def _hessian_norm(coef: np.ndarray, d: int) -> float:
    if coef.size <= 1 + d:
        return 0.0
    return spectral_norm_upper(_trend_parts(coef, d)[2])


class SmoothModel(ExtensionModel):
    target_keys = ("targets",)
    supported_metrics = ("l2",)

    def __init__(self, rec: ModelRecord):
        super().__init__(rec)
        d, m = self.n_in, self.n_out
        self._w = None if rec.dataset.metric.weights is None else rec.dataset.metric.w(d)
        self._z = self.metric.scaled(self._x)
        self._coef = np.asarray(rec.parameters["trend"], dtype=np.float64).reshape(m, -1)
        self._trend = str(rec.config.get("trend", "none"))
        grads = np.asarray(rec.parameters["gradients"], dtype=np.float64).reshape(-1, m, d)
        self._grad_max = [float(np.sqrt((grads[:, k, :] ** 2).sum(axis=1)).max(initial=0.0)) for k in range(m)]
        resid = self._residual_values(np.asarray(rec.parameters["targets"], dtype=np.float64))
        self._pieces = [pieces(self._z, resid[:, k], grads[:, k, :], float(self._constants[k])) for k in range(m)]
        self._gradient_constant = gradient_constant(self._coef, self._constants, d)
        self._scale = 1.0 + float(np.abs(rec.parameters["targets"]).max())

    # --- the fit -------------------------------------------------------------------------------
    @classmethod
    def fit_parameters(cls, req: FitRequest) -> Fitted:
        ds = req.dataset
        if req.lipschitz is not None:
            raise UsageError("--lipschitz does not apply to smooth (it has no global Lipschitz constant; its "
                             "gradient's constant is the least the data allow)")
        x, n, d = ds.metric.scaled(ds.x), ds.n_points, ds.n_in  # the fit's coordinates: z = diag(w) x
        trend = str(req.options.get("trend") or ("quadratic" if n >= 2 * _monomials(x[:1], "quadratic").shape[1] else "none"))
        if trend not in TRENDS:
            raise UsageError(f"unknown trend '{trend}'; valid: {', '.join(TRENDS)}")
        jet_kind = str(req.options.get("jet") or ("program" if n <= JET_PROGRAM_MAX else "local"))
        if jet_kind not in JETS:
            raise UsageError(f"unknown jet '{jet_kind}'; valid: {', '.join(JETS)}")
        tol = np.broadcast_to(np.asarray(req.tol, dtype=np.float64), (n,))
        basis = _monomials(x, trend)
        coef = np.linalg.lstsq(basis, ds.y, rcond=None)[0].T
        q = trend_values(coef, x)
        targets, grads = np.empty_like(ds.y), np.empty((n, ds.n_out, d))
        for k in range(ds.n_out):
            req.progress({"stage": f"output {k + 1} of {ds.n_out}: {JET_NAMES[jet_kind]} jet"})
            r = ds.y[:, k] - q[:, k]
            jet = fit_jet(x, r, tol) if jet_kind == "program" else local_jet(x, r)
            targets[:, k] = np.clip(jet.f + q[:, k], ds.y[:, k] - tol, ds.y[:, k] + tol)
            grads[:, k, :] = jet.g
        # the constants from the residual jet exactly as a load recomputes it (targets - trend),
        # with a margin of 1e-12 for another machine's rounding of the same sums
        resid = targets - q
        consts = []
        for k in range(ds.n_out):
            value, pair = wells_gamma(x, resid[:, k], grads[:, k, :])
            if not np.isfinite(value):
                raise LipfitError(f"output {k + 1}: no C^{{1,1}} interpolant fits points {pair[0]} and {pair[1]} "
                                  "(they coincide, or nearly, with different values): give --eps, the data's noise bound")
            consts.append(max(value * (1 + 1e-12), _floor(grads[:, k, :], x)))
        constants = np.array(consts)
        coef_arr = coef
        params = {"targets": targets, "gradients": grads.reshape(n, -1), "trend": coef_arr, "constants": constants}
        grad_l = gradient_constant(coef_arr, constants, d)
        # what the data imply about every C^{1,1} function within their noise bounds, the truth's
        # gradient included: a proven lower bound on its Lipschitz constant (in exact arithmetic)
        req.progress({"stage": "the data's lower bound on Lip(grad g)"})
        lower = exact_curvature_lower(ds.x, ds.y, tol, limit=CURVATURE_POINTS, weights=ds.metric.weights)
        config = {"trend": trend, "jet": jet_kind, "gradient_lipschitz": grad_l,
                  "gradient_lipschitz_lower_bound": lower.value}
        return Fitted(config, params, Certificate(None, LABEL.replace("{jet}", JET_NAMES[jet_kind])))

    # --- the checks on loading -----------------------------------------------------------------
    def n_constants(self) -> int:
        return self.n_out

    def check_targets(self, rec: ModelRecord, tol: np.ndarray) -> None:
        p = rec.parameters
        n, d, m = rec.dataset.n_points, rec.dataset.n_in, rec.dataset.n_out
        if np.shape(p.get("gradients")) != (n, m * d) or "trend" not in p:
            raise LipfitError(f"{rec.name}: smooth parameters 'gradients' or 'trend' are missing or have the wrong shape")
        width = np.shape(p["trend"])[1] if np.ndim(p["trend"]) == 2 else -1
        if np.shape(p["trend"])[0] != m or width not in (self._width("none"), self._width("quadratic")):
            raise LipfitError(f"{rec.name}: smooth parameter 'trend' has the wrong shape")
        off = np.abs(np.asarray(p["targets"], dtype=np.float64) - rec.dataset.y).max(axis=1)
        if not np.all(off <= tol * (1 + 1e-12)):
            raise LipfitError(f"{rec.name}: the stored targets lie up to {off.max():.6g} from the embedded "
                              f"dataset's y, beyond the recorded eps {float(tol.max()):g} (the file is inconsistent)")

    def _width(self, trend: str) -> int:
        return _monomials(np.zeros((1, self.n_in)), trend).shape[1]

    @staticmethod
    def certificate_of(name: str, x: np.ndarray, params: dict, constants: np.ndarray, metric: Any) -> float | None:
        """None (no global Lipschitz bound); first each stored M_k is checked against Gamma of its
        residual jet over all pairs (refused below it: no extension with that constant exists)."""
        x = metric.scaled(x)
        n, d = x.shape
        m = constants.size
        coef = np.asarray(params["trend"], dtype=np.float64).reshape(m, -1)
        grads = np.asarray(params["gradients"], dtype=np.float64).reshape(n, m, d)
        targets = np.asarray(params["targets"], dtype=np.float64)
        resid = targets - trend_values(coef, x)
        for k in range(m):
            need, _ = wells_gamma(x, resid[:, k], grads[:, k, :])
            if not constants[k] >= need:
                raise LipfitError(f"{name}: stored gradient constant {constants[k]:.6g} of output {k + 1} is below the "
                                  f"{need:.6g} its own jet needs (the file is inconsistent)")
        return None

    # --- evaluation ----------------------------------------------------------------------------
    def _residual_values(self, targets: np.ndarray) -> np.ndarray:
        return targets - self._trend_values(self._z)

    def _trend_values(self, x: np.ndarray) -> np.ndarray:
        return trend_values(self._coef, x)

    def _evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self.metric.scaled(np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64))
        vals = self._trend_values(x)
        jac = np.empty((x.shape[0], self.n_out, self.n_in))
        for k, pc in enumerate(self._pieces):
            v, g, gaps = conv_values(pc, x)
            worst = float(gaps.max(initial=0.0))
            if worst > GAP_BUDGET * self._scale:
                raise LipfitError(f"the smooth model's QP at a query left a duality gap {worst:.3g}, above its budget "
                                  f"{GAP_BUDGET * self._scale:.3g}")
            vals[:, k] += v
            c, b, h = _trend_parts(self._coef[k], self.n_in)
            jac[:, k, :] = g + b[None, :] + x @ h
        return vals, (jac if self._w is None else jac * self._w)  # d/dx = d/dz diag(w)

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self._evaluate(x)[0]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self._evaluate(x)[1]

    @property
    def certified_gradient_lipschitz(self) -> float:
        return self._gradient_constant

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """Per output, the gap budget every value is checked against plus the rounding of the
        value's float64 sums (at most gamma_c of the sum of their terms' magnitudes over the box)
        and, with weights, the rounding of z = diag(w) x (at most u ||z|| in z, times a bound of
        ||grad F|| there: the trend's, plus the largest jet gradient and M times the distance to
        its data point); the Euclidean norm over outputs."""
        corner = np.maximum(np.abs(lo), np.abs(hi))
        if self._w is not None:
            corner = corner * self._w * (1 + 4 * UNIT_ROUNDOFF)
        radius = float(np.sqrt((corner ** 2).sum())) * (1 + 4 * UNIT_ROUNDOFF)
        out = 0.0
        trend = "quadratic" if self._coef.shape[1] > 1 + self.n_in else "none"
        mono = np.abs(_monomials(corner[None, :], trend))[0]
        for k, pc in enumerate(self._pieces):
            reach = radius + float(np.sqrt((pc.z ** 2).sum(axis=1)).max())
            mag = pc.m * reach ** 2 + float(np.abs(pc.w).max()) + 0.5 * pc.m * radius ** 2
            mag += float(np.abs(self._coef[k]) @ mono)
            e = GAP_BUDGET * self._scale + gamma(self._x.shape[0] + 4 * self.n_in + 20) * mag
            if self._w is not None:
                b = _trend_parts(self._coef[k], self.n_in)[1]
                data_reach = radius + float(np.sqrt((self._z ** 2).sum(axis=1)).max())
                grad = (float(np.linalg.norm(b)) + _hessian_norm(self._coef[k], self.n_in) * radius
                        + self._grad_max[k] + float(self._constants[k]) * data_reach)
                e += inflate(grad * 2 * UNIT_ROUNDOFF * radius, 8)
            out += e * e
        return inflate(float(np.sqrt(out)), 3)

    def export_graph(self):
        raise LipfitError("smooth cannot be exported: each of its values solves a quadratic program over the data, "
                          "which no fixed torch or ONNX graph computes")


def trend_values(coef: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The trends q_k at the rows of x, (N, m): one function for the fit and every load, so both
    compute the residual jet from the same float64 sums."""
    return _monomials(x, "quadratic" if coef.shape[1] > 1 + x.shape[1] else "none") @ coef.T


def _floor(g: np.ndarray, x: np.ndarray) -> float:
    """A least M for the pieces' numerics: z_i = x_i/2 - g_i/(2M) stays within 1e6 diameters of
    the data (M at least 1e-6 of the gradients' size over the data's diameter).  An M above the
    jet's Gamma is valid but bends an affine jet by up to (M/2) h^2, so the floor is no larger."""
    diam = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0))) or 1.0
    return max(1e-6 * float(np.abs(g).max(initial=0.0)) / diam, 1e-300)


def gradient_constant(coef: np.ndarray, constants: np.ndarray, d: int) -> float:
    """sqrt(sum_k (||Hess q_k|| + M_k)^2), rounded up (a single output: the sum itself)."""
    per = np.array([inflate(_hessian_norm(coef[k], d) + float(constants[k]), 1) for k in range(constants.size)])
    if per.size == 1:
        return float(per[0])
    return inflate(float(np.sqrt((per ** 2).sum())), 2 * per.size + 2)


__all__ = ["SmoothModel", "Pieces", "TRENDS"]
