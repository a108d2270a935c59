"""The norm on the inputs: ||x|| = ||diag(w) x||_p with p in {1, 2, inf} and weights w > 0.

Every Lipschitz number of a model lives in one such norm on its inputs and the Euclidean norm on
its outputs: |f(x) - f(x')|_2 <= L ||x - x'||.  The default, p = 2 with w = 1, is the paper's
Euclidean norm and what files written before lipfit 0.4 mean.

Distances are formed one way everywhere (:meth:`Metric.dist`): the difference first, then the
weights, then the p-norm, so a pair's distance has a small *relative* error (at most gamma_{n+3}
for p = 2, gamma_{n+1} for p = 1, gamma_2 for p = inf) however close the points are.  The box
distances of the exact searches (:meth:`Metric.gap_norm`) use the same formula on per-coordinate
gaps; since rounding is monotone, a computed point distance is never below the computed gap
distance of a box holding the point, which is what lets a search prune without missing a pair.

Converting between norms (:meth:`Metric.from_l2`, :meth:`Metric.to_l2`) uses the exact operator
norms of the identity, and a per-input constant l (|g(x) - g(x')| <= sum_j l_j |x_j - x'_j|) becomes
the least constant it implies in the metric (:meth:`Metric.lipschitz_of_per_input`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.errors import UsageError, unknown_choice

#: the norms offered on the inputs, by their names on the command line and in files
METRICS = ("l2", "l1", "linf")
_P = {"l2": 2.0, "l1": 1.0, "linf": math.inf}


#: up to this many coordinates, sums along the last axis run column by column (see last_axis_sum)
_BY_COLUMNS = 4


def last_axis_sum(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=-1)`` for non-negative ``a``, the same bits: numpy adds fewer than 8 entries
    left to right, and so does the column loop used for at most four coordinates, 2-4x quicker
    than numpy's reduction over a short contiguous axis (tested bit for bit)."""
    n = a.shape[-1]
    if a.ndim < 2 or not 1 <= n <= _BY_COLUMNS:  # one row: numpy's scalar, as before
        return a.sum(axis=-1)
    acc = a[..., 0].copy()
    for k in range(1, n):
        acc += a[..., k]
    return acc


def l2_rows(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)``, the same bits (numpy forms it as the root of the sum of
    squares along the axis), by :func:`last_axis_sum`."""
    v = np.asarray(v, dtype=np.float64)
    return np.sqrt(last_axis_sum(v * v))


def last_axis_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=-1, initial=0.0)`` for non-negative ``a`` (a maximum is exact in any order),
    column by column for at most four coordinates."""
    n = a.shape[-1]
    if a.ndim < 2 or not 1 <= n <= _BY_COLUMNS:
        return a.max(axis=-1, initial=0.0)
    acc = np.maximum(a[..., 0], 0.0)
    for k in range(1, n):
        np.maximum(acc, a[..., k], out=acc)
    return acc


