"""`simulate MODEL --against FILE`: the learned field run from each measured trajectory's first
state over its time span, compared with the measurements, beside a certified bound.

For a measured trajectory (sensor noise delta: ||x~_k - x(t_k)|| <= delta) and the learned
trajectory x_f from x~_0, with Delta a certified bound on sup_D ||f - g|| and l_f the model's
global certificate, e = x_f - x obeys ||e'|| <= l_f ||e|| + Delta while the true x stays in D, and
||e(0)|| <= delta, so by Groenwall

    ||x_f(t_k) - x~_k|| <= delta e^{l_f tau} + Delta (e^{l_f tau} - 1) / l_f + delta,   tau = t_k - t_0.

That the true trajectory stays in D between the samples is proven with l_g on D only (it is not
known outside), by induction along the path: if x is in D up to t_k, then x(t_k) is in D, where
the training data bound the speed, ||g(x(t_k))|| <= min_i (||y_i|| + eps_i + l_g ||x(t_k) - x_i||)
<= v_k; while x stays in D, Groenwall keeps it within delta + v_k (e^{l_g h} - 1) / l_g of x~_k on
[t_k, t_{k+1}], and when that ball lies in D the path cannot leave before t_{k+1}.

The bound is for the exact learned trajectory.  The learned trajectory is integrated numerically
(rk4 or dopri5), whose error is not bounded: ``errors`` and ``bound_holds`` compare the numerical
solution with the measurements, so they are an estimate (``comparison``), with the integration
error estimated by a second solve (``integration_error_estimate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.bounds.assumptions import Assumption, labelled, union
from lipfit.bounds.stage import certified_sup_bound, euclidean_constant
from lipfit.data.trajectories import Measured
from lipfit.domain import Box
from lipfit.dynamics.solvers import SOLVERS
from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.exact.cones import ConeEnvelope
from lipfit.exact.rigor import inflate_array
from lipfit.fitting.backend import load_predictor


@dataclass(frozen=True)
class Comparison:
    """Learned versus measured, per trajectory (relative times from its first sample)."""

    ids: list[str]
    t: list[np.ndarray]
    measured: list[np.ndarray]
    learned: list[np.ndarray]
    bound: list[np.ndarray] | None
    delta: float | None
    labels: dict[str, Any]
    delta_fit: float | None
    l_f: float | None
    state_names: tuple[str, ...]
    integration: float | None = None
    """Estimated integration error of the learned trajectories (a second solve at dt/2, tolerances/10)."""

    def errors(self) -> list[np.ndarray]:
        """||x_f(t_k) - x~_k|| per trajectory (NaN after a learned trajectory blew up)."""
        return [np.linalg.norm(f - m, axis=1) for f, m in zip(self.learned, self.measured)]

    def rows(self, errors: list[np.ndarray] | None = None) -> list[dict[str, Any]]:
        """One record a trajectory: span, errors and, where certified, the bound and whether it
        held (``errors``: :meth:`errors`, if the caller has them)."""
        out = []
        for j, err in enumerate(self.errors() if errors is None else errors):
            finite = np.isfinite(err)
            row: dict[str, Any] = {
                "id": self.ids[j], "n": int(err.size), "t_span": float(self.t[j][-1]),
                "rmse": float(np.sqrt(np.mean(err[finite] ** 2))) if finite.any() else None,
                "max_error": float(err[finite].max()) if finite.any() else None,
                "final_error": float(err[-1]) if finite[-1] else None,
                "blew_up": bool(not finite.all()),
            }
            if self.bound is not None:
                b = self.bound[j]
                row["bound_final"] = float(b[-1]) if np.isfinite(b[-1]) else None
                row["bound_holds"] = bool(np.all(err[finite] <= b[finite]))
            out.append(row)
        return out

    def summary(self) -> dict[str, Any]:
        errors = self.errors()
        every = np.concatenate(errors)
        ok = np.isfinite(every)
        return {
            "n_trajectories": len(self.ids), "n_measurements": int(every.size),
            "mse": float(np.mean(every[ok] ** 2)) if ok.any() else None,
            "max_error": float(every[ok].max()) if ok.any() else None,
            "noise": self.delta, "sup_error_bound": self.delta_fit, "l_f": self.l_f,
            "bound": labelled_bound(self.labels),
            "comparison": COMPARISON,
            "integration_error_estimate": self.integration,
            "trajectories": self.rows(errors),
            "curves": [{"id": i, "t": t.tolist(), "error": [None if not np.isfinite(v) else float(v) for v in e],
                        "bound": None if self.bound is None else [None if not np.isfinite(v) else float(v)
                                                                  for v in self.bound[j]]}
                       for j, (i, t, e) in enumerate(zip(self.ids, self.t, errors))],
        }


FORMULA = "delta e^{l_f tau} + Delta (e^{l_f tau} - 1) / l_f + delta"
#: what the errors and ``bound_holds`` are: the bound is certified for the exact learned trajectory,
#: the comparison uses a numerical one
COMPARISON = ("estimate: errors and bound_holds compare the numerically integrated learned trajectory (its "
              "integration error is estimated, not bounded) with the measurements; the bound itself is for the "
              "exact learned trajectory")


def labelled_bound(labels: dict[str, Any]) -> dict[str, Any]:
    return {"formula": FORMULA, **labels}


def integrate_from_first_states(predict, measured: Measured, method: str = "rk4", dt: float = 0.01,
                                rtol: float = 1e-6, atol: float = 1e-8, batch: int = 64) -> list[np.ndarray]:
    """The learned trajectories from each trajectory's first state at its measurement times.
    Trajectories are integrated ``batch`` at a time, longest spans first, on the union of their
    relative times (rk4: the step that divides the batch's span, at most ``dt``); each then reads
    its own times."""
    if method not in SOLVERS:
        raise unknown_choice("integration method", method, SOLVERS)
    if not (dt > 0 and rtol > 0 and atol >= 0):
        raise UsageError("--dt and --rtol must be > 0 and --atol >= 0")
    rel = [t - t[0] for t in measured.times]
    order = sorted(range(len(rel)), key=lambda j: -rel[j][-1])
    out: list[np.ndarray] = [np.empty(0)] * len(rel)
    for s in range(0, len(order), batch):
        members = order[s:s + batch]
        grid = np.unique(np.concatenate([rel[j] for j in members]))
        span = float(grid[-1])
        step = span / max(1, int(np.ceil(span / dt)))
        solver = SOLVERS[method].from_options(step, rtol, atol, 1e-12, 1e6)
        sol = solver.solve(predict, np.stack([measured.states[j][0] for j in members]), span, grid, None)
        for b, j in enumerate(members):
            out[j] = sol.x[np.searchsorted(grid, rel[j]), b, :]
    return out


def true_path_in_domain(measured: Measured, delta: float, lg: float, box: Box, data_x: np.ndarray,
                        data_speed: np.ndarray, time_error: float = 0.0) -> Assumption:
    """Proven when, at every sample, the ball that holds the true path until the next sample lies
    inside ``box`` (D), using l_g on D only (module docstring): by induction along each
    trajectory, the path is in D up to t_k, so x(t_k) is in D and its speed is at most
    v_k = min_i (s_i + l_g (||x~_k - x_i|| + delta)), with ``data_speed`` s_i >= ||g(x_i)|| at the
    training inputs ``data_x`` in D (||y_i|| + eps_i); while the path stays in D it stays within
    delta + v_k (e^{l_g h} - 1) / l_g of x~_k (h the step, widened by 2 ``time_error``), and a
    ball inside D means it cannot leave before t_{k+1}.  Every step is rounded upwards."""
    text = "the true trajectories stay in D over the measured spans"
    x = np.concatenate(measured.states)
    n = x.shape[1]
    speed0 = ConeEnvelope(data_x, data_speed, lg).upper(x) if lg > 0 else np.full(x.shape[0], data_speed.min())
    speed = inflate_array(inflate_array(speed0, n + 6) + inflate_array(lg * delta, 1), 1)
    steps = []
    for t in measured.times:
        gap = np.empty_like(t, dtype=np.float64)
        gap[:-1] = inflate_array(inflate_array(t[1:] - t[:-1], 1) + 2.0 * time_error, 1)
        gap[-1] = 0.0
        steps.append(gap)
    gap = np.concatenate(steps)
    with np.errstate(over="ignore"):
        reach = np.expm1(inflate_array(lg * gap, 1)) / lg if lg > 0 else gap
    radius = inflate_array(delta + speed * inflate_array(reach, 8), 3)
    room = np.minimum(x - box.lo, box.hi - x).min(axis=1)
    bad = np.flatnonzero(~(radius <= room))
    if bad.size:
        k = int(bad[0])
        ends = np.cumsum([len(t) for t in measured.times])
        j = int(np.searchsorted(ends, k, side="right"))
        when = float(np.concatenate(measured.times)[k])
        return Assumption("true_in_D", text, "unknown",
                          f"{bad.size} sample(s) are too near the boundary of D (or too far apart) to prove it, first "
                          f"of trajectory {measured.ids[j]} at t = {when:.4g}")
    return Assumption("true_in_D", text, "proven",
                      "by induction along each path with l_g on D only: every sample's reach until the next one "
                      "(sensor noise, the speed the training data bound, Groenwall) lies in D")


def check_dimensions(rec, measured: Measured) -> None:
    """The model must be a vector field with as many states as the trajectories."""
    ds = rec.dataset
    if ds.n_in != ds.n_out:
        raise LipfitError(f"simulate needs a vector field (n inputs = n outputs); the model is {ds.n_in} -> {ds.n_out}")
    if len(measured.state_names) != ds.n_in:
        raise LipfitError(f"the trajectories have {len(measured.state_names)} states, the model {ds.n_in}")


#: branch-and-bound cells of the data-driven sup bound behind the curve (its upper end holds at any budget)
DATA_CELLS = 20_000


def compare(rec, measured: Measured, delta: float | None = None, lg: float | str | None = None,
            method: str = "rk4", dt: float = 0.01, rtol: float = 1e-6, atol: float = 1e-8,
            seed: int = 0, time_error: float = 0.0) -> Comparison:
    """The learned model of ``rec`` against the measured trajectories (module docstring).
    ``delta``: the sensor's bound (default: that of the model's training trajectories, if any);
    ``lg``: l_g (default: as ``bound`` chooses it); ``time_error``: a bound on every time
    stamp's error (0: exact stamps, a premise the labels state)."""
    if not (time_error >= 0 and np.isfinite(time_error)):
        raise UsageError(f"--time-error must be a finite number >= 0, got {time_error}")
    ds = rec.dataset
    check_dimensions(rec, measured)
    pred = load_predictor(rec)
    learned = integrate_from_first_states(pred.predict, measured, method, dt, rtol, atol)
    finer = integrate_from_first_states(pred.predict, measured, method, dt / 2, rtol / 10, atol / 10)
    integration = max((float(np.nanmax(np.linalg.norm(a - b, axis=1), initial=0.0)) for a, b in zip(learned, finer)),
                      default=0.0)
    trained_on = (ds.design or {}).get("trajectories") or {}
    if delta is None and "noise" in trained_on:
        delta = float(trained_on["noise"])
    rel = [t - t[0] for t in measured.times]
    if delta is None:
        labels = labelled([Assumption("sensor", "every ||x~_k - x(t_k)|| <= delta", "unknown",
                                      "no sensor noise bound: give --noise")])
        return Comparison(measured.ids, rel, measured.states, learned, None, None, labels, None, None,
                          measured.state_names, integration)
    if not (delta >= 0 and np.isfinite(delta)):
        raise UsageError(f"--noise must be a finite number >= 0, got {delta}")
    try:
        sup = certified_sup_bound(rec, lg, seed, data_cells=DATA_CELLS, pred=pred)
    except LipfitError as exc:  # no certified l_f
        labels = labelled([Assumption("l_f", "the model has a certified Lipschitz bound", "unknown", str(exc))])
        return Comparison(measured.ids, rel, measured.states, learned, None, delta, labels, None, None,
                          measured.state_names, integration)
    l_f, big_delta = float(sup["l_f"]), float(sup["sup_error_bound_best"])
    sensor = Assumption("sensor", f"every ||x~_k - x(t_k)|| <= {delta:g}", "given", "the sensor's noise bound")
    stamps = Assumption("time_stamps", f"every time stamp is within {time_error:g} of the true time" if time_error
                        else "the time stamps are exact", "given",
                        "given with --time-error" if time_error else "taken as exact (--time-error T charges a budget)")
    metric, n = rec.dataset.metric, rec.dataset.n_in
    data_speed = inflate_array(np.linalg.norm(ds.y, axis=1), ds.n_out + 2) + ds.site_noise
    inside = true_path_in_domain(measured, delta, euclidean_constant(float(sup["l_g"]), metric, n), ds.box, ds.x,
                                 inflate_array(data_speed, 1), time_error)
    # in the model's input metric M: a = ||I||_{2->M}, b = ||I||_{M->2} (1 and 1 when Euclidean)
    a, b = metric.state_factors(n)
    labels = labelled(union([Assumption(**a) for a in sup["assumptions"]], [sensor, stamps, inside]))
    if not metric.euclidean:
        labels["formula"] = (f"b (a delta e^{{a l_f tau}} + Delta (e^{{a l_f tau}} - 1) / l_f) + delta, l_f in the "
                             f"{metric.label} metric, a = ||I||_(2->M) = {a:.6g}, b = ||I||_(M->2) = {b:.6g}")
    bounds = []
    for tau in rel:
        tau = inflate_array(tau + 2.0 * time_error, 1) if time_error else tau  # the true elapsed time, at most
        arg = inflate_array(a * l_f * tau, 2)  # both terms grow with it: rounded up, they stay bounds
        with np.errstate(over="ignore"):
            grow = np.exp(arg)
            gron = np.expm1(arg) / l_f if l_f > 0 else a * tau
        bounds.append(inflate_array(b * (a * delta * grow + big_delta * inflate_array(gron, 4)) + delta, 10))
    return Comparison(measured.ids, rel, measured.states, learned, bounds, delta, labels, big_delta, l_f,
                      measured.state_names, integration)
