"""Learned versus true dynamics from the same initial conditions. The learned (dx/dt = f(x))
and the true (dx/dt = g(x)) fields are integrated, with the error over time and which
trajectories leave the domain D.

The fit's guarantees hold on D only, so each trajectory's first exit time from D is recorded
and error curves are reported for all trajectories and censored to those still inside D
(``mse_inside``).  With ``stop_at_boundary`` the learned trajectories stop where they leave D.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.data.sampling import MAX_BYTES, check_size
from lipfit.domain import Box
from lipfit.dynamics.integrators import Solution
from lipfit.dynamics.solvers import SOLVERS, Solver
from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.fitting.backend import load_predictor
from lipfit.systems.registry import evaluate, resolve_generator


@dataclass
class Simulation:
    t: np.ndarray
    x0: np.ndarray
    model: np.ndarray        # (T, B, n)
    truth: np.ndarray        # (T, B, n)
    exit_time: np.ndarray    # (B,) first time the learned trajectory is outside D (inf: never)
    truth_exit_time: np.ndarray
    stopped: np.ndarray      # (B,) learned trajectory stopped (blow-up / boundary) at, inf: never
    reason: np.ndarray
    method: str
    dt: float | None
    n_evals: int
    integration: dict[str, Any] | None = None  # settings, steps and the error estimate (see simulate)

    def errors(self) -> dict[str, np.ndarray]:
        """Per output time: mean and max over trajectories of ||x_f - x_g||^2 and ||x_f - x_g||,
        over all (finite) trajectories and over those inside D up to that time."""
        err = np.linalg.norm(self.model - self.truth, axis=2)          # (T, B)
        inside = self.t[:, None] < self.exit_time[None, :]
        out = {}
        for name, mask in (("", np.isfinite(err)), ("_inside", np.isfinite(err) & inside)):
            sq = np.where(mask, err**2, np.nan)
            with np.errstate(invalid="ignore"), _quiet():
                out["mse" + name] = np.nanmean(sq, axis=1)
                out["max" + name] = np.nanmax(np.where(mask, err, np.nan), axis=1)
            out["count" + name] = mask.sum(axis=1)
        return out

    @property
    def left_domain(self) -> int:
        return int(np.isfinite(self.exit_time).sum())

    def summary(self) -> dict[str, Any]:
        e = self.errors()
        clean = lambda a: [None if not np.isfinite(v) else float(v) for v in a]  # noqa: E731
        return {
            "n": int(self.x0.shape[0]),
            "t": [float(v) for v in self.t],
            "mse": clean(e["mse"]),
            "max": clean(e["max"]),
            "left_domain": self.left_domain,
            "mse_inside": clean(e["mse_inside"]),
            "max_inside": clean(e["max_inside"]),
            "blown_up": int((self.reason == "blow-up").sum()),
            "exit_times": [None if not np.isfinite(v) else float(v) for v in self.exit_time],
            "method": self.method,
            "dt": self.dt,
            "integration": self.integration,
        }


class _quiet:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *a):
        self._w.__exit__(*a)


def _exit_times(sol: Solution, box: Box) -> np.ndarray:
    outside = ~np.all((sol.x >= box.lo) & (sol.x <= box.hi), axis=2) & np.all(np.isfinite(sol.x), axis=2)
    times = np.full(sol.x.shape[1], np.inf)
    hit = outside.any(axis=0)
    times[hit] = sol.t[np.argmax(outside[:, hit], axis=0)]
    # a trajectory stopped at the boundary (or blown up) counts as having left at that time
    left = np.isin(sol.reason, ["stop", "blow-up"])
    times[left] = np.minimum(times[left], sol.stopped_at[left])
    return times


def simulate(model_field, true_field, x0: np.ndarray, box: Box, t_final: float, dt: float = 0.01,
             method: str = "rk4", n_out: int | None = None, rtol: float = 1e-6, atol: float = 1e-8,
             h_min: float = 1e-10, stop_at_boundary: bool = False, blowup: float = 1e6,
             error_estimate: bool = True) -> Simulation:
    """Integrate both fields from ``x0`` (B, n); outputs on a common grid of ``n_out + 1`` times
    (default: every step of ``dt`` up to 1001 points).

    Each field is integrated a second time for comparison (rk4 at ``2 dt``, its error then
    estimated by Richardson extrapolation; dopri5 at a tenth of ``rtol`` and ``atol``), and
    ``integration`` reports the largest estimated error on the grid (``error_estimate``: an
    estimate of the integration error, not a bound) and for dopri5 the largest componentwise
    ratio of that estimate to ``atol + rtol |x|`` (``tolerance_ratio``; ``tolerance_met`` when it
    is at most 1).  The comparison costs about 0.5x (rk4) or 1.6x (dopri5) the main solve;
    ``error_estimate=False`` skips it (``integration`` then has the steps only)."""
    if method not in SOLVERS:
        raise unknown_choice("integration method", method, SOLVERS)
    if not (t_final > 0 and dt > 0):
        raise UsageError("--t-final and --dt must be > 0")
    if not (rtol > 0 and atol >= 0 and h_min > 0):
        raise UsageError(f"--rtol must be > 0 and --atol >= 0, got {rtol} and {atol}")
    solver = SOLVERS[method].from_options(dt, rtol, atol, h_min, blowup)
    solver.check(t_final)
    n_steps = int(round(t_final / dt))
    if n_out is None:
        n_out = min(n_steps, 1000)
    stride = max(1, n_steps // n_out)
    t_out = dt * np.arange(0, n_steps + 1, stride)
    if abs(t_out[-1] - t_final) > 1e-12:
        t_out = np.append(t_out, t_final)
    need = 2 * t_out.size * x0.shape[0] * x0.shape[1] * 8
    if need > MAX_BYTES:
        raise LipfitError(f"{x0.shape[0]:,} trajectories at {t_out.size:,} output times would need about "
                          f"{need / 2**30:.1f} GiB; the limit is {MAX_BYTES / 2**30:.0f} GiB (use fewer --n or a larger --dt)")
    stop = (lambda x: ~box.contains(x)) if stop_at_boundary else None
    runs = {}
    for name, field, stopper in (("learned", model_field, stop), ("true", true_field, None)):
        main = solver.solve(field, x0, t_final, t_out, stopper)
        ref = solver.reference(field, x0, t_final, t_out, stopper) if error_estimate else None
        runs[name] = (main, ref)
    learned, truth = runs["learned"][0], runs["true"][0]
    if (truth.reason == "blow-up").any():
        raise LipfitError("the true system blew up from some initial conditions; check the generator")
    integration = _integration_report(solver, rtol, atol, t_final, runs)
    return Simulation(t_out, x0, learned.x, truth.x, _exit_times(learned, box), _exit_times(truth, box),
                      learned.stopped_at, learned.reason, method, solver.step, learned.n_evals, integration)


def _difference(main: Solution, ref: Solution, rtol: float, atol: float, factor: float,
                times: np.ndarray) -> tuple[float, float]:
    """Largest estimated error ||x - x_ref|| / factor over the output ``times`` and trajectories
    finite in both, and the largest componentwise ratio of that estimate to atol + rtol |x|."""
    d = (main.x[times] - ref.x[times]) / factor
    both = np.all(np.isfinite(d), axis=2)
    if not both.any():
        return float("nan"), float("nan")
    d, r = d[both], main.x[times][both]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(d) / (atol + rtol * np.abs(r))
    return float(np.linalg.norm(d, axis=1).max()), float(np.nanmax(ratio))


def _integration_report(solver: Solver, rtol: float, atol: float, t_final: float,
                        runs: dict[str, tuple[Solution, Solution | None]]) -> dict[str, Any]:
    """What the integration asked for and what it reached.  ``error_estimate`` is an estimate,
    not a bound: the largest difference on the output grid from the solver's reference solve."""
    rep: dict[str, Any] = {"method": solver.name, **solver.settings()}
    for name, (main, _) in runs.items():
        rep.update(solver.counts(name, main))
    if any(ref is None for _, ref in runs.values()):
        return rep
    rep["reference"] = solver.reference_rule
    errors, ratios = [], []
    for name, (main, ref) in runs.items():
        assert ref is not None
        err, ratio = _difference(main, ref, rtol, atol, *solver.comparison(t_final, main.t))
        rep[f"error_estimate_{name}"] = err if np.isfinite(err) else None
        errors.append(err)
        ratios.append(ratio)
    finite = [e for e in errors if np.isfinite(e)]
    rep["error_estimate"] = max(finite) if finite else None  # None: no trajectory finite in both solves
    if solver.reports_tolerance:  # an infinite ratio (atol = 0 at a zero component) is reported as None, not met
        known = [r for r in ratios if not np.isnan(r)]
        worst_ratio = max(known) if known else float("nan")
        rep["tolerance_ratio"] = worst_ratio if np.isfinite(worst_ratio) else None
        rep["tolerance_met"] = bool(np.isfinite(worst_ratio) and worst_ratio <= 1.0)
    return rep


