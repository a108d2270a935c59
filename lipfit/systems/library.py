"""Built-in systems: the paper's vector field and classic test functions.

Where a closed form is known, ``lipschitz(box)`` is exact.  For a system whose Jacobian is
affine in x, sigma_max(J(x)) is a convex function of x, so its maximum over a box is attained at
a vertex; :func:`affine_jacobian_lipschitz` evaluates exactly that.
"""

from __future__ import annotations

import math

import numpy as np

from lipfit.domain import Box
from lipfit.exact.rigor import gamma, inflate, spectral_norm_upper
from lipfit.systems.system import System


def proven_norm(jacobians: np.ndarray, entry_ops: int = 3) -> float:
    """A proven upper bound on max_k ||J_k||_2 for the exact matrices that the float64 arrays
    ``jacobians`` (K, m, n) approximate, each entry within ``entry_ops`` roundings of its exact
    value: :func:`lipfit.exact.rigor.spectral_norm_upper` of each, plus gamma_{entry_ops} ||J_k||_F
    (||J - J~||_2 <= ||J - J~||_F), rounded up."""
    j = np.asarray(jacobians, dtype=np.float64)
    entries = gamma(entry_ops) * np.sqrt((j**2).sum(axis=(1, 2)))
    return max(inflate(spectral_norm_upper(jk) + float(e), 2) for jk, e in zip(j, entries))


def affine_jacobian_lipschitz(jacobian, box: Box) -> float:
    """max over D of ||J(x)||_2 for J affine in x: attained at a vertex of the box (convexity),
    bounded there with every rounding charged (:func:`proven_norm`)."""
    return proven_norm(jacobian(box.vertices()))


def _vertex_constant(jacobian):
    return lambda box: affine_jacobian_lipschitz(jacobian, box)


# --- the paper's example ------------------------------------------------------------------------
def paper_field(x):
    x1, x2, x3 = x[:, 0], x[:, 1], x[:, 2]
    return np.stack([-x1 + x3, 0.5 * x1**2 - x1 * x3 + x3 - x2, -x1 - x3], axis=1)


def paper_jacobian(x):
    x1, x3 = x[:, 0], x[:, 2]
    j = np.zeros((x.shape[0], 3, 3))
    j[:, 0, 0], j[:, 0, 2] = -1.0, 1.0
    j[:, 1, 0], j[:, 1, 1], j[:, 1, 2] = x1 - x3, -1.0, 1.0 - x1
    j[:, 2, 0], j[:, 2, 2] = -1.0, -1.0
    return j


# --- Lorenz (sigma=10, rho=28, beta=8/3) -------------------------------------------------------
_S, _R, _B = 10.0, 28.0, 8.0 / 3.0


def lorenz_field(x):
    x1, x2, x3 = x[:, 0], x[:, 1], x[:, 2]
    return np.stack([_S * (x2 - x1), x1 * (_R - x3) - x2, x1 * x2 - _B * x3], axis=1)


def lorenz_jacobian(x):
    j = np.zeros((x.shape[0], 3, 3))
    j[:, 0, 0], j[:, 0, 1] = -_S, _S
    j[:, 1, 0], j[:, 1, 1], j[:, 1, 2] = _R - x[:, 2], -1.0, -x[:, 0]
    j[:, 2, 0], j[:, 2, 1], j[:, 2, 2] = x[:, 1], x[:, 0], -_B
    return j


# --- damped pendulum ---------------------------------------------------------------------------
def pendulum_field(x):
    return np.stack([x[:, 1], -np.sin(x[:, 0]) - 0.5 * x[:, 1]], axis=1)


def _pendulum_j(c):
    c = np.atleast_1d(np.asarray(c, dtype=np.float64))
    j = np.zeros((c.shape[0], 2, 2))
    j[:, 0, 1], j[:, 1, 0], j[:, 1, 1] = 1.0, -c, -0.5
    return j


def pendulum_jacobian(x):
    return _pendulum_j(np.cos(x[:, 0]))


def _cos_range(lo: float, hi: float) -> tuple[float, float]:
    """Exact range of cos on [lo, hi]."""
    vals = [math.cos(lo), math.cos(hi)]
    k = math.ceil(lo / math.pi)
    while k * math.pi <= hi:
        vals.append(math.cos(k * math.pi))
        k += 1
    return min(vals), max(vals)


def _cos_range_wide(lo: float, hi: float) -> tuple[float, float]:
    """An interval holding cos's exact range on [lo, hi]: libm's cos is within an ulp or two, and
    the float multiples of pi can sit an ulp off the true extrema (both charged, clipped to [-1, 1])."""
    cmin, cmax = _cos_range(lo, hi)
    slack = 4 * np.spacing(1.0)
    return max(-1.0, cmin - slack), min(1.0, cmax + slack)


def pendulum_lipschitz(box: Box) -> float:
    # J is affine in c = cos(x1): the norm is convex in c, so its max is at an end of cos's range.
    return proven_norm(_pendulum_j(list(_cos_range_wide(box.lower[0], box.upper[0]))))


# --- oscillator with saturating (Coulomb-like) friction ------------------------------------------
_FRICTION, _SHARPNESS = 2.0, 5.0


