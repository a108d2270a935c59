"""The :class:`System` type and :func:`evaluate`. A System is a named generator g: R^n -> R^m
with what is known about it; :func:`evaluate` calls one and checks its output.  The registry that looks systems up by
name is :mod:`lipfit.systems.registry`; the built-in ones are in :mod:`lipfit.systems.library`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lipfit.domain import Box
from lipfit.errors import LipfitError

Array = np.ndarray


@dataclass(frozen=True)
class System:
    """A named generator with what is known about it.

    ``lipschitz(box)`` returns a proven upper bound on the Euclidean Lipschitz constant of
    ``func`` on ``box``, equal to the exact constant up to the rounding charged in computing it,
    where a closed form is known (None otherwise); ``jacobian`` maps (N, n) -> (N, m, n).
    """

    name: str
    func: Callable[[Array], Array]
    n_in: int | None = None
    n_out: int | None = None
    domain: Box | None = None
    lipschitz: Callable[[Box], float | None] | None = None
    jacobian: Callable[[Array], Array] | None = None
    description: str = ""
    affine_jacobian: bool = False
    """True when the Jacobian is affine in x (vertex checks on a box are then exact)."""

    def __call__(self, x: Array) -> Array:
        return evaluate(self, x)

    def known_lipschitz(self, box: Box) -> float | None:
        return None if self.lipschitz is None else self.lipschitz(box)


def evaluate(system: System, x: Array) -> Array:
    """Evaluate ``system`` on (N, n) inputs and return a finite (N, m) float64 array."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if system.n_in is not None and x.shape[1] != system.n_in:
        raise LipfitError(
            f"generator '{system.name}' takes {system.n_in} inputs, the domain has {x.shape[1]}"
        )
    try:
        y = np.asarray(system.func(x), dtype=np.float64)
    except LipfitError:
        raise
    except Exception as exc:  # a user's function failed: report it as data, not a crash
        raise LipfitError(f"generator '{system.name}' failed: {type(exc).__name__}: {exc}") from exc
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != x.shape[0]:
        raise LipfitError(
            f"generator '{system.name}' returned shape {y.shape} for {x.shape[0]} points; "
            "expected (N, m) or (N,)"
        )
    if not np.all(np.isfinite(y)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(y), axis=1))[0])
        raise LipfitError(f"generator '{system.name}' returned a non-finite value at row {bad}")
    return y