def true_system(name: str | None, dataset_generator: str | None):
    """The generator named on the command line (may import user code) or the one recorded in
    the model's dataset (registered names only)."""

    if name is not None:
        system = resolve_generator(name, allow_import=True)
    elif dataset_generator:
        system = resolve_generator(dataset_generator, allow_import=False)
    else:
        raise UsageError("the model's dataset records no generator; give --generator NAME")
    return system, (lambda x: evaluate(system, x))


def initial_conditions(box: Box, initial: np.ndarray | None, n: int | None, seed: int) -> np.ndarray:
    if initial is not None:
        if n is not None:
            initial = initial[:n]
        if initial.shape[1] != box.dim:
            raise LipfitError(f"initial conditions have {initial.shape[1]} coordinates, the model {box.dim}")
        return np.array(initial, dtype=np.float64)
    if n is None or n < 1:
        raise UsageError("give --initial TEST.h5 or --n N (>= 1)")
    check_size(n, box.dim, 0)
    rng = np.random.default_rng(seed)
    return box.lo + rng.random((n, box.dim)) * box.widths


def simulate_model(rec, generator: str | None = None, initial: np.ndarray | None = None, n: int | None = None,
                   seed: int = 0, t_final: float = 10.0, dt: float = 0.01, method: str = "rk4",
                   rtol: float = 1e-6, atol: float = 1e-8, stop_at_boundary: bool = False,
                   error_estimate: bool = True):
    """The `simulate` command as a function: the learned and the true field of a model record
    integrated from the same initial conditions (``initial`` rows, the first ``n`` of them, or
    ``n`` uniform in D).  Returns (the simulation, the true system)."""

    if rec.dataset.n_in != rec.dataset.n_out:
        raise LipfitError(f"simulate needs a vector field (n inputs = n outputs); the model is "
                          f"{rec.dataset.n_in} -> {rec.dataset.n_out}")
    pred = load_predictor(rec)
    system, g = true_system(generator, rec.dataset.generator)
    x0 = initial_conditions(rec.dataset.box, initial, n, seed)
    sim = simulate(pred.field(), g, x0, rec.dataset.box, t_final, dt, method, rtol=rtol, atol=atol,
                   stop_at_boundary=stop_at_boundary, error_estimate=error_estimate)
    return sim, system