def friction_field(x):
    return np.stack([x[:, 1], -x[:, 0] - _FRICTION * np.tanh(_SHARPNESS * x[:, 1])], axis=1)


def _friction_j(c):
    c = np.atleast_1d(np.asarray(c, dtype=np.float64))
    j = np.zeros((c.shape[0], 2, 2))
    j[:, 0, 1], j[:, 1, 0], j[:, 1, 1] = 1.0, -1.0, -_FRICTION * _SHARPNESS * c
    return j


def friction_jacobian(x):
    return _friction_j(1.0 / np.cosh(_SHARPNESS * x[:, 1]) ** 2)


def friction_lipschitz(box: Box) -> float:
    # J is affine in c = sech^2(5 x2), which lies in [0, 1] everywhere: the norm is convex in c,
    # so its max is at c = 0 or c = 1 (a bound on all of R^2, so on any box)
    return proven_norm(_friction_j([0.0, 1.0]))


# --- Van der Pol (mu = 1) ----------------------------------------------------------------------
def vanderpol_field(x):
    return np.stack([x[:, 1], (1.0 - x[:, 0] ** 2) * x[:, 1] - x[:, 0]], axis=1)


def vanderpol_jacobian(x):
    j = np.zeros((x.shape[0], 2, 2))
    j[:, 0, 1] = 1.0
    j[:, 1, 0] = -2.0 * x[:, 0] * x[:, 1] - 1.0
    j[:, 1, 1] = 1.0 - x[:, 0] ** 2
    return j


# --- a linear map and scalar test functions ----------------------------------------------------
_A = np.array([[1.0, 2.0], [-0.5, 1.0]])


def linear_map(x):
    return x @ _A.T


def linear_jacobian(x):
    return np.broadcast_to(_A, (x.shape[0], 2, 2)).copy()


def norm_function(x):
    return np.linalg.norm(x, axis=1)


def norm_jacobian(x):
    r = np.linalg.norm(x, axis=1, keepdims=True)
    return (x / np.where(r > 0, r, 1.0))[:, None, :]


def sine_function(x):
    return np.sin(x[:, 0])


def sine_jacobian(x):
    return np.cos(x)[:, None, :]


def sine_lipschitz(box: Box) -> float:
    cmin, cmax = _cos_range_wide(box.lower[0], box.upper[0])
    return max(abs(cmin), abs(cmax))


def friedman1(x):
    return (
        10 * np.sin(np.pi * x[:, 0] * x[:, 1])
        + 20 * (x[:, 2] - 0.5) ** 2
        + 10 * x[:, 3]
        + 5 * x[:, 4]
    )


def friedman1_jacobian(x):
    c = 10 * np.pi * np.cos(np.pi * x[:, 0] * x[:, 1])
    g = np.stack(
        [c * x[:, 1], c * x[:, 0], 40 * (x[:, 2] - 0.5), np.full(len(x), 10.0), np.full(len(x), 5.0)],
        axis=1,
    )
    return g[:, None, :]


def _box(*bounds, names=()):
    return Box(tuple(b[0] for b in bounds), tuple(b[1] for b in bounds), tuple(names))


BUILTIN_SYSTEMS: dict[str, System] = {
    s.name: s
    for s in [
        System("paper", paper_field, 3, 3, _box((-2, 2), (-10, 10), (-2, 2)),
               _vertex_constant(paper_jacobian), paper_jacobian,
               "the paper's stable 3-D vector field", affine_jacobian=True),
        System("lorenz", lorenz_field, 3, 3, _box((-20, 20), (-25, 25), (0, 50)),
               _vertex_constant(lorenz_jacobian), lorenz_jacobian,
               "Lorenz system (sigma=10, rho=28, beta=8/3)", affine_jacobian=True),
        System("pendulum", pendulum_field, 2, 2, _box((-math.pi, math.pi), (-4, 4)),
               pendulum_lipschitz, pendulum_jacobian, "damped pendulum, damping 0.5"),
        System("friction", friction_field, 2, 2, _box((-2, 2), (-2, 2)),
               friction_lipschitz, friction_jacobian,
               "oscillator with saturating friction: x1' = x2, x2' = -x1 - 2 tanh(5 x2)"),
        System("vanderpol", vanderpol_field, 2, 2, _box((-3, 3), (-3, 3)),
               None, vanderpol_jacobian, "Van der Pol oscillator (mu=1)"),
        System("linear", linear_map, 2, 2, _box((-1, 1), (-1, 1)),
               lambda box: proven_norm(_A[None], entry_ops=0), linear_jacobian,
               "the linear map x -> A x, A = [[1, 2], [-0.5, 1]]", affine_jacobian=True),
        System("norm", norm_function, 3, None, _box((-1, 1), (-1, 1), (-1, 1)),
               lambda box: 1.0, norm_jacobian, "scalar Euclidean norm ||x|| (Lipschitz 1)"),
        System("sine", sine_function, 1, None, _box((0, 2 * math.pi)),
               sine_lipschitz, sine_jacobian, "scalar sin(x)"),
        System("friedman1", friedman1, 5, None, _box(*[(0, 1)] * 5),
               None, friedman1_jacobian, "Friedman #1 regression function, 5 inputs"),
    ]
}
