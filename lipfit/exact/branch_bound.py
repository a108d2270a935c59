"""Certified maximisation over a box by branch and bound.

:func:`maximise` brackets sup_{x in D} phi(x) for a function given by two callables:

* ``values(points)`` — phi at points of D (its largest value found is the bracket's ``lower``);
* ``cell_upper(lo, hi, centres, centre_values)`` — for each cell [lo, hi], a number proven to be
  >= phi everywhere in the cell (for an L-Lipschitz phi, phi(centre) + L * half-diagonal works;
  callers usually have something tighter).

Cells whose upper bound does not exceed the best value found are dropped for good; the others are
split in two along their longest side.  Cells tile D exactly at every stage (a split shares its
midpoint between the two halves, the first grid shares its edges), so the largest live upper bound
is an upper bound of the supremum whenever the search stops: tolerance reached, cell budget or
time limit spent.  Degenerate boxes (a zero width, as a face of a box) are allowed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lipfit.domain import Box


@dataclass(frozen=True)
class Bracket:
    """``lower <= sup <= upper``; ``argmax`` attains ``lower``; ``cells`` evaluated in ``seconds``."""

    lower: float
    upper: float
    argmax: tuple[float, ...]
    cells: int
    seconds: float
    converged: bool = True

    @property
    def relative_gap(self) -> float:
        return (self.upper - self.lower) / abs(self.upper) if self.upper else 0.0


def initial_grid(lo: np.ndarray, hi: np.ndarray, target: int,
                 scale: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """About ``target`` roughly cubical cells tiling [lo, hi] (one cell across a zero width);
    cubical after multiplying coordinate j by ``scale[j]`` when given."""
    w = (hi - lo) if scale is None else (hi - lo) * scale
    wide = w > 0
    m = np.ones(lo.size, dtype=int)
    if wide.any():
        side = (np.prod(w[wide]) / max(target, 1)) ** (1.0 / wide.sum())
        m[wide] = np.maximum(1, np.round(w[wide] / side)).astype(int)
    edges = [np.linspace(lo[d], hi[d], m[d] + 1) for d in range(lo.size)]
    idx = np.stack(np.meshgrid(*[np.arange(v) for v in m], indexing="ij"), -1).reshape(-1, lo.size)
    clo = np.stack([edges[d][idx[:, d]] for d in range(lo.size)], axis=1)
    chi = np.stack([edges[d][idx[:, d] + 1] for d in range(lo.size)], axis=1)
    return clo, chi


def vertices(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The distinct corners of [lo, hi] (fewer than 2^n when a width is zero)."""
    corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(lo.size, -1).T
    return np.unique(corners, axis=0)


def maximise(box: Box | tuple[np.ndarray, np.ndarray], values: Callable[[np.ndarray], np.ndarray],
             cell_upper: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray],
             tolerance: float = 1e-3, absolute: float = 0.0, max_cells: int = 4_000_000,
             time_limit: float | None = None, initial_cells: int = 64,
             stop_above: float | None = None, stop_below: float | None = None,
             scale: np.ndarray | None = None) -> Bracket:
    """Certified bracket of sup phi over the box (see the module docstring).

    ``scale`` (n,) > 0 measures the sides for the choice of the longest (a weighted metric's
    weights, so cells shrink where distances grow fastest); by default the sides themselves.

    Stops when upper - lower <= max(tolerance * |upper|, absolute), when no cell is left to
    split, when a value found exceeds ``stop_above``, when the upper end falls to ``stop_below``
    or under (either question then has its answer), or when the cell budget / time limit is
    spent (``converged`` is False on every stop but the first two)."""
    t0 = time.perf_counter()
    if isinstance(box, Box):
        blo, bhi = box.lo.astype(np.float64), box.hi.astype(np.float64)
    else:
        blo, bhi = (np.asarray(v, dtype=np.float64) for v in box)
    lo, hi = initial_grid(blo, bhi, initial_cells, scale)
    corners = vertices(blo, bhi)
    cv = np.asarray(values(corners), dtype=np.float64)
    k = int(np.argmax(cv))
    best, arg = float(cv[k]), corners[k]
    total, upper, converged = lo.shape[0], np.inf, True
    while lo.shape[0]:
        centre = (lo + hi) / 2
        vc = np.asarray(values(centre), dtype=np.float64)
        j = int(np.argmax(vc))
        if vc[j] > best:
            best, arg = float(vc[j]), centre[j]
        ub = np.asarray(cell_upper(lo, hi, centre, vc), dtype=np.float64)
        upper = float(ub.max())
        live = ub > best
        if upper - best <= max(tolerance * abs(upper), absolute) or not live.any():
            break
        if (stop_above is not None and best > stop_above) or (stop_below is not None and upper <= stop_below):
            converged = False
            break
        if total > max_cells or (time_limit is not None and time.perf_counter() - t0 > time_limit):
            converged = False
            break
        lo, hi = lo[live], hi[live]
        rows = np.arange(lo.shape[0])
        dim = np.argmax(hi - lo if scale is None else (hi - lo) * scale, axis=1)
        mid = (lo[rows, dim] + hi[rows, dim]) / 2
        lo2, hi2 = lo.copy(), hi.copy()
        hi[rows, dim] = mid
        lo2[rows, dim] = mid
        lo, hi = np.vstack([lo, lo2]), np.vstack([hi, hi2])
        total += lo.shape[0]
    upper = max(upper, best)
    return Bracket(best, upper, tuple(float(v) for v in arg), total, time.perf_counter() - t0, converged)
