"""Does a vector field keep its trajectories in the box D?  A certified face test.

For a Lipschitz field v on a box D = prod [lo_d, hi_d], every trajectory that starts in D stays in
D for all t >= 0 exactly when v points into D or along it on the boundary (Nagumo 1942): on the
face x_d = hi_d, v_d <= 0, and on x_d = lo_d, v_d >= 0.  :func:`box_invariance` decides it:

* **proven**: on each face, branch and bound (:mod:`lipfit.exact.branch_bound`) proves
  sup s * v_d <= 0 (s = +1 on upper faces, -1 on lower), with cell bounds
  s * v_d(c) + L * half-diagonal for an L proven for v (|v_d(a) - v_d(b)| <= ||v(a) - v(b)||);
* **violated**: a boundary point where v points strictly out of D (beyond the evaluation's rounding
  margin): the trajectory through it leaves D at once, so bounds that need D invariant fail there;
* **unknown**: neither within the cell budget (a field tangent to a face, or no proven L).

For a field whose Jacobian is affine in x (each v_d is then a quadratic with constant Hessian
H_d, read off the Jacobian exactly), the cell bound is also the exact Taylor bound
v_d(c) + |grad v_d(c)| . half-widths + ||H_d|| rho^2 / 2, which proves faces the field is tangent to
(the paper's system: v_1 = -x1 + x3 vanishes on the edge x1 = x3 = 2).  A component whose
Jacobian row is constant is affine, so its maximum over a face is its largest value at the face's
vertices; when the field's code also runs on exact rationals (``fractions.Fraction``: a polynomial
written with + - * and **), those values are exact and a face the field is tangent to is proven
with no rounding margin at all.

Evaluations of v are taken to carry a relative error of at most :data:`FIELD_ROUNDING` of the
field's scale on the box (a closed-form field of a few dozen operations, or a network); the
margins add it on both sides, so "proven" and "violated" are never decided by rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np

from lipfit.domain import Box
from lipfit.exact.branch_bound import maximise, vertices
from lipfit.exact.rigor import UNIT_ROUNDOFF, gamma, spectral_norm_upper

#: relative error of one evaluation of a field, as a fraction of its largest value on the box
FIELD_ROUNDING = 1024 * UNIT_ROUNDOFF


def _hessian_norms(jacobian, box: Box) -> np.ndarray:
    """||H_d||_2 (rounded up) for each output d of a field with an affine Jacobian on the box."""
    base = box.lo.astype(float)
    pts = np.vstack([base, base + np.diag(box.widths.astype(float))])
    j = np.asarray(jacobian(pts), dtype=np.float64)
    h = (j[1:] - j[:1]) / box.widths.astype(float)[:, None, None]  # h[k, d, :] = d/dx_k J[d, :]
    return np.array([spectral_norm_upper(h[:, d, :]) * (1 + 1e-6) for d in range(j.shape[1])])


def _affine_components(jacobian, box: Box) -> np.ndarray:
    """Outputs d whose Jacobian row is the same at every vertex and the centre (then constant on
    the box, for an affine Jacobian): v_d is affine."""
    pts = np.vstack([box.vertices(), box.lo + 0.5 * box.widths])
    j = np.asarray(jacobian(pts), dtype=np.float64)
    return np.all(j == j[:1], axis=(0, 2))


def _exact_values(field, points: np.ndarray, d: int) -> list[Fraction] | None:
    """v_d at ``points`` in exact rational arithmetic, or None if the field's code cannot do it."""
    rational = np.array([[Fraction(float(v)) for v in row] for row in points], dtype=object)
    try:
        out = np.asarray(field(rational), dtype=object)
    except Exception:  # numpy functions (sin, exp) refuse objects: no exact path
        return None
    col = out[:, d] if out.ndim == 2 else out
    if not all(isinstance(v, (Fraction, int)) for v in col):
        return None
    return [Fraction(v) for v in col]


def box_invariance(field: Callable[[np.ndarray], np.ndarray], box: Box, lipschitz: float | None,
                   max_cells: int = 20_000, jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
                   rational_field: Callable[[np.ndarray], np.ndarray] | None = None) -> dict[str, Any]:
    """{"status": "proven"|"violated"|"unknown", "face": ..., "point": ..., "outward": ...}.

    ``jacobian``, when given, must be affine in x on the box (it enables the Taylor bound and
    the vertex test of affine components); ``rational_field`` is the field's raw code, tried on
    exact rationals for those components."""
    probe = np.vstack([box.vertices(), box.lo + 0.5 * box.widths])
    scale = float(np.abs(np.asarray(field(probe))).max(initial=0.0))
    if lipschitz is not None:
        scale += float(lipschitz) * float(np.linalg.norm(box.widths))
    slack = FIELD_ROUNDING * max(scale, np.finfo(float).tiny)
    hess = _hessian_norms(jacobian, box) if jacobian is not None else None
    affine = _affine_components(jacobian, box) if jacobian is not None else np.zeros(box.dim, bool)
    unknown: dict[str, Any] | None = None
    for d in range(box.dim):
        for side, sign in ((box.hi[d], 1.0), (box.lo[d], -1.0)):
            lo, hi = box.lo.astype(float).copy(), box.hi.astype(float).copy()
            lo[d] = hi[d] = side
            face = f"x{d + 1} = {side:g}"
            if affine[d]:
                corners = vertices(lo, hi)
                exact = _exact_values(rational_field, corners, d) if rational_field else None
                if exact is not None:
                    k = int(np.argmax([sign * v for v in exact]))
                    if sign * exact[k] > 0:
                        return {"status": "violated", "face": face, "point": corners[k].tolist(),
                                "outward": float(sign * exact[k])}
                    continue  # proven exactly: an affine v_d is largest at a vertex

            def values(p, d=d, sign=sign):
                return sign * np.asarray(field(p), dtype=np.float64)[:, d]

            def cell_upper(clo, chi, c, vc, d=d, sign=sign):
                rho = np.linalg.norm(chi - clo, axis=1) / 2 * (1 + gamma(box.dim + 4))
                ub = np.full(vc.shape, np.inf) if lipschitz is None else vc + float(lipschitz) * rho
                if hess is not None:
                    grad = sign * np.asarray(jacobian(c), dtype=np.float64)[:, d, :]
                    taylor = vc + (np.abs(grad) * (chi - clo) / 2).sum(axis=1) * (1 + gamma(box.dim + 2)) \
                        + hess[d] * rho**2 / 2 * (1 + gamma(4))
                    ub = np.minimum(ub, taylor + slack * (1 + np.abs(grad).sum(axis=1)))
                return ub + slack

            br = maximise((lo, hi), values, cell_upper, tolerance=0.0, max_cells=max_cells,
                          stop_above=slack, stop_below=0.0, initial_cells=256)
            if br.lower > slack:
                return {"status": "violated", "face": face, "point": list(br.argmax),
                        "outward": br.lower}
            if br.upper > 0 and unknown is None:
                unknown = {"status": "unknown", "face": face, "point": list(br.argmax),
                           "outward": br.lower,
                           "reason": "no proven Lipschitz constant" if lipschitz is None
                           else f"not decided within {max_cells} cells (the field may be tangent to the face)"}
    return unknown or {"status": "proven", "face": None, "point": None, "outward": None}
