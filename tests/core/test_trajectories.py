"""Derivatives from measured trajectories: the proven chord bounds eps_k hold against the true
field (several systems, noise levels, irregular times, strides), `sample --from-trajectories`
writes them into a dataset, and b(x) uses them per sample."""

from __future__ import annotations

import json

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from lipfit.data.chords import chord_samples, psi_upper, stride_candidates
from lipfit.data.dataset import make_dataset, read_dataset
from lipfit.data.trajectories import Measured
from lipfit.domain import Box
from lipfit.systems.registry import registered_systems

from tests.helpers import edit_h5


def measure(system: str, n_traj: int, n_samples: int, delta: float, seed: int, irregular: bool = True,
            t_final: float = 5.0):
    """Trajectories of a built-in system by a fine reference integration, each state moved by
    noise of norm <= delta (uniform in the ball's radius, random direction)."""
    s = registered_systems()[system]
    rng = np.random.default_rng(seed)
    times, states = [], []
    for _ in range(n_traj):
        x0 = s.domain.lo + (0.1 + 0.8 * rng.random(s.domain.dim)) * s.domain.widths
        t = np.sort(rng.uniform(0, t_final, n_samples)) if irregular else np.linspace(0, t_final, n_samples)
        t[0] = 0.0
        t = np.unique(t)
        sol = solve_ivp(lambda _t, x: s.func(x[None, :])[0], (0, t[-1]), x0, t_eval=t, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        x = sol.y.T
        noise = rng.normal(size=x.shape)
        noise *= delta * rng.random((x.shape[0], 1)) / np.linalg.norm(noise, axis=1, keepdims=True)
        times.append(t)
        states.append(x + noise)
    return times, states, s


def _lg(system) -> float:
    return float(system.known_lipschitz(system.domain))


def test_psi_upper_bounds_the_exact_value():
    mpmath.mp.dps = 40
    rng = np.random.default_rng(1)
    for lg in (1e-7, 0.5, 1.0, 10.0, 300.0):
        h = 10 ** rng.uniform(-10, 0.5, 400)
        up = psi_upper(h, lg)
        for hi, u in zip(h, up):
            exact = mpmath.expm1(mpmath.mpf(lg) * mpmath.mpf(hi)) / mpmath.mpf(lg) - mpmath.mpf(hi)
            assert mpmath.mpf(u) >= exact
            assert u <= exact * (1 + 1e-10) + 1e-300 or (u == np.inf and exact > 1e300)
    assert np.all(psi_upper(np.array([0.0, 1.0]), 0.0) == 0)


@pytest.mark.parametrize("system", ["pendulum", "paper", "friction", "linear"])
@pytest.mark.parametrize("delta", [0.0, 1e-3, 3e-2])
def test_every_bound_holds_against_the_true_field(system, delta):
    times, states, s = measure(system, 4, 300, delta, seed=hash((system, delta)) % 1000)
    ch = chord_samples(times, states, delta, _lg(s), "auto")
    err = np.linalg.norm(ch.d - s.func(ch.x), axis=1)
    assert ch.x.shape[0] > 0.9 * sum(len(t) for t in times)
    assert np.all(err <= ch.eps), (err / ch.eps).max()
    # the bounds are not vacuous: the worst sample uses a fair share of its bound
    assert (err / ch.eps).max() > 0.05


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), delta=st.sampled_from([0.0, 1e-4, 1e-2]),
       stride=st.sampled_from(["auto", 1, 3, 9]), n=st.integers(5, 80))
def test_bound_property_irregular_sampling(seed, delta, stride, n):
    times, states, s = measure("pendulum", 2, n, delta, seed, t_final=3.0)
    ch = chord_samples(times, states, delta, _lg(s), stride)
    err = np.linalg.norm(ch.d - s.func(ch.x), axis=1)
    assert np.all(err <= ch.eps)


def test_an_underestimated_lg_is_caught_by_the_same_check():
    """The check above has teeth: with l_g = 0 the dynamics' part of the bound is gone, and the
    chords of exact states break it."""
    times, states, s = measure("pendulum", 2, 200, 0.0, seed=3)
    ch = chord_samples(times, states, 0.0, 0.0, 1)
    err = np.linalg.norm(ch.d - s.func(ch.x), axis=1)
    assert np.any(err > ch.eps)


