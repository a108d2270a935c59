"""No number labelled certified on a premise that the data or the domain refute.

Each test reproduces a case where a number was labelled *certified* although it was wrong or
rested on a premise lipfit could see was false, and checks the number now either holds (against
the truth, by dense evaluation) or is labelled not certified with the reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lipfit
from lipfit.data.chords import chord_samples
from lipfit.data.trajectories import Measured
from lipfit.systems.registry import registered_systems


# --- 1. second-order bars outside D ------------------------------------------------------------
def _bent(x: np.ndarray) -> np.ndarray:
    """Curvature <= 0.027 on [0, 1], 20 near x = 1.2; 2-Lipschitz everywhere."""
    return np.log(np.cosh(20 * (x - 1.2))) / 20 + (x - 1.2)


@pytest.fixture(scope="module")
def bent_model():
    x = np.linspace(0, 1, 21)[:, None]
    ds = lipfit.from_arrays(x, _bent(x), domain={"bounds": {"x": [0, 1]}}, noise_bound=0.0)
    return lipfit.fit(ds, "midpoint")


def test_second_order_bars_outside_d_fall_back_to_first_order(bent_model):
    from lipfit.predict.stage import predict_with_bound

    q = np.array([[0.37], [0.81], [1.3], [1.6], [2.0]])
    res = predict_with_bound(bent_model.record, q, True, 2.0, lg_global=True, hessian_bound=0.03)
    truth = _bent(q)[:, 0]
    err = np.abs(res.y[:, 0] - truth)
    assert np.all(err <= res.bound), (err, res.bound)
    assert res.certified_rows.all()
    assert list(res.order[2:]) == [1, 1, 1]  # M holds on D only: first-order bars outside
    assert res.order[0] == 2 and res.order[1] == 2  # inside D the curvature bar is tighter
    declared = predict_with_bound(bent_model.record, q, True, 2.0, lg_global=True, hessian_bound=0.03,
                                  hessian_global=True)
    assert declared.order[2] == 2  # the user's declaration is taken (and is false here)


def test_predict_cli_writes_which_bar_each_row_carries(bent_model, cli, tmp_path):
    model = tmp_path / "bent.h5"
    bent_model.save(str(model))
    pts = tmp_path / "q.csv"
    pts.write_text("x\n0.37\n1.6\n")
    r = cli("predict", str(model), str(pts), "--with-bound", "--lg", "2", "--lg-global", "--hessian-bound", "0.03")
    assert r.exit_code == 0, r.stderr
    header, *rows = [line.split(",") for line in r.stdout.strip().splitlines()]
    assert header[-1] == "order" and [row[-1] for row in rows] == ["2", "1"]
    bad = cli("predict", str(model), str(pts), "--with-bound", "--hessian-global")
    assert bad.exit_code == 2 and "--hessian-bound M" in bad.stderr


# --- 2. an l_g (or M) the data refute ----------------------------------------------------------
@pytest.fixture(scope="module")
def half_slope():
    x = np.linspace(0, 1, 21)[:, None]
    return lipfit.fit(lipfit.from_arrays(x, 0.5 * x, noise_bound=0.0), "midpoint")


def test_an_lg_below_l_data_is_refuted_everywhere_it_enters(half_slope, tmp_path):
    reason = "l_g = 0.1 is below L_data = 0.5, which the data prove"
    nxt = lipfit.next_points(half_slope, k=3, lg=0.1)
    assert nxt.sup_before["certified"] is False and reason in nxt.sup_before["not_certified_because"]
    b = half_slope.bound(lg=0.1, tolerance=0.05)
    assert b["certified"] is False and b["l_g_refuted"] == reason
    assert b["probability"] is None or b["probability"]["certified"] is False
    _, _, certified = half_slope.predict(np.array([[0.3], [0.7]]), return_bound=True, lg=0.1)
    assert not certified.any()
    ok = half_slope.bound(lg=0.5, tolerance=0.05)  # the true constant itself is not refuted
    assert ok["l_g_refuted"] is None and ok["certified"]


def test_a_per_input_lg_the_data_refute_is_refuted(half_slope):
    b = half_slope.bound(lg="0.2", tolerance=0.05)
    assert not b["certified"] and "below L_data" in b["l_g_refuted"]


def test_with_noise_only_the_noise_corrected_lower_bound_refutes():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, (80, 1))
    eps = 0.01
    y = 2 * x + rng.uniform(-eps, eps, x.shape)
    model = lipfit.fit(lipfit.from_arrays(x, y, noise_bound=eps), "midpoint", eps=eps)
    ds = model.record.dataset
    from lipfit.bounds.lg_estimate import data_lower_bound

    low = data_lower_bound(ds).value
    assert low <= 2.0 < ds.lipschitz_data  # the truth's constant 2 lies between
    assert model.bound(lg=2.0, tolerance=0.05)["l_g_refuted"] is None
    refuted = model.bound(lg=0.9 * low, tolerance=0.05)
    assert not refuted["certified"] and "under their noise bound" in refuted["l_g_refuted"]


def test_a_curvature_bound_the_data_refute_is_not_certified(bent_model):
    from lipfit.predict.stage import predict_with_bound

    res = predict_with_bound(bent_model.record, np.array([[0.5]]), True, 2.0, hessian_bound=1e-6)
    assert not res.certified and "the data imply M >=" in res.reason
    assert not res.certified_rows.any()


def test_adaptive_sampling_with_a_refuted_lg_is_not_certified_and_stops():
    ds = lipfit.sample(domain="examples/box.yaml", adaptive=True, target=1.0, lg=0.01, generator="paper", seed=0,
                       max_n=200)
    info = ds.design["adaptive"]
    assert info["target_reached"] is False and len(info["history"]) == 1
    assert info["history"][-1]["certified"] is False
    assert "refuted" in info["not_reached_because"] and "l_g = 0.01 is below L_data" in info["not_reached_because"]


# --- 3. next: a prediction is never certified ---------------------------------------------------
def test_next_labels_its_sup_after_a_prediction(half_slope, cli, tmp_path):
    model = tmp_path / "half.h5"
    half_slope.save(str(model))
    r = cli("next", str(model), "--k", "2", "--lg", "0.5", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["sup_after"]["certified"] is False and "prediction" in out["sup_after"]["not_certified_because"]
    assert out["sup_before"]["certified"] is True
    assert "certified sup" in r.stderr and "predicted sup" in r.stderr
    refuted = cli("next", str(model), "--k", "2", "--lg", "0.1")
    assert refuted.exit_code == 0 and "certified sup" not in refuted.stderr and "NOT certified" in refuted.stderr


# --- 4. sample --adaptive: the target is reached only by a certified bound ----------------------
def test_adaptive_target_needs_a_certified_bound(cli, tmp_path):
    out = tmp_path / "est.h5"
    r = cli("sample", "--adaptive", "--target", "1000", "--generator", "paper", "--lg", "estimate", "--seed", "1",
            "-o", str(out))
    assert r.exit_code == 0, r.stderr
    from lipfit.data.dataset import read_dataset

    info = read_dataset(str(out))[0].design["adaptive"]
    assert info["history"][-1]["bound"] <= 1000 and info["history"][-1]["certified"] is False
    assert info["target_reached"] is False and "NOT certified" in info["not_reached_because"]
    assert "NOT reached" in r.stderr


# --- 5. probabilistic statements with a metric chosen from the same data -----------------------
def test_probability_with_data_chosen_weights_is_conditional():
    ds = lipfit.sample(n=120, domain="examples/box.yaml", seed=0)
    plain = lipfit.fit(ds, "midpoint").bound(tolerance=0.05, target=50.0)
    assert plain["probability"]["certified"] and plain["plan"]["certified"]
    for options in ({"input_weights": "std"}, {"input_weights": "auto", "cv": 3}):
        chosen = lipfit.fit(ds, "midpoint", **options).bound(tolerance=0.05, target=50.0)
        for part in (chosen["probability"], chosen["plan"]):
            assert part["certified"] is False and part["conditional"] is True
            assert "chosen from these same points" in part["not_certified_because"]
    given = lipfit.fit(ds, "midpoint", input_weights="1,0.2,1").bound(tolerance=0.05)
    assert given["probability"]["certified"] and not given["probability"]["conditional"]


# --- 6. trajectories: time stamps --------------------------------------------------------------
def test_a_time_stamp_budget_is_charged_and_holds_under_jitter():
    s = registered_systems()["pendulum"]
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(7)
    t = np.linspace(0, 4, 400)
    sol = solve_ivp(lambda _t, x: s.func(x[None, :])[0], (0, 4), [1.0, 0.5], t_eval=t, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    tau = 2e-3
    stamps = t + rng.uniform(-tau, tau, t.size)  # the clock's error; the states are exact at t
    lg = float(s.known_lipschitz(s.domain))
    exact = chord_samples([stamps], [sol.y.T], 0.0, lg, "auto")
    err = np.linalg.norm(exact.d - s.func(exact.x), axis=1)
    assert np.any(err > exact.eps)  # exact stamps assumed: the bound fails under jitter
    charged = chord_samples([stamps], [sol.y.T], 0.0, lg, "auto", time_error=tau)
    err = np.linalg.norm(charged.d - s.func(charged.x), axis=1)
    assert charged.x.shape[0] > 0.9 * t.size and np.all(err <= charged.eps)
    same = chord_samples([t], [sol.y.T], 0.0, lg, "auto", time_error=0.0)
    assert np.all(np.linalg.norm(same.d - s.func(same.x), axis=1) <= same.eps)


def test_the_time_stamp_premise_is_printed(tmp_path, cli):
    rows = ["time,x1,x2"] + [f"{t:.6f},{np.sin(t):.9f},{np.cos(t):.9f}" for t in np.linspace(0, 3, 200)]
    csv = tmp_path / "osc.csv"
    csv.write_text("\n".join(rows) + "\n")
    for extra, words in (([], "time stamps exact"), (["--time-error", "0.001"], "time stamps within 0.001")):
        out = tmp_path / f"d{len(extra)}.h5"
        r = cli("sample", "--from-trajectories", str(csv), "--noise", "1e-9", "--lg", "1", *extra, "-o", str(out))
        assert r.exit_code == 0, r.stderr
        b = lipfit.fit(str(out), "midpoint", eps="data").bound(tolerance=0.05)
        noise = next(a for a in b["assumptions"] if a["key"] == "noise")
        assert words in noise["detail"]


# --- 7 and 9. simulate --against ---------------------------------------------------------------
@pytest.fixture(scope="module")
def drift_model():
    """g = (1 + 0.01 x2, 0) sampled on D = [-1, 1]^2 (the field outside D is unknown)."""
    g = np.meshgrid(np.linspace(-1, 1, 6), np.linspace(-1, 1, 6))
    x = np.stack([g[0].ravel(), g[1].ravel()], axis=1)
    y = np.stack([1 + 0.01 * x[:, 1], 0 * x[:, 1]], axis=1)
    ds = lipfit.from_arrays(x, y, domain={"bounds": {"x1": [-1, 1], "x2": [-1, 1]}}, noise_bound=0.0)
    return lipfit.fit(ds, "midpoint")


def test_a_path_that_may_leave_d_between_samples_is_not_proven_inside(drift_model):
    """Measured every 5 s at the same state: a true path moving right at speed ~1 leaves D within
    0.1 s and (the field outside D being anything) may come back by the next sample.  The chords
    say 'standing still'; l_g on D and the data's speed there refute that."""
    from lipfit.dynamics.against import compare

    measured = Measured([np.array([0.0, 5.0, 10.0])], [np.array([[0.9, 0.0]] * 3)], ["loop"], ("x1", "x2"), "t")
    cmp = compare(drift_model.record, measured, delta=0.0, lg=0.02)
    inside = next(a for a in cmp.labels["assumptions"] if a["key"] == "true_in_D")
    assert inside["status"] == "unknown" and not cmp.labels["certified"]
    summary = cmp.summary()
    assert summary["comparison"].startswith("estimate") and summary["integration_error_estimate"] >= 0.0


