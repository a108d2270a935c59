"""A verified contraction metric for systems whose Jacobian is affine in the state on a box.

If P > 0 and J(v)^T P + P J(v) + 2 c P <= 0 at every vertex v of the box, the same holds on the
whole box (the expression is affine in x), so g is contracting on D with rate c in the metric P.
Then for dx/dt = g(x) + u with both trajectories in D, ||x_a(t) - x_b(t)||_2 <=
sqrt(kappa(P)) (1 - e^{-ct}) / c * sup ||u||_2, i.e. an incremental gain sqrt(kappa(P)) / c.

For each rate c on a grid, P minimising kappa(P) is searched numerically (SLSQP on the
eigenvalue constraints of this small LMI), then *verified*: P and -(J^T P + P J + 2 c P) at every
vertex must be proven positive definite (float64 Cholesky factorisations with rounding margins,
:mod:`lipfit.exact.rigor`).  Only a verified P gives a gain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from lipfit.domain import Box
from lipfit.exact.rigor import UNIT_ROUNDOFF, eigenvalue_upper, gamma, positive_definite, product_error


@dataclass(frozen=True)
class Contraction:
    rate: float
    metric: np.ndarray
    kappa: float

    @property
    def gain(self) -> float:
        return float(np.sqrt(self.kappa) / self.rate)

    def curve(self, t: np.ndarray) -> np.ndarray:
        return np.sqrt(self.kappa) * -np.expm1(-self.rate * t) / self.rate


#: relative error allowed in each Jacobian entry as the system's closed form evaluates it
#: (a few rounded operations per entry for the registered systems)
JACOBIAN_ROUNDING = 16 * UNIT_ROUNDOFF


def verified(jacs: np.ndarray, p: np.ndarray, c: float) -> bool:
    """True only when P > 0 and -(J^T P + P J + 2 c P) > 0 at every given Jacobian are proven
    (:func:`lipfit.exact.rigor.positive_definite`), with the rounding of forming each matrix and a
    relative error of :data:`JACOBIAN_ROUNDING` in every Jacobian entry charged as uncertainty."""
    if not positive_definite(p):
        return False
    for j in jacs:
        s = -(j.T @ p + p @ j + 2 * c * p)
        jp = np.abs(j.T) @ np.abs(p)
        unc = 2 * (product_error(j.T, p) + JACOBIAN_ROUNDING * float(np.linalg.norm(jp)) * (1 + gamma(j.shape[0])))
        unc += gamma(4) * (float(np.linalg.norm(s)) + 2 * abs(c) * float(np.linalg.norm(p)))
        if not positive_definite(s, unc):
            return False
    return True


def proven_condition_number(p: np.ndarray) -> float:
    """An upper bound on lambda_max(P) / lambda_min(P) for a P already proven positive definite:
    a proven upper end over a proven lower end (:func:`lipfit.exact.rigor.eigenvalue_upper`)."""
    top = eigenvalue_upper(p)
    bottom = -eigenvalue_upper(-p)
    if not bottom > 0:
        return float("inf")
    return float(top / bottom) * (1 + 2 * UNIT_ROUNDOFF)


def _symmetric(v: np.ndarray, iu: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The symmetric P whose upper triangle (row by row) is v[:-1]; v[-1] is t."""
    n = int(iu[0].max()) + 1
    p = np.zeros((n, n))
    p[iu] = v[:-1]
    return p + np.triu(p, 1).T


def _eigen_constraint(lin, sign: float, t_coeff: float, shift: float, iu: tuple[np.ndarray, np.ndarray]):
    """SLSQP's constraint ``sign * lambda(M(v)) + t_coeff * t + shift >= 0`` and its gradient, for
    M(v) = lin(P(v)) linear in P and lambda the smallest eigenvalue (sign +1) or the largest
    (sign -1).  A simple eigenvalue with unit eigenvector u moves at d lambda = u^T dM u, and
    u^T lin(E) u = <E, sym(u s^T)> / 2 for the s that ``lin`` gives with u (so the gradient in the
    upper-triangular coordinates of P is exact, where a finite difference costs n(n+1)/2 more
    eigendecompositions per step)."""
    diag = np.flatnonzero(iu[0] == iu[1])

    def pick(v):
        w, u = np.linalg.eigh(lin.matrix(_symmetric(v, iu)))
        k = 0 if sign > 0 else -1
        return w[k], u[:, k]

    def fun(v):
        return sign * pick(v)[0] + t_coeff * v[-1] + shift

    def jac(v):
        _, u = pick(v)
        s = lin.direction(u)
        g = np.outer(u, s)
        g = (g + g.T)[iu]
        g[diag] /= 2  # a diagonal coordinate of P enters M once, an off-diagonal one twice
        return np.append(sign * g, t_coeff)

    return {"type": "ineq", "fun": fun, "jac": jac}