def test_auto_stride_trades_sensor_noise_for_dynamics():
    times, states, s = measure("pendulum", 1, 2000, 1e-2, seed=5, irregular=False, t_final=10.0)
    one = chord_samples(times, states, 1e-2, _lg(s), 1)
    auto = chord_samples(times, states, 1e-2, _lg(s), "auto")
    assert np.median(auto.eps) < 0.5 * np.median(one.eps)
    assert np.median(auto.stencil.sum(axis=1)) > 2
    assert np.all(auto.eps <= one.eps * (1 + 1e-15))  # stride 1 is a candidate of auto


def test_stride_candidates():
    assert stride_candidates(10, 3) == [3]
    auto = stride_candidates(1000, "auto")
    assert auto[:4] == [1, 2, 3, 4] and auto[-1] < 1000 and auto == sorted(set(auto))


def test_trajectory_ends_use_one_sided_chords():
    t = [np.array([0.0, 0.1, 0.25])]
    x = [np.array([[0.0], [0.1], [0.3]])]
    ch = chord_samples(t, x, 0.0, 1.0, 1)
    assert ch.stencil.tolist() == [[0, 1], [1, 1], [1, 0]]
    assert ch.d[0, 0] == pytest.approx(1.0) and ch.d[2, 0] == pytest.approx(0.2 / 0.15)


def test_per_sample_bounds_in_the_data_bound_match_brute_force():
    from lipfit.bounds.data_bound import TREE_ABOVE, pointwise_data_bound

    rng = np.random.default_rng(2)
    for n in (50, TREE_ABOVE + 500):
        x = rng.random((n, 2))
        y = np.sin(3 * x)
        eps = rng.random(n) * 0.3
        q = rng.random((200, 2))
        fq = np.sin(3 * q) + 0.01
        got = pointwise_data_bound(q, fq, x, y, 1.7, eps)
        want = (np.linalg.norm(fq[:, None] - y[None], axis=2) + eps[None, :]
                + 1.7 * np.linalg.norm(q[:, None] - x[None], axis=2)).min(axis=1)
        assert np.all(got >= want) and np.allclose(got, want, rtol=1e-12)
        # a uniform bound at the largest eps_i is never tighter
        assert np.all(got <= pointwise_data_bound(q, fq, x, y, 1.7, float(eps.max())))


def test_per_sample_bounds_round_trip_and_are_checked(tmp_path):
    from lipfit.data.dataset import write_dataset

    rng = np.random.default_rng(0)
    x, y = rng.random((30, 2)), rng.random((30, 2))
    eps = rng.random(30)
    ds = make_dataset(x, y, Box.bounding(x), noise_bounds=eps, noise_source="trajectories")
    assert ds.noise_bound == eps.max()
    p = str(tmp_path / "d.h5")
    write_dataset(p, ds, {})
    back, _ = read_dataset(p)
    assert np.array_equal(back.noise_bounds, eps) and back.noise_bound == ds.noise_bound
    with edit_h5(p) as f:
        f.attrs["noise_bound"] = 0.1
    from lipfit.errors import LipfitError

    with pytest.raises(LipfitError, match="largest per-sample"):
        read_dataset(p)


def write_csv(path, times, states, names=("x1", "x2")):
    rows = [[j, tk, *xk] for j, (t, x) in enumerate(zip(times, states)) for tk, xk in zip(t, x)]
    np.savetxt(path, np.array(rows), delimiter=",", header="run,t," + ",".join(names), comments="")


@pytest.fixture(scope="module")
def pendulum_runs():
    return measure("pendulum", 6, 400, 1e-3, seed=11, t_final=8.0)


def test_sample_from_trajectories_cli(cli, tmp_path, pendulum_runs):
    times, states, s = pendulum_runs
    csv = tmp_path / "lab.csv"
    write_csv(csv, times, states)
    out = tmp_path / "d.h5"
    r = cli("sample", "--from-trajectories", str(csv), "--trajectory", "run", "--noise", "1e-3", "--lg",
            str(_lg(s)), "-o", str(out))
    assert r.exit_code == 0, r.stderr
    assert "derivative samples from 6 trajectories" in r.stderr
    ds, _ = read_dataset(str(out))
    err = np.linalg.norm(ds.y - s.func(ds.x), axis=1)
    assert np.all(err <= ds.noise_bounds)
    assert ds.noise_source == "trajectories" and ds.output_names == ("dx1/dt", "dx2/dt")
    info = json.loads(cli("info", str(out), "--json").stdout)
    per = info["dataset"]["noise_bounds"]
    assert per["max"] == ds.noise_bound and per["min"] <= per["median"] <= per["max"]
    assert info["dataset"]["design"]["trajectories"]["lg_source"] == "given"
    assert "per-sample eps_i" in cli("info", str(out)).stdout
    # the same table as NPY (columns by index) and HDF5 give the same dataset
    arr = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.save(tmp_path / "lab.npy", arr)
    out2 = tmp_path / "d2.h5"
    r = cli("sample", "--from-trajectories", str(tmp_path / "lab.npy"), "--trajectory", "0", "--time", "1",
            "--noise", "1e-3", "--lg", str(_lg(s)), "-o", str(out2))
    assert r.exit_code == 0, r.stderr
    ds2, _ = read_dataset(str(out2))
    assert np.array_equal(ds2.x, ds.x) and np.array_equal(ds2.noise_bounds, ds.noise_bounds)