def test_a_path_well_inside_d_is_proven_inside(drift_model):
    from lipfit.dynamics.against import compare

    t = np.linspace(0, 0.5, 26)
    states = np.stack([-0.4 + t, 0 * t], axis=1)  # the true path of g from (-0.4, 0)
    cmp = compare(drift_model.record, Measured([t], [states], ["run"], ("x1", "x2"), "t"), delta=1e-6, lg=0.02)
    assert cmp.labels["certified"], cmp.labels["not_certified_because"]
    assert all(r["bound_holds"] for r in cmp.summary()["trajectories"])


# --- 8. one convention for --lg ----------------------------------------------------------------
def test_every_lg_option_names_its_norm():
    import typer

    from lipfit.cli import app
    from lipfit.cli._common import LG_NORM

    group = typer.main.get_command(app)
    seen = 0
    for name, command in group.commands.items():
        for param in command.params:
            if param.name == "lg":
                assert LG_NORM in (param.help or ""), name
                seen += 1
    assert seen >= 5


def test_a_scalar_lg_is_converted_from_the_euclidean_norm():
    ds = lipfit.sample(n=100, domain="examples/box.yaml", seed=0)
    model = lipfit.fit(ds, "midpoint", metric="l1")
    b = model.bound(lg=6.0, tolerance=0.05)
    assert b["l_g_norm"] == "l1" and b["l_g"] >= 6.0  # ||v||_2 <= ||v||_1: the constant does not shrink
    assert "Euclidean norm of the raw inputs" in b["l_g_note"]


