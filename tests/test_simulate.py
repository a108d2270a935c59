"""Integrators against scipy, exact models give zero error, domain exits are detected."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lipfit.domain import Box
from lipfit.integrate import dopri5, rk4
from lipfit.simulate import simulate
from lipfit.system_library import lorenz_field, paper_field, pendulum_field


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


def test_simulate_cli(cli, tmp_path, paper_data):
    from lipfit.artifacts import read_dataset
    from lipfit.fitting import fit
    from lipfit.model import write_model

    ds, _ = read_dataset(str(paper_data))
    m = tmp_path / "k.h5"
    write_model(str(m), fit(ds, "mcshane"), {})
    out = tmp_path / "traj.h5"
    r = cli("simulate", str(m), "--n", "5", "--t-final", "1", "--dt", "0.05", "-o", str(out), "--json",
            "--plot", str(tmp_path / "figs" / "k"))
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["n"] == 5 and len(s["t"]) == len(s["mse"]) == 21 and s["mse"][0] == 0.0
    assert (tmp_path / "figs" / "k_error.png").exists() and (tmp_path / "figs" / "k_field_high.png").exists()
    r = cli("info", str(out), "--json")
    assert json.loads(r.stdout)["format"] == "lipfit.trajectories"