def test_states_outside_the_domain_are_dropped_with_a_count(cli, tmp_path, pendulum_runs):
    times, states, s = pendulum_runs
    csv = tmp_path / "lab.csv"
    write_csv(csv, times, states)
    dom = tmp_path / "small.yaml"
    dom.write_text("bounds:\n  x1: [-1, 1]\n  x2: [-1, 1]\n")
    out = tmp_path / "d.h5"
    r = cli("sample", "--from-trajectories", str(csv), "--trajectory", "run", "--noise", "1e-3", "--lg",
            str(_lg(s)), "--domain", str(dom), "-o", str(out))
    assert r.exit_code == 0, r.stderr
    ds, _ = read_dataset(str(out))
    inside = sum(int(Box((-1, -1), (1, 1)).contains(x).sum()) for x in states)
    assert ds.n_points == inside
    dropped = ds.design["trajectories"]["dropped"]["outside_domain"]
    assert dropped == sum(len(t) for t in times) - inside and f"{dropped} outside domain" in r.stderr


def test_estimated_lg_is_labelled_not_certified(tmp_path, pendulum_runs):
    from lipfit.bounds.assumptions import noise_bound
    from lipfit.dynamics.measured import trajectories_stage

    times, states, s = pendulum_runs
    csv = tmp_path / "lab.csv"
    write_csv(csv, times, states)
    done = trajectories_stage(str(csv), trajectory="run", noise=1e-3, lg="estimate")
    ds = done.dataset
    assert ds.design["trajectories"]["lg_source"] == "estimated"
    assert "NOT certified" in done.note
    a = noise_bound(ds)
    assert a.status == "unknown" and "estimated" in a.detail
    assert ds.design["trajectories"]["lg"] > 0


def test_a_model_from_trajectories_has_certified_bars_that_hold(tmp_path, pendulum_runs):
    """fit -> bound/predict on a trajectory dataset: l_g comes from the dataset (given), the
    per-sample eps_i enter b(x), and the certified bars hold at every test point."""
    from lipfit.data.trajectories import chord_dataset
    from lipfit.fitting.stage import fit
    from lipfit.predict.stage import predict_with_bound

    times, states, s = pendulum_runs
    measured = Measured(times, states, [str(k) for k in range(len(times))], ("x1", "x2"), "t")
    ds, _ = chord_dataset(measured, 1e-3, _lg(s), "auto", None, "given", "test")
    rec = fit(ds, "midpoint", options={"eps": None})
    rng = np.random.default_rng(4)
    pick = rng.choice(ds.n_points, 300, replace=False)
    q = ds.x[pick] + rng.normal(scale=0.02, size=(300, 2))
    q = np.clip(q, ds.box.lo, ds.box.hi)
    res = predict_with_bound(rec, q, True, None)
    assert res.certified and res.l_g_source == "user", res.reason
    err = np.linalg.norm(res.y - s.func(q), axis=1)
    assert np.all(err <= res.bound)
    # the per-sample eps_i give tighter bars than eps-bar for every sample would
    from lipfit.bounds.data_bound import pointwise_data_bound

    uniform = pointwise_data_bound(q, res.y, ds.x, ds.y, _lg(s), ds.noise_bound)
    assert np.median(res.bound) < np.median(uniform)