@dataclass(frozen=True)
class _Identity:
    """M = P: u^T E u = <E, sym(u u^T)> / 2, so s = u."""

    def matrix(self, p: np.ndarray) -> np.ndarray:
        return p

    def direction(self, u: np.ndarray) -> np.ndarray:
        return u


@dataclass(frozen=True)
class _Lyapunov:
    """M = J^T P + P J + 2 c P: u^T (J^T E + E J + 2 c E) u = <E, sym(u s^T)> / 2 with s = 2 (J u + c u)."""

    j: np.ndarray
    c: float

    def matrix(self, p: np.ndarray) -> np.ndarray:
        return self.j.T @ p + p @ self.j + 2 * self.c * p

    def direction(self, u: np.ndarray) -> np.ndarray:
        return 2 * (self.j @ u + self.c * u)


def _best_metric(jacs: np.ndarray, c: float) -> np.ndarray | None:
    """min t s.t. I <= P <= t I and J_v^T P + P J_v + 2 c P <= 0 (SLSQP on the eigenvalues, with
    their exact gradients)."""
    n = jacs.shape[1]
    iu = np.triu_indices(n)
    cons = [_eigen_constraint(_Identity(), 1.0, 0.0, -1.0, iu),       # lambda_min(P) >= 1
            _eigen_constraint(_Identity(), -1.0, 1.0, 0.0, iu)]       # lambda_max(P) <= t
    cons += [_eigen_constraint(_Lyapunov(j, c), -1.0, -1e-9, 0.0, iu)  # lambda_max(M) <= -1e-9 t
             for j in jacs]
    last = np.zeros(iu[0].size + 1)
    last[-1] = 1.0
    for scale in (1.0, 10.0, 100.0):  # restarts only when a start fails
        v0 = np.append((scale * np.eye(n))[iu], 2 * scale)
        res = minimize(lambda v: v[-1], v0, jac=lambda v: last, method="SLSQP", constraints=cons,
                       options={"maxiter": 300, "ftol": 1e-10})
        p = _symmetric(res.x, iu)
        if verified(jacs, p, c):
            return p
    return None


def contraction_metric(jacobian, box: Box, rates: np.ndarray | None = None) -> Contraction | None:
    """The verified contraction (rate, metric) with the smallest gain sqrt(kappa)/c: a coarse
    grid of rates, then a bounded scalar search around the best one.

    A rate c can only be verified when every vertex Jacobian J has all its eigenvalues' real
    parts below -c (P > 0 with (J + cI)^T P + P (J + cI) < 0 makes J + cI Hurwitz: Lyapunov),
    so rates at or above that decay are not searched; a system with an unstable vertex
    Jacobian (Lorenz, a linear map with eigenvalues in the right half-plane) is answered at once.
    This only skips searches that could not succeed; a returned metric is still verified."""
    from scipy.optimize import minimize_scalar

    jacs = jacobian(box.vertices())
    found: dict[float, Contraction] = {}
    decay = -max(float(np.linalg.eigvals(j).real.max()) for j in jacs)

    def gain(c: float) -> float:
        if not c < decay:
            return np.inf
        p = _best_metric(jacs, float(c))
        if p is None:
            return np.inf
        found[float(c)] = Contraction(float(c), p, proven_condition_number(p))
        return found[float(c)].gain

    grid = np.geomspace(0.05, 2.0, 6) if rates is None else np.asarray(rates)
    values = [gain(c) for c in grid]
    k = int(np.argmin(values))
    if not np.isfinite(values[k]):
        return None
    if rates is None:
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        minimize_scalar(gain, bounds=(lo, hi), method="bounded", options={"xatol": 1e-3 * hi, "maxiter": 12})
    return min(found.values(), key=lambda c: c.gain)