@dataclass(frozen=True)
class Metric:
    """||x|| = ||diag(w) x||_p; ``weights`` None means w = 1 (the plain p-norm)."""

    name: str = "l2"
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.name not in METRICS:
            raise unknown_choice("metric", self.name, METRICS)
        if self.weights is not None:
            w = np.asarray(self.weights, dtype=np.float64)
            if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or not np.all(w > 0):
                raise UsageError(f"input weights must be finite numbers > 0, got {list(self.weights)}")
            if np.all(w == 1.0):
                object.__setattr__(self, "weights", None)

    # --- what it is ---------------------------------------------------------------------------
    @property
    def p(self) -> float:
        """The exponent: 1, 2 or inf."""
        return _P[self.name]

    @property
    def euclidean(self) -> bool:
        """True for the unweighted Euclidean norm (the paper's, and lipfit's default)."""
        return self.name == "l2" and self.weights is None

    @property
    def hilbert(self) -> bool:
        """True for a (weighted) Euclidean norm, where Kirszbraun's theorem holds."""
        return self.name == "l2"

    def w(self, n: int) -> np.ndarray:
        """The weights as an (n,) array (ones when unweighted)."""
        if self.weights is None:
            return np.ones(n)
        if len(self.weights) != n:
            raise UsageError(f"--input-weights: {len(self.weights)} weights for {n} inputs (one per input)")
        return np.asarray(self.weights, dtype=np.float64)

    def check_inputs(self, n: int) -> None:
        """Refuse weights whose count is not the number of inputs."""
        self.w(n)

    @property
    def label(self) -> str:
        """A short human label, e.g. ``l2`` or ``weighted l1``."""
        return self.name if self.weights is None else f"weighted {self.name}"

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "weights": None if self.weights is None else list(self.weights),
                "label": self.label}

    # --- distances ----------------------------------------------------------------------------
    def reduce(self, v: np.ndarray) -> np.ndarray:
        """The p-norm along the last axis of already weighted, non-negative or signed entries."""
        if self.name == "l2":
            return np.sqrt(np.einsum("...k,...k->...", v, v))
        a = np.abs(v)
        return last_axis_sum(a) if self.name == "l1" else last_axis_max(a)

    def norm(self, v: np.ndarray) -> np.ndarray:
        """||diag(w) v||_p along the last axis."""
        v = np.asarray(v, dtype=np.float64)
        return self.reduce(v if self.weights is None else v * self.w(v.shape[-1]))

    def dist(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """||a - b|| along the last axis (broadcasting), difference first."""
        return self.norm(np.subtract(a, b))

    gap_norm = norm
    """The distance of a point to a box from its per-coordinate gaps (>= 0): the same formula."""

    def norm_sqsum(self, v: np.ndarray) -> np.ndarray:
        """:meth:`norm`, but the plain Euclidean norm as sqrt(sum v^2) along the last axis (numpy's
        norm): the formula lipfit's bounds and tolerant fits used before metrics, kept so their
        Euclidean results stay bit for bit."""
        v = np.asarray(v, dtype=np.float64)
        return l2_rows(v) if self.euclidean else self.norm(v)

    def dist_sqsum(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """:meth:`norm_sqsum` of a - b."""
        return self.norm_sqsum(np.subtract(a, b))

    def operations(self, n: int) -> int:
        """Rounded float64 operations in one :meth:`dist` of n coordinates (a bound)."""
        return {"l2": n + 3, "l1": n + 1, "linf": 2}[self.name]

    def scaled(self, x: np.ndarray) -> np.ndarray:
        """diag(w) x: coordinates in which the metric is the plain p-norm (for a kd-tree's
        candidate search; exact values always come from :meth:`dist`)."""
        x = np.asarray(x, dtype=np.float64)
        return x if self.weights is None else x * self.w(x.shape[-1])

    @property
    def kdtree_p(self) -> float:
        """The Minkowski p of scipy's kd-tree queries in :meth:`scaled` coordinates."""
        return self.p

    # --- conversions between norms ------------------------------------------------------------
    def from_l2(self, n: int) -> float:
        """||I||_{l2 -> metric} = max ||diag(w) v||_p over ||v||_2 = 1, rounded up."""
        w = self.w(n)
        value = float(np.sqrt((w * w).sum())) if self.name == "l1" else float(w.max())
        return float(np.nextafter(value * (1 + 2 * n * 2.0**-53), np.inf))

    def to_l2(self, n: int) -> float:
        """||I||_{metric -> l2} = max ||v||_2 over ||diag(w) v||_p = 1, rounded up."""
        inv = 1.0 / self.w(n)
        value = float(np.sqrt((inv * inv).sum())) if self.name == "linf" else float(inv.max())
        return float(np.nextafter(value * (1 + 2 * n * 2.0**-53), np.inf))

    def plain_to_l2(self, n: int) -> float:
        """c with ||v||_2 <= c ||v||_p for all v in R^n (the weights aside): 1 for p = 1 and 2,
        sqrt(n) for p = inf (rounded up).  A map that is B-Lipschitz from the Euclidean norm of
        diag(w) x is c B-Lipschitz in this metric."""
        return 1.0 if self.name != "linf" else float(np.nextafter(math.sqrt(n) * (1 + 2.0**-52), np.inf))

    def state_factors(self, n: int) -> tuple[float, float]:
        """(a, b) = (||I||_{2 -> M}, ||I||_{M -> 2}) for a state in R^n, (1, 1) in the plain
        Euclidean norm: a Groenwall argument run in this metric for a field whose constant is from
        it to l2 has rate a l_f, and its bound converts back to l2 by b."""
        return (1.0, 1.0) if self.euclidean else (self.from_l2(n), self.to_l2(n))

    def lipschitz_of_per_input(self, l: Any) -> float:
        """The least L with sum_j l_j |x_j - x'_j| <= L ||x - x'|| for all x, x' (rounded up):
        max_j l_j / w_j in weighted l1, (sum_j (l_j / w_j)^2)^(1/2) in weighted l2 and
        sum_j l_j / w_j in weighted l-inf (the dual norm of l / w)."""
        lv = np.asarray(l, dtype=np.float64).ravel()
        n = lv.size
        r = lv / self.w(n)
        value = {"l1": float(r.max()), "l2": float(np.sqrt((r * r).sum())), "linf": float(r.sum())}[self.name]
        return float(np.nextafter(value * (1 + (n + 3) * 2.0**-53), np.inf))

    def operator_norms_lower(self, jac: np.ndarray) -> np.ndarray:
        """Per (K, m, n) Jacobian, a value at most its operator norm from this metric to l2 (for
        empirical lower bounds): exact for l2 and l1; for l-inf the larger of the spectral norm
        and ||A s||_2 with s the signs of A's top right singular vector (A = J diag(w)^-1)."""
        j = np.asarray(jac, dtype=np.float64) / self.w(jac.shape[-1])
        if self.name == "l2":
            return np.linalg.norm(j, ord=2, axis=(-2, -1))
        if self.name == "l1":
            return np.sqrt((j * j).sum(axis=-2)).max(axis=-1)
        _, sv, vt = np.linalg.svd(j)
        s = np.where(vt[..., 0, :] >= 0, 1.0, -1.0)
        return np.maximum(sv[..., 0], np.linalg.norm(np.einsum("...mn,...n->...m", j, s), axis=-1))

    def norm_gradient(self, v: np.ndarray) -> np.ndarray:
        """A (sub)gradient of ||v|| along the last axis (rows of v nonzero)."""
        w = self.w(v.shape[-1])
        if self.name == "l2":
            wv = w * w * v
            return wv / np.maximum(self.norm(v), 1e-300)[..., None]
        if self.name == "l1":
            return w * np.sign(v)
        k = np.argmax(np.abs(v) * w, axis=-1)
        g = np.zeros_like(v)
        np.put_along_axis(g, k[..., None], (w[k] * np.sign(np.take_along_axis(v, k[..., None], -1)[..., 0]))[..., None], -1)
        return g

    def operator_norms(self, jac: np.ndarray) -> np.ndarray:
        """Per (K, m, n) Jacobian, an upper bound on its operator norm from this metric to l2
        (exact for l2 and l1; for l-inf the bound (sum_i ||row_i / w||_1^2)^(1/2), also at most
        sqrt(n) times the l2 norm, whichever is smaller)."""
        j = np.asarray(jac, dtype=np.float64) / self.w(jac.shape[-1])
        if self.name == "l2":
            return np.linalg.norm(j, ord=2, axis=(-2, -1))
        if self.name == "l1":
            return np.sqrt((j * j).sum(axis=-2)).max(axis=-1)
        rows = np.sqrt((np.abs(j).sum(axis=-1) ** 2).sum(axis=-1))
        return np.minimum(rows, math.sqrt(j.shape[-1]) * np.linalg.norm(j, ord=2, axis=(-2, -1)))


EUCLIDEAN = Metric()


def parse_metric(name: Any) -> str:
    """``--metric``: one of :data:`METRICS` (None means l2)."""
    if name is None:
        return "l2"
    name = str(name).lower()
    if name not in METRICS:
        raise unknown_choice("metric", name, METRICS)
    return name


#: the keywords of ``--input-weights`` besides a list of numbers
WEIGHT_KEYWORDS = ("none", "std", "auto")


def parse_input_weights(value: Any) -> str | tuple[float, ...]:
    """``--input-weights``: ``none``, ``std``, ``auto`` or W1,...,Wn (numbers > 0)."""
    if value is None:
        return "none"
    if isinstance(value, str):
        text = value.strip().lower()
        if text in WEIGHT_KEYWORDS:
            return text
        parts = text.split(",")
    else:
        parts = list(np.ravel(value))
    try:
        w = tuple(float(v) for v in parts)
    except (TypeError, ValueError):
        raise UsageError(f"--input-weights must be none, std, auto or numbers W1,...,Wn > 0, got '{value}'") from None
    if not w or not all(math.isfinite(v) and v > 0 for v in w):
        raise UsageError(f"--input-weights must be none, std, auto or numbers W1,...,Wn > 0, got '{value}'")
    return w


def std_weights(x: np.ndarray) -> tuple[float, ...]:
    """w_j = 1 / sigma_j of the inputs (a constant input gets weight 1)."""
    s = np.asarray(x, dtype=np.float64).std(axis=0)
    return tuple(float(1.0 / v) if v > 0 else 1.0 for v in s)


def parse_lg_vector(value: Any) -> tuple[float, ...] | None:
    """A per-input ``--lg`` l_1,...,l_n (two or more numbers >= 0), or None when ``value`` is not a list."""
    if isinstance(value, str) and "," in value:
        parts: list[Any] = value.split(",")
    elif isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) == 1 and len(value) > 1:
        parts = list(value)
    else:
        return None
    try:
        lv = tuple(float(v) for v in parts)
    except (TypeError, ValueError):
        raise UsageError(f"--lg must be a number >= 0, 'estimate' or per-input constants l1,...,ln >= 0, "
                         f"got '{value}'") from None
    if not all(math.isfinite(v) and v >= 0 for v in lv):
        raise UsageError(f"--lg per-input constants must be finite numbers >= 0, got '{value}'")
    return lv