def test_simulate_against_measurements_with_a_certified_bound(cli, tmp_path):
    """Noise-free pendulum trajectories well inside a given domain: the learned model from each
    held-out trajectory's first state, the proven true-path-in-D check, and a certified bound
    that holds at every measurement."""
    from lipfit.data.trajectories import chord_dataset
    from lipfit.fitting.record import write_model
    from lipfit.fitting.stage import fit

    times, states, s = measure("pendulum", 8, 300, 1e-4, seed=21, t_final=2.0)
    measured = Measured(times, states, [str(k) for k in range(8)], ("x1", "x2"), "t")
    box = Box((-6.0, -6.0), (6.0, 6.0), ("x1", "x2"))
    ds, _ = chord_dataset(measured, 1e-4, _lg(s), "auto", box, "given", "domain file")
    model = tmp_path / "m.h5"
    write_model(str(model), fit(ds, "midpoint", options={"eps": "data"}), {"command": "test"})
    held_t, held_x, _ = measure("pendulum", 3, 150, 1e-4, seed=22, t_final=2.0)
    csv = tmp_path / "held.csv"
    write_csv(csv, held_t, held_x)
    r = cli("simulate", str(model), "--against", str(csv), "--trajectory", "run", "--json", "--plot",
            str(tmp_path / "fig"))
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["noise"] == 1e-4  # the training trajectories' sensor bound
    assert out["bound"]["certified"], out["bound"]["not_certified_because"]
    assert all(row["bound_holds"] for row in out["trajectories"]) and len(out["trajectories"]) == 3
    for curve in out["curves"]:
        assert curve["bound"][0] >= curve["error"][0] and curve["bound"][0] <= 3e-4 * 1.01
        assert all(e <= b for e, b in zip(curve["error"], curve["bound"]))
    assert (tmp_path / "fig_against.png").stat().st_size > 0
    table = cli("simulate", str(model), "--against", str(csv), "--trajectory", "run")
    assert table.exit_code == 0 and "bound certified" in table.stdout


def test_simulate_against_near_the_boundary_is_not_certified(tmp_path):
    from lipfit.data.trajectories import chord_dataset
    from lipfit.dynamics.against import compare
    from lipfit.fitting.stage import fit

    times, states, s = measure("pendulum", 4, 200, 1e-4, seed=23, t_final=2.0)
    measured = Measured(times, states, [str(k) for k in range(4)], ("x1", "x2"), "t")
    ds, _ = chord_dataset(measured, 1e-4, _lg(s), "auto", None, "given", "bounding box")
    cmp = compare(fit(ds, "midpoint"), measured)
    assert not cmp.labels["certified"]
    assert "true trajectories stay in D" in cmp.labels["not_certified_because"]


@pytest.mark.parametrize("method", ["midpoint", "mcshane", "kirszbraun"])
def test_fit_within_each_samples_own_bound(tmp_path, pendulum_runs, method):
    """--eps data:F: every sample's residual is within F eps_i (componentwise for the envelope
    methods, Euclidean for Kirszbraun), the constant drops towards l_g, and the model file's
    targets are re-derived from the dataset's eps_i on load."""

    from lipfit.data.trajectories import chord_dataset
    from lipfit.errors import LipfitError
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.record import read_model, write_model
    from lipfit.fitting.stage import fit

    times, states, s = pendulum_runs
    measured = Measured([t[:120] for t in times], [x[:120] for x in states], [str(k) for k in range(len(times))],
                        ("x1", "x2"), "t")
    ds, _ = chord_dataset(measured, 1e-3, _lg(s), "auto", None, "given", "test")
    interp = fit(ds, method)
    for factor, spec in ((1.0, "data"), (0.5, "data:0.5")):
        rec = fit(ds, method, options={"eps": spec, "smoothing_steps": 100} if method == "kirszbraun"
                  else {"eps": spec})
        res = load_predictor(rec).predict(ds.x) - ds.y
        tol = factor * ds.noise_bounds
        if method == "kirszbraun":
            assert np.all(np.linalg.norm(res, axis=1) <= tol * (1 + 1e-9) + 1e-12)
        else:
            assert np.all(np.abs(res) <= tol[:, None] * (1 + 1e-12) + 1e-12)
        assert rec.certificate.upper < interp.certificate.upper
        assert rec.config["eps"] == float(tol.max()) and rec.config["eps_data"] == factor
    path = tmp_path / "m.h5"
    write_model(str(path), rec, {"command": "test"})
    read_model(str(path))
    with edit_h5(path) as f:  # a changed per-sample bound no longer matches the targets
        nb = f["dataset/noise_bounds"][()] * 0.5
        del f["dataset/noise_bounds"]
        f["dataset/noise_bounds"] = nb
        f["dataset"].attrs["noise_bound"] = float(nb.max())
    with pytest.raises(LipfitError, match="inconsistent"):
        load_predictor(read_model(str(path))[0])


