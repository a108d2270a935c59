"""Integrators against scipy, exact models give zero error, domain exits are detected."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lipfit.domain import Box
from lipfit.dynamics.integrators import _bad, dopri5, rk4
from lipfit.dynamics.simulate import simulate
from lipfit.systems.library import lorenz_field, paper_field, pendulum_field


@pytest.mark.parametrize("field,x0,t", [(paper_field, [1.0, 5.0, -1.0], 5.0), (pendulum_field, [2.0, 0.0], 8.0),
                                        (lorenz_field, [1.0, 1.0, 20.0], 1.0)])
def test_integrators_match_solve_ivp(field, x0, t):
    x0 = np.array([x0, np.array(x0) * 0.5])
    t_out = np.linspace(0, t, 11)
    ref = np.stack([solve_ivp(lambda _, v: field(v[None])[0], (0, t), xi, t_eval=t_out, rtol=1e-11,
                              atol=1e-12).y.T for xi in x0], axis=1)
    a = rk4(field, x0, t, 1e-3, t_out)
    b = dopri5(field, x0, t, t_out, rtol=1e-9, atol=1e-11)
    scale = np.abs(ref).max()
    assert np.abs(a.x - ref).max() <= 1e-6 * scale
    assert np.abs(b.x - ref).max() <= 1e-5 * scale


def test_rk4_is_batch_independent():
    rng = np.random.default_rng(0)
    x0 = rng.uniform(-1, 1, (20, 3))
    t_out = np.linspace(0, 2, 21)
    together = rk4(paper_field, x0, 2.0, 0.01, t_out).x
    alone = np.concatenate([rk4(paper_field, x0[i : i + 1], 2.0, 0.01, t_out).x for i in range(20)], axis=1)
    np.testing.assert_array_equal(together, alone)


def test_exact_model_has_zero_error_and_domain_exits():
    box = Box((-2.0, -10.0, -2.0), (2.0, 10.0, 2.0))
    x0 = np.random.default_rng(1).uniform(box.lo, box.hi, (30, 3))
    sim = simulate(paper_field, paper_field, x0, box, 3.0, 0.01)
    s = sim.summary()
    assert max(s["mse"]) == 0.0 and s["left_domain"] == 0  # D is forward-invariant for g
    # a "model" that drifts out of D along x2
    drift = lambda x: paper_field(x) + np.array([0.0, 30.0, 0.0])  # noqa: E731
    sim = simulate(drift, paper_field, x0, box, 3.0, 0.01)
    assert sim.left_domain > 0 and np.all(sim.exit_time[np.isfinite(sim.exit_time)] <= 3.0)
    stopped = simulate(drift, paper_field, x0, box, 3.0, 0.01, stop_at_boundary=True)
    assert stopped.left_domain == sim.left_domain
    inside_counts = stopped.errors()["count_inside"]
    assert inside_counts[-1] < 30


def test_blow_up_is_flagged():
    box = Box((-1.0,), (1.0,))
    sim = simulate(lambda x: x**2 * 10, lambda x: -x, np.array([[0.9], [-0.5]]), box, 5.0, 0.01)
    assert "blow-up" in list(sim.reason)
    json.dumps(sim.summary())


def test_blow_up_rows_match_the_definition():
    """The one-reduction shortcut flags exactly the rows that are not finite or whose norm
    exceeds the threshold, near the threshold too."""
    rng = np.random.default_rng(3)
    limit = 1e6
    for n in (1, 2, 3, 7):
        rows = rng.normal(size=(400, n))
        rows /= np.linalg.norm(rows, axis=1, keepdims=True)
        x = rows * limit * rng.choice([0.5, 1 - 1e-15, 1.0, 1 + 1e-15, 2.0], size=(400, 1))
        x[::50, 0] = np.nan
        x[1::50, -1] = -np.inf
        for part in (x, x[2:3], np.abs(x[2:40]) * 0.1, np.full((3, n), limit / np.sqrt(n))):
            with np.errstate(over="ignore", invalid="ignore"):
                want = ~np.all(np.isfinite(part), axis=1) | (np.linalg.norm(np.nan_to_num(part, nan=np.inf), axis=1) > limit)
            assert np.array_equal(_bad(part, limit), want)


def test_simulate_cli(cli, tmp_path, paper_data):
    from lipfit.data.dataset import read_dataset
    from lipfit.fitting.record import write_model
    from lipfit.fitting.stage import fit

    ds, _ = read_dataset(str(paper_data))
    m = tmp_path / "k.h5"
    write_model(str(m), fit(ds, "mcshane"), {})
    out = tmp_path / "traj.h5"
    r = cli("simulate", str(m), "--n", "5", "--t-final", "1", "--dt", "0.05", "-o", str(out), "--json",
            "--plot", str(tmp_path / "figs" / "k"))
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["n"] == 5 and len(s["t"]) == len(s["mse"]) == 21 and s["mse"][0] == 0.0
    assert s["integration"]["method"] == "rk4" and s["integration"]["error_estimate"] >= 0
    r = cli("simulate", str(m), "--n", "5", "--t-final", "1", "--dt", "0.05", "--method", "dopri5", "--json",
            "--no-error-estimate")
    assert r.exit_code == 0, r.stderr
    integration = json.loads(r.stdout)["integration"]
    assert integration["steps_learned"] > 0 and "error_estimate" not in integration
    assert (tmp_path / "figs" / "k_error.png").exists() and (tmp_path / "figs" / "k_field_high.png").exists()
    r = cli("info", str(out), "--json")
    assert json.loads(r.stdout)["format"] == "lipfit.trajectories"


def _tight(field, x0, t_out):
    return np.stack([solve_ivp(lambda _, v: field(v[None])[0], (0, t_out[-1]), xi, t_eval=t_out, method="DOP853",
                               rtol=1e-13, atol=1e-14).y.T for xi in x0], axis=1)


@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-8])
def test_dopri5_dense_output_is_as_accurate_as_its_steps(tol):
    """Output times between steps come from the method's 4th-order dense output: the error on a
    fine output grid stays within rtol times the state's size (a cubic Hermite interpolant between
    the steps was 3-21 times that here; this one 0.06-0.17)."""
    x0 = np.array([[1.0, 5.0, -1.0], [0.5, 2.5, -0.5], [-1.5, -8.0, 1.5]])
    fine = np.linspace(0, 5, 1001)
    ref = _tight(paper_field, x0, fine)
    sol = dopri5(paper_field, x0, 5.0, fine, rtol=tol, atol=tol * 1e-2)
    assert np.abs(sol.x - ref).max() <= 0.5 * tol * np.abs(ref).max()
    assert sol.rejected >= 0 and sol.steps > 0


def test_dopri5_error_control_is_per_component():
    """A component far below its peers is still held to atol + rtol |x| (an RMS norm over the
    components would let it drift by sqrt(n) times more)."""
    scales = np.array([1.0, 1e-6])
    field = lambda x: -x * np.array([1.0, 3.0])  # noqa: E731
    x0 = scales[None, :].copy()
    t_out = np.linspace(0, 2, 21)
    sol = dopri5(field, x0, 2.0, t_out, rtol=1e-8, atol=1e-14)
    exact = x0 * np.exp(-np.outer(t_out, [1.0, 3.0]))[:, None, :]
    rel = np.abs(sol.x - exact) / np.abs(exact)
    assert rel[:, 0, 1].max() <= 1e-6


@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_simulate_reports_integration_error_estimate(method):
    """The reported estimate is close to the integration error measured against a tight solve."""
    box = Box((-2.0, -10.0, -2.0), (2.0, 10.0, 2.0))
    x0 = np.random.default_rng(3).uniform(box.lo, box.hi, (8, 3))
    model = lambda x: paper_field(x) * 1.01  # noqa: E731
    dt = 0.05 if method == "rk4" else 0.01
    sim = simulate(model, paper_field, x0, box, 4.0, dt, method=method, rtol=1e-5, atol=1e-8)
    rep = sim.summary()["integration"]
    json.dumps(rep)
    assert rep["method"] == method and rep["steps_learned"] > 0
    actual = np.linalg.norm(sim.truth - _tight(paper_field, x0, sim.t), axis=2).max()
    assert actual > 0
    assert 0.5 * actual <= rep["error_estimate_true"] <= 2.0 * actual
    assert rep["error_estimate"] >= rep["error_estimate_true"]
    if method == "dopri5":
        assert rep["rtol"] == 1e-5 and isinstance(rep["tolerance_met"], bool)
        ratio = np.abs(sim.model - _tight(model, x0, sim.t)) / (1e-8 + 1e-5 * np.abs(sim.model))
        assert 0.3 * ratio.max() <= rep["tolerance_ratio"] <= 3.0 * ratio.max()
        assert rep["tolerance_met"] == (rep["tolerance_ratio"] <= 1.0)
    else:
        assert rep["dt"] == dt and "tolerance_ratio" not in rep


def test_rk4_outputs_between_steps_are_fourth_order_and_grid_outputs_unchanged():
    a = np.array([[-0.3, 2.0], [-2.0, -0.3]])  # x' = A x: x(t) = expm(t A) x0
    field = lambda x: x @ a.T  # noqa: E731
    x0 = np.array([[1.0, 0.0], [0.5, -2.0]])
    from scipy.linalg import expm
    exact = lambda ts: np.stack([x0 @ expm(t * a).T for t in ts])  # noqa: E731
    fine = np.linspace(0, 2, 1001)  # output every 0.002 with steps of 0.01
    errors = {}
    for dt in (0.02, 0.01):
        sol = rk4(field, x0, 2.0, dt, fine)
        errors[dt] = np.abs(sol.x - exact(fine)).max()
    # off-grid outputs are interpolated, not rounded to a step (rounding is off by ~|F| dt ~ 1e-2)
    assert errors[0.01] < 1e-7 and 10 < errors[0.02] / errors[0.01] < 40  # ~2^4 when halving dt
    grid = np.linspace(0, 2, 21)
    on_grid = rk4(field, x0, 2.0, 0.01, grid)
    with_fine = rk4(field, x0, 2.0, 0.01, np.concatenate([grid, grid[:-1] + 0.0037]))
    np.testing.assert_array_equal(with_fine.x[:grid.size], on_grid.x)  # the same states on the grid
    assert on_grid.n_evals == 4 * 200 * 2  # a grid of step multiples costs no extra evaluation
