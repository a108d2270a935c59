"""The integrators of ``simulate``, as solver classes in a registry (:data:`SOLVERS`).

A solver is made from the command's options (:meth:`from_options`, taking the ones it uses),
checks them against the time span, integrates a field, and owns the rule of its *reference*
solve: the second integration whose difference from the first estimates the integration error
(an estimate, not a bound).

* ``rk4`` (fixed step ``dt``): the reference is the same scheme at the coarser step 2 dt (half
  the cost), and the error is extrapolated à la Richardson, ||x - x_coarse|| / (r^4 - 1), at the
  output times on both grids (elsewhere the coarse solution would be interpolated, which adds an
  error of its own);
* ``dopri5`` (adaptive, ``rtol``/``atol``): the reference is finer, a tenth of the tolerances
  (about 1.6x the cost: its global error is not proportional enough to the tolerances for a
  coarse extrapolation), and the difference itself is the estimate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from lipfit.dynamics.integrators import Field, Solution, dopri5, rk4
from lipfit.errors import UsageError

Stop = Callable[[np.ndarray], np.ndarray] | None


@dataclass(frozen=True)
class RK4:
    """Classical Runge-Kutta with a fixed step that divides the time span."""

    dt: float
    blowup: float = 1e6
    name: ClassVar[str] = "rk4"
    reference_rule: ClassVar[str] = ("Richardson extrapolation from the same integration at 2 dt (difference / 15, "
                                     "on the output times of both grids)")
    reports_tolerance: ClassVar[bool] = False

    @classmethod
    def from_options(cls, dt: float, rtol: float, atol: float, h_min: float, blowup: float) -> RK4:
        return cls(dt, blowup)

    @property
    def step(self) -> float | None:
        return self.dt

    def check(self, t_final: float) -> None:
        n_steps = int(round(t_final / self.dt))
        if abs(n_steps * self.dt - t_final) > 1e-9 * t_final:
            raise UsageError(f"--t-final {t_final} is not a multiple of --dt {self.dt}")

    def settings(self) -> dict[str, Any]:
        return {"dt": self.dt}

    def counts(self, name: str, sol: Solution) -> dict[str, Any]:
        return {f"steps_{name}": sol.steps}

    def solve(self, field: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, stop: Stop) -> Solution:
        return rk4(field, x0, t_final, self.dt, t_out, self.blowup, stop)

    def coarse_step(self, t_final: float) -> float:
        """2 dt, or the nearest step above dt that divides t_final."""
        return t_final / math.ceil(round(t_final / self.dt) / 2)

    def comparison(self, t_final: float, t_out: np.ndarray) -> tuple[float, np.ndarray]:
        """(r^4 - 1, the output times on the coarse grid too)."""
        coarse = self.coarse_step(t_final)
        k = t_out / coarse
        on_grid = np.abs(k - np.round(k)) <= 1e-9 * np.maximum(1.0, k)
        return (coarse / self.dt) ** 4 - 1, on_grid

    def reference(self, field: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, stop: Stop) -> Solution:
        """The coarse solve, at the output times on its own grid only (so it interpolates
        nothing); the other rows are NaN."""
        _, on_grid = self.comparison(t_final, t_out)
        sol = rk4(field, x0, t_final, self.coarse_step(t_final), t_out[on_grid], self.blowup, stop)
        x = np.full((t_out.size, *sol.x.shape[1:]), np.nan)
        x[on_grid] = sol.x
        return replace(sol, t=t_out, x=x)


@dataclass(frozen=True)
class Dopri5:
    """Dormand-Prince 5(4), adaptive, with dense output at the requested times."""

    rtol: float
    atol: float
    h_min: float = 1e-10
    blowup: float = 1e6
    name: ClassVar[str] = "dopri5"
    reference_rule: ClassVar[str] = "the same integration at rtol/10 and atol/10"
    reports_tolerance: ClassVar[bool] = True

    @classmethod
    def from_options(cls, dt: float, rtol: float, atol: float, h_min: float, blowup: float) -> Dopri5:
        return cls(rtol, atol, h_min, blowup)

    @property
    def step(self) -> float | None:
        return None

    def check(self, t_final: float) -> None:
        return None

    def settings(self) -> dict[str, Any]:
        return {"rtol": self.rtol, "atol": self.atol}

    def counts(self, name: str, sol: Solution) -> dict[str, Any]:
        return {f"steps_{name}": sol.steps, f"rejected_{name}": sol.rejected}

    def solve(self, field: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, stop: Stop,
              factor: float = 1.0) -> Solution:
        return dopri5(field, x0, t_final, t_out, self.rtol * factor, self.atol * factor, None, self.h_min,
                      self.blowup, stop)

    def comparison(self, t_final: float, t_out: np.ndarray) -> tuple[float, np.ndarray]:
        """(1: the reference is finer, every output time)."""
        return 1.0, np.ones(t_out.size, dtype=bool)

    def reference(self, field: Field, x0: np.ndarray, t_final: float, t_out: np.ndarray, stop: Stop) -> Solution:
        return self.solve(field, x0, t_final, t_out, stop, factor=0.1)


Solver = RK4 | Dopri5

#: name -> solver class (``simulate --method``)
SOLVERS: dict[str, type[RK4] | type[Dopri5]] = {cls.name: cls for cls in (RK4, Dopri5)}