def test_eps_data_is_refused_where_a_method_has_no_per_sample_tolerance(cli, tmp_path, pendulum_runs, fake_backend):
    from lipfit.data.trajectories import chord_dataset
    from lipfit.errors import UsageError
    from lipfit.fitting.stage import fit

    times, states, s = pendulum_runs
    measured = Measured([t[:50] for t in times], [x[:50] for x in states], [str(k) for k in range(len(times))],
                        ("x1", "x2"), "t")
    ds, _ = chord_dataset(measured, 1e-3, _lg(s), "auto", None, "given", "test")
    with pytest.raises(UsageError, match=f"does not apply to method '{fake_backend}'"):
        fit(ds, fake_backend, options={"eps": "data"})
    with pytest.raises(UsageError, match="data:F"):
        fit(ds, "midpoint", options={"eps": "data:-1"})
    with pytest.raises(UsageError, match="'data"):
        fit(ds, "midpoint", options={"eps": "lots"})


def test_the_python_api_reads_trajectories_like_the_cli(tmp_path, pendulum_runs):
    import lipfit

    times, states, s = pendulum_runs
    csv = tmp_path / "lab.csv"
    write_csv(csv, times, states)
    ds = lipfit.sample(from_trajectories=str(csv), trajectory="run", noise=1e-3, lg=_lg(s))
    assert ds.noise_source == "trajectories" and ds.n_points == sum(len(t) for t in times)
    model = lipfit.fit(ds, method="midpoint", eps="data")
    assert model.certified_lipschitz < 3 * _lg(s)


def test_the_datas_lower_bound_on_lg_uses_each_samples_bound(pendulum_runs):
    """With per-sample eps_i the certified lower bound on l_g is at least the one with eps-bar for
    every pair, and still below the true constant (the bounds hold)."""
    from lipfit.bounds.lg_estimate import certified_lower_bound, lower_bound_summary
    from lipfit.data.trajectories import chord_dataset

    times, states, s = pendulum_runs
    measured = Measured([t[:150] for t in times], [x[:150] for x in states], [str(k) for k in range(len(times))],
                        ("x1", "x2"), "t")
    ds, _ = chord_dataset(measured, 1e-3, _lg(s), "auto", None, "given", "test")
    per_sample = lower_bound_summary(ds)["value"]
    assert per_sample >= certified_lower_bound(ds.x, ds.y, ds.noise_bound)
    assert 0 < per_sample <= _lg(s)
    # above 20,000 points (nearest-neighbour pairs) too: g = sin per coordinate is 1-Lipschitz
    rng = np.random.default_rng(3)
    x = rng.uniform(-2, 2, (25_000, 2))
    eps = rng.uniform(0, 0.05, 25_000)
    direction = rng.normal(size=x.shape)
    y = np.sin(x) + direction / np.linalg.norm(direction, axis=1, keepdims=True) * eps[:, None]
    low = certified_lower_bound(x, y, eps)
    assert 0.5 < low <= 1.0 and low >= certified_lower_bound(x, y, float(eps.max()))


@pytest.mark.parametrize("metric, weights", [("l1", "0.5,2"), ("linf", "3,1")])
def test_simulate_against_in_a_weighted_metric_is_certified_and_holds(metric, weights):
    """The model's constant is in a weighted metric: the curve, converted to the Euclidean state
    norm (a = ||I||_(2->M), b = ||I||_(M->2)), still bounds every measured error."""
    from lipfit.data.trajectories import chord_dataset
    from lipfit.dynamics.against import compare
    from lipfit.fitting.stage import fit

    times, states, s = measure("pendulum", 6, 300, 1e-4, seed=31, t_final=2.0)
    measured = Measured(times, states, [str(k) for k in range(6)], ("x1", "x2"), "t")
    box = Box((-6.0, -6.0), (6.0, 6.0), ("x1", "x2"))
    ds, _ = chord_dataset(measured, 1e-4, _lg(s), "auto", box, "given", "domain file")
    rec = fit(ds, "midpoint", options={"eps": "data", "metric": metric, "input_weights": weights})
    held_t, held_x, _ = measure("pendulum", 3, 150, 1e-4, seed=32, t_final=2.0)
    cmp = compare(rec, Measured(held_t, held_x, ["a", "b", "c"], ("x1", "x2"), "t"))
    assert cmp.labels["certified"], cmp.labels["not_certified_because"]
    assert "a = ||I||" in cmp.labels["formula"]
    for e, b in zip(cmp.errors(), cmp.bound):
        assert np.all(e <= b)