# --- 10. Kirszbraun in a weighted metric: the scaling's rounding --------------------------------
def test_weighted_kirszbraun_charges_the_scaling_rounding():
    from lipfit.exact.rigor import UNIT_ROUNDOFF

    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (60, 2))
    y = np.stack([np.sin(x[:, 0]), x[:, 1] ** 2], axis=1)
    model = lipfit.fit(lipfit.from_arrays(x, y, noise_bound=0.0), "kirszbraun", input_weights="3,0.5")
    pred = model.predictor
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    radius = float(np.hypot(3.0, 0.5))
    charged = pred.evaluation_error(lo, hi)
    qp_only = pred._kirszbraun.budget(radius)
    assert charged >= qp_only + pred._kirszbraun.L * UNIT_ROUNDOFF * radius
    plain = lipfit.fit(lipfit.from_arrays(x, y, noise_bound=0.0), "kirszbraun").predictor
    assert plain._scaling_error(radius) == 0.0  # no weights: no scaling, nothing to charge


def test_per_input_constants_are_checked_input_by_input():
    """g = x2 is 1-Lipschitz, so the scalar that (1, 0) converts to holds; the claim that g does
    not depend on x2 is what the data refute."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (50, 2))
    model = lipfit.fit(lipfit.from_arrays(x, x[:, 1:], noise_bound=0.0), "midpoint")
    b = model.bound(lg="1,0", tolerance=0.05)
    assert not b["certified"] and "per-input constants (1, 0)" in b["l_g_refuted"]
    assert model.bound(lg="0,1", tolerance=0.05)["l_g_refuted"] is None
