"""Measured trajectories: lipfit's proven chords against pysindy's differentiation, and the
held-out simulation error of lipfit's models against SINDy's.

For each case (the paper's quadratic field; the damped pendulum at small amplitudes and over
most of its box, where it swings over the top; the saturating-friction oscillator), 12 training and 4 held-out trajectories of 10 s, measured at irregular times (gaps
uniform in [0.02, 0.06] s) with sensor noise uniform in the ball of radius 0.002.  Printed:

* derivative error ||d_k - g(x~_k)|| (RMS and max) of lipfit's chords (stride auto, and the
  largest proven bound eps_k: every sample must be within its bound) and of pysindy's
  FiniteDifference (SINDy's default) and SmoothedFiniteDifference;
* held-out simulation MSE against the measured states over time (0-1 s, 1-5 s, 5-10 s, all 10 s), from each held-out trajectory's
  first measured state: lipfit midpoint (--eps data), LipNet P3 (eps the median eps_k), SINDy with its default
  polynomial library (degree 2) and with a Fourier library;
* how many certified bars of the lipfit midpoint model fail at 2,000 points near the data (0 expected);
* the time of `sample --from-trajectories` (the library function, NPY input) for 1,000
  trajectories x 1,000 samples.

Needs the `sindy` extra (pysindy).  Run alone: `python benchmarks/bench_trajectories.py`.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from _common import set_threads, target
from scipy.integrate import solve_ivp

NOISE = 0.002
#: (system, spread): initial states uniform in the middle ``spread`` of each side of the system's box
CASES = (("paper", 0.4), ("pendulum", 0.4), ("pendulum", 0.8), ("friction", 0.4))


def trajectories(system, n: int, rng: np.random.Generator, spread: float, t_final: float = 10.0):
    times, true, measured = [], [], []
    box = system.domain
    for _ in range(n):
        x0 = box.lo + (0.5 - spread / 2 + spread * rng.random(box.dim)) * box.widths
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.06, int(t_final / 0.02) + 10))])
        t = t[t <= t_final]
        x = solve_ivp(lambda _t, s: system.func(s[None, :])[0], (0, t[-1]), x0, t_eval=t, method="DOP853",
                      rtol=1e-11, atol=1e-11).y.T
        d = rng.normal(size=x.shape)
        d *= NOISE * rng.random((x.shape[0], 1)) ** (1 / box.dim) / np.linalg.norm(d, axis=1, keepdims=True)
        times.append(t)
        true.append(x)
        measured.append(x + d)
    return times, true, measured


def sindy_derivative_errors(system, times, measured) -> dict[str, tuple[float, float]]:
    import pysindy as ps

    out = {}
    for name, diff in (("pysindy FiniteDifference", ps.FiniteDifference()),
                       ("pysindy SmoothedFiniteDifference", ps.SmoothedFiniteDifference())):
        err = np.concatenate([np.linalg.norm(diff._differentiate(x, t) - system.func(x), axis=1)
                              for t, x in zip(times, measured)])
        out[name] = (float(np.sqrt(np.mean(err**2))), float(err.max()))
    return out


def sindy_models(times, measured):
    import pysindy as ps

    models = {}
    for name, lib in (("SINDy polynomial (default)", ps.PolynomialLibrary(degree=2)),
                      ("SINDy Fourier", ps.FourierLibrary(n_frequencies=2))):
        m = ps.SINDy(feature_library=lib)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m.fit(measured, t=times)
        models[name] = m
    return models


def sindy_simulate(model, x0, t) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sol = solve_ivp(lambda _t, s: model.predict(s[None, :])[0], (t[0], t[-1]), x0, t_eval=t,
                            method="RK45", rtol=1e-8, atol=1e-10)
        except (ValueError, OverflowError):
            return np.full((t.size, x0.size), np.nan)
    x = np.full((t.size, x0.size), np.nan)
    x[: sol.y.shape[1]] = sol.y.T
    return x


WINDOWS = ((0.0, 1.0), (1.0, 5.0), (5.0, 10.0), (0.0, 10.0))


def held_out_mse(paths: list[np.ndarray], measured: list[np.ndarray], times: list[np.ndarray]) -> list[float]:
    """MSE against the measured states over each window of :data:`WINDOWS` (time since the first sample)."""
    err = np.concatenate([np.sum((p - m) ** 2, axis=1) for p, m in zip(paths, measured)])
    tau = np.concatenate([t - t[0] for t in times])
    out = []
    for lo, hi in WINDOWS:
        inside = (tau >= lo) & (tau <= hi)
        e = err[inside]
        out.append(float(np.mean(e)) if np.all(np.isfinite(e)) else float("inf"))
    return out


def run_system(name: str, spread: float, rng: np.random.Generator) -> None:
    from lipfit.data.trajectories import Measured, chord_dataset
    from lipfit.dynamics.against import integrate_from_first_states
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.stage import fit
    from lipfit.predict.stage import predict_with_bound
    from lipfit.systems.registry import registered_systems

    system = registered_systems()[name]
    lg = float(system.known_lipschitz(system.domain))
    times, _, measured = trajectories(system, 12, rng, spread)
    h_times, _, h_measured = trajectories(system, 4, rng, spread)
    m = Measured(times, measured, [str(k) for k in range(12)], system.domain.names, "t")
    held = Measured(h_times, h_measured, [str(k) for k in range(4)], system.domain.names, "t")
    box = system.domain
    wide = type(box).from_arrays(box.lo - 0.5 * box.widths, box.hi + 0.5 * box.widths, box.names)
    ds, dropped = chord_dataset(m, NOISE, lg, "auto", wide, "given", "benchmark")
    err = np.linalg.norm(ds.y - system.func(ds.x), axis=1)
    print(f"\n## {name}, initial states in the middle {spread:.0%} of its box: {ds.n_points} samples from 12 trajectories (dropped {dropped}); l_g = {lg:.4g}")
    print("| derivative | RMS error | max error |\n|---|---|---|")
    print(f"| lipfit chords (stride auto) | {np.sqrt(np.mean(err**2)):.4g} | {err.max():.4g} |")
    for k, (rms, mx) in sindy_derivative_errors(system, times, measured).items():
        print(f"| {k} | {rms:.4g} | {mx:.4g} |")
    print(f"lipfit proven bounds: median eps_k {np.median(ds.noise_bounds):.4g}, max {ds.noise_bound:.4g}; "
          f"samples outside their bound: {int((err > ds.noise_bounds).sum())}")
    rows = []
    t0 = time.perf_counter()
    mid = fit(ds, "midpoint", options={"eps": "data"})
    rows.append(("lipfit midpoint --eps data", time.perf_counter() - t0,
                 integrate_from_first_states(load_predictor(mid).predict, held)))
    t0 = time.perf_counter()
    # P3 within the median proven bound (its reference constant is then the tolerant one, not the
    # noise-inflated L_data), 1,500 steps of which 60 polish
    p3 = fit(ds, "p3", options={"steps": 1500, "polish": 60, "seed": 0, "eps": float(np.median(ds.noise_bounds))})
    rows.append(("lipfit LipNet P3 (eps = median eps_k, 1,500 steps)", time.perf_counter() - t0,
                 integrate_from_first_states(load_predictor(p3).predict, held)))
    for label, model in sindy_models(times, measured).items():
        t0 = time.perf_counter()
        paths = [sindy_simulate(model, x[0], t - t[0]) for t, x in zip(h_times, h_measured)]
        rows.append((label, time.perf_counter() - t0, paths))
    head = " | ".join(f"MSE {lo:g}-{hi:g} s" for lo, hi in WINDOWS)
    print(f"| model | {head} | seconds (fit or simulate) |\n|---|{'---|' * len(WINDOWS)}---|")
    for label, secs, paths in rows:
        cells = " | ".join(f"{v:.4g}" for v in held_out_mse(paths, h_measured, h_times))
        print(f"| {label} | {cells} | {secs:.2f} |")
    pick = rng.choice(ds.n_points, 2000)
    q = np.clip(ds.x[pick] + rng.normal(scale=0.05, size=(2000, box.dim)), wide.lo, wide.hi)
    res = predict_with_bound(mid, q, True, None)
    fails = int((np.linalg.norm(res.y - system.func(q), axis=1) > res.bound).sum())
    print(f"certified bars of the midpoint model (certified: {res.certified}): median {np.median(res.bound):.4g}, "
          f"{fails} of 2,000 fail")


def speed() -> None:
    from lipfit.data.chords import chord_samples

    rng = np.random.default_rng(0)
    n_traj, n_samp = 1000, 1000
    times, states = [], []
    for _ in range(n_traj):
        t = np.cumsum(rng.uniform(0.005, 0.015, n_samp))
        a, ph = rng.uniform(0.5, 2), rng.uniform(0, 2 * np.pi)
        x = np.stack([a * np.cos(t + ph), -a * np.sin(t + ph)], axis=1) + rng.uniform(-1e-3, 1e-3, (n_samp, 2))
        times.append(t)
        states.append(x)
    t0 = time.perf_counter()
    ch = chord_samples(times, states, 2e-3, 1.0, "auto")
    t_chords = time.perf_counter() - t0
    print(f"\n## speed: {n_traj} trajectories x {n_samp} samples ({ch.x.shape[0]:,} chords): "
          f"chords and proven bounds {t_chords:.2f} s")
    import tempfile
    from pathlib import Path

    from lipfit.dynamics.measured import trajectories_stage

    with tempfile.TemporaryDirectory() as d:
        path = str(Path(d) / "lab.npy")
        np.save(path, np.vstack([np.column_stack([np.full(len(t), j), t, x])
                                 for j, (t, x) in enumerate(zip(times, states))]))
        for limit in (None, 5.0):
            t0 = time.perf_counter()
            done = trajectories_stage(path, time="1", trajectory="0", noise=2e-3, lg=1.0, time_limit=limit)
            ds = done.dataset
            exact = "exact" if ds.lipschitz_data == ds.lipschitz_data_upper else "bracket"
            seconds = time.perf_counter() - t0
            print(f"sample --from-trajectories (NPY, whole stage, --time-limit {limit}): "
                  f"{seconds:.2f} s, {ds.n_points:,} samples, L_data {exact}")
            if limit is None:
                target("sample --from-trajectories, 1,000 x 1,000 samples", seconds, 8.0, " s")


if __name__ == "__main__":
    set_threads()
    rng = np.random.default_rng(2026)
    for name, spread in CASES:
        run_system(name, spread, rng)
    speed()
