"""Covering radius brackets, error bounds that hold, pointwise bars, planning."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lipfit.bounds.covering import covering_radius, voronoi_covering_radius, weighted_covering
from lipfit.bounds.stage import bound_model, plan_samples, pointwise_bound, probable_covering_radius
from lipfit.data.dataset import make_dataset
from lipfit.data.sampling import plan_sample, sample
from lipfit.domain import Box
from lipfit.fitting.stage import fit
from lipfit.systems.registry import evaluate, registered_systems


@settings(max_examples=15, deadline=None)
@given(st.integers(3, 200), st.integers(1, 3), st.integers(0, 10_000))
def test_bracket_contains_the_exact_voronoi_value(n, dim, seed):
    rng = np.random.default_rng(seed)
    box = Box.from_arrays(np.zeros(dim), 1 + rng.random(dim) * 3)
    x = box.lo + rng.random((n, dim)) * box.widths
    br = covering_radius(x, box, tolerance=1e-4)
    exact = voronoi_covering_radius(x, box) if dim > 1 else None
    if exact is None:  # 1-D: exact by sorting
        s = np.sort(x[:, 0])
        exact = max(s[0] - box.lo[0], box.hi[0] - s[-1], *(np.diff(s) / 2))
    assert br.lower <= exact * (1 + 1e-12) and exact <= br.upper * (1 + 1e-12)
    assert br.relative_gap <= 1e-4 + 1e-12


def test_bracket_in_five_dimensions_is_above_monte_carlo():
    rng = np.random.default_rng(0)
    box = Box.from_arrays(np.zeros(5), np.ones(5))
    x = rng.random((300, 5))
    br = covering_radius(x, box, tolerance=1e-2)
    from scipy.spatial import cKDTree

    mc = cKDTree(x).query(rng.random((200000, 5)))[0].max()
    assert mc <= br.upper and br.lower <= br.upper


def test_weighted_form_against_dense_points():
    rng = np.random.default_rng(1)
    box = Box.from_arrays([0, 0], [2, 1])
    x = rng.random((50, 2)) * [2, 1]
    r = rng.random(50) * 0.1
    br = weighted_covering(x, box, 3.0, r, 1e-4)
    dense = np.stack(np.meshgrid(np.linspace(0, 2, 401), np.linspace(0, 1, 201)), -1).reshape(-1, 2)
    phi = (3.0 * np.linalg.norm(dense[:, None] - x[None], axis=2) + r).min(axis=1)
    assert phi.max() <= br.upper * (1 + 1e-12) and br.lower <= br.upper


@pytest.mark.parametrize("system,method,noise", [("paper", "kirszbraun", 0.0), ("pendulum", "kirszbraun", 0.05),
                                                 ("sine", "midpoint", 0.0), ("norm", "mcshane", 0.02),
                                                 ("linear", "lstsq", 0.0)])
def test_bound_is_never_below_the_observed_error(system, method, noise):
    s = registered_systems()[system]
    ds = sample(plan_sample(None, system, False, None, 80, "uniform", noise, 0))
    rec = fit(ds, method)
    b = bound_model(rec, check=True)
    assert b["l_g_source"] == "system" and b["certified"]
    assert b["check"]["observed_sup_error"] <= b["sup_error_bound_tight"] <= b["sup_error_bound"] * (1 + 1e-12)
    assert b["covering_radius"]["lower"] <= b["covering_radius"]["upper"]
    data = b["sup_error_bound_data"]
    assert b["check"]["observed_sup_error"] <= data["upper"] <= b["sup_error_bound_tight"] * (1 + 1e-12)
    doc = json.loads(json.dumps(b.to_json()))
    assert doc["sup_error_bound"] == b.sup_error_bound and doc["l_g"] == b.l_g == b.generator["l_g"]
    assert b.sup_error_bound_best == min(b.sup_error_bound, data["upper"], b["sup_error_bound_tight"])
    # the pointwise bound holds at every test point
    from lipfit.fitting.backend import load_predictor

    pred = load_predictor(rec)
    rng = np.random.default_rng(2)
    q = s.domain.lo + rng.random((3000, s.domain.dim)) * s.domain.widths
    r = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    bar = pointwise_bound(q, ds.x, r, b["l_f"] + b["l_g"], ds.noise_bound)
    err = np.linalg.norm(pred.predict(q) - evaluate(s, q), axis=1)
    assert np.all(err <= bar)
    # the data-driven bar b(x) holds too, is never above Lemma 1's, and the maximum over these
    # points of the bar the sup bounds (b, or for one output the lesser of b and the envelope
    # bar) is below the certified maximum over D
    from lipfit.bounds.data_bound import pointwise_bars, pointwise_data_bound

    b_q = pointwise_data_bound(q, pred.predict(q), ds.x, ds.y, b["l_g"], ds.noise_bound)
    assert np.all(err <= b_q) and np.all(b_q <= bar * (1 + 1e-12))
    bounded = pointwise_bars(q, pred.predict(q), ds.x, ds.y, b["l_g"], ds.noise_bound) if ds.n_out == 1 else b_q
    assert np.all(err <= bounded) and bounded.max() <= data["upper"]


def test_uncertified_cases():
    ds = sample(plan_sample(None, "vanderpol", False, None, 40, "uniform", None, 0))
    b = bound_model(fit(ds, "kirszbraun"))
    assert b["l_g_source"] == "estimated" and not b["certified"]
    rng = np.random.default_rng(0)
    x = rng.random((30, 2))
    own = make_dataset(x, np.sin(x), Box.from_arrays([0, 0], [1, 1]))
    b = bound_model(fit(own, "kirszbraun"))
    assert b["l_g_source"] == "data" and not b["certified"] and "not certified" in b["l_g_note"]
    # no noise bound was given with these data: the bound rests on an assumed 0
    b = bound_model(fit(own, "kirszbraun"), lg=2.0)
    assert b["l_g_source"] == "user" and not b["certified"] and "assuming noise 0" in b["reason"]
    assert b["noise_source"] == "defaulted"
    given = make_dataset(x, np.sin(x), Box.from_arrays([0, 0], [1, 1]), noise_bound=0.0)
    b = bound_model(fit(given, "kirszbraun"), lg=2.0)
    assert b["l_g_source"] == "user" and b["certified"] and b["noise_source"] == "given"


def test_probable_covering_radius_fails_at_most_at_rate_delta():
    """Monte Carlo over 300 draws: the cover h_delta for N i.i.d. uniform points is exceeded by
    the true covering radius (its certified bracket) in at most a fraction delta of the draws.
    The same check rejects half of h_delta, so it has the power to catch a formula too small."""
    box = Box.from_arrays([0.0, 0.0], [1.0, 2.0])
    n, delta, trials = 200, 0.2, 300
    h = probable_covering_radius(box, n, delta).covering_radius
    rng = np.random.default_rng(7)
    fails = halves = 0
    for _ in range(trials):
        x = box.lo + rng.random((n, 2)) * box.widths
        br = covering_radius(x, box, tolerance=1e-3)
        fails += br.upper > h      # counts undecided draws as failures too
        halves += br.lower > h / 2  # certainly above half the bound
    sd = np.sqrt(trials * delta * (1 - delta))
    assert fails <= delta * trials + 3 * sd
    assert halves > delta * trials + 3 * sd


def test_probability_and_plan():
    box = Box.from_arrays([-2, -10, -2], [2, 10, 2])
    p = probable_covering_radius(box, 527, 0.05)
    cells = np.prod(p.grid)
    assert cells * (1 - 1 / cells) ** 527 <= 0.05
    assert p.covering_radius == pytest.approx(np.sqrt(((box.widths / p.grid) ** 2).sum()))
    assert p.to_json()["n_uniform"] == 527 and p["covering_radius"] == p.covering_radius
    plan = plan_samples(box, 10.0, 5.0, 0.05)
    assert plan.covering_radius * 10 <= 5.0
    smaller = probable_covering_radius(box, plan.n - 1, 0.05).covering_radius
    assert smaller * 10 > 5.0


def test_bound_cli(cli, paper_data, tmp_path):
    from lipfit.data.dataset import read_dataset
    from lipfit.fitting.record import write_model

    ds, _ = read_dataset(str(paper_data))
    m = tmp_path / "k.h5"
    write_model(str(m), fit(ds, "kirszbraun"), {})
    r = cli("bound", str(m), "--check", "--json")
    assert r.exit_code == 0, r.stderr
    b = json.loads(r.stdout)
    for key in ("covering_radius", "l_f", "l_g", "l_g_source", "certified", "noise", "train_residual",
                "sup_error_bound", "probability", "check"):
        assert key in b
    assert abs(b["l_g"] - 5.284732) < 1e-6 and b["l_g_source"] == "system"
    assert b["check"]["observed_sup_error"] <= b["sup_error_bound"]
    r = cli("bound", str(m), "--plan", "--target", "20", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["plan"]["n"] > 0
    pts = tmp_path / "pts.csv"
    pts.write_text("x1,x2,x3\n0,0,0\n1,5,-1\n3,0,0\n")  # the last row lies outside D
    out = tmp_path / "pred.csv"
    r = cli("predict", str(m), str(pts), "--with-bound", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    lines = out.read_text().strip().splitlines()
    assert lines[0] == "x1,x2,x3,y1,y2,y3,bound,certified" and len(lines) == 4
    assert [ln.split(",")[-1] for ln in lines[1:]] == ["1", "1", "0"]
    assert "2 of 3 certified" in r.stderr and "outside D" in r.stderr
    r = cli("predict", str(m), str(pts), "--with-bound", "--lg", "6", "--lg-global", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    assert [ln.split(",")[-1] for ln in out.read_text().strip().splitlines()[1:]] == ["1", "1", "1"]
    r = cli("predict", str(m), str(pts), "--with-bound", "--lg-global")
    assert r.exit_code == 2 and "--lg-global" in r.stderr
    r = cli("predict", str(m), str(pts), "-o", str(tmp_path / "p.npy"), "--with-bound")
    assert r.exit_code == 0 and np.load(tmp_path / "p.npy").shape == (3, 3)
    assert np.load(tmp_path / "p.bound.npy").shape == (3,)
    assert np.load(tmp_path / "p.certified.npy").tolist() == [True, True, False]


def test_contraction_metric_is_verified_and_bounds_perturbed_trajectories():
    from lipfit.bounds.contraction import contraction_metric
    from lipfit.dynamics.integrators import rk4
    from lipfit.systems.library import paper_field, paper_jacobian

    box = registered_systems()["paper"].domain
    c = contraction_metric(paper_jacobian, box)
    assert c is not None and c.gain < 30
    rng = np.random.default_rng(0)
    pts = box.lo + rng.random((2000, 3)) * box.widths
    for j in paper_jacobian(pts):
        s = j.T @ c.metric + c.metric @ j + 2 * c.rate * c.metric
        assert np.linalg.eigvalsh(s).max() <= 1e-9
    delta = 0.01
    u = delta * np.array([0.6, 0.0, -0.8])
    x0 = box.lo + (0.25 + 0.5 * rng.random((50, 3))) * box.widths
    t = np.linspace(0, 10, 101)
    a = rk4(paper_field, x0, 10.0, 0.01, t).x
    b = rk4(lambda x: paper_field(x) + u, x0, 10.0, 0.01, t).x
    assert np.all(box.contains(b.reshape(-1, 3)))
    err = np.linalg.norm(a - b, axis=2).max(axis=1)
    assert np.all(err <= delta * c.curve(t) + 1e-12)


def test_rates_at_or_above_the_vertex_jacobians_decay_are_never_verified():
    from lipfit.bounds.contraction import _best_metric, contraction_metric
    from lipfit.systems.library import paper_jacobian

    box = registered_systems()["paper"].domain
    jacs = paper_jacobian(box.vertices())
    decay = -max(np.linalg.eigvals(j).real.max() for j in jacs)
    c = contraction_metric(paper_jacobian, box)
    assert 0 < c.rate < decay
    assert _best_metric(jacs, decay) is None and _best_metric(jacs, 1.2 * decay) is None  # the search cannot succeed
    for name in ("lorenz", "linear"):  # an unstable vertex Jacobian: no rate is searched
        s = registered_systems()[name]
        assert max(np.linalg.eigvals(j).real.max() for j in s.jacobian(s.domain.vertices())) > 0
        assert contraction_metric(s.jacobian, s.domain) is None


def test_contraction_constraint_gradients_match_finite_differences():
    from scipy.optimize import approx_fprime

    from lipfit.bounds.contraction import _eigen_constraint, _Identity, _Lyapunov
    from lipfit.systems.library import paper_jacobian

    iu = np.triu_indices(3)
    rng = np.random.default_rng(3)
    a = rng.standard_normal((3, 3))
    v = np.append((a @ a.T + np.eye(3))[iu], 5.0)  # a P with simple eigenvalues, and t
    j = paper_jacobian(np.array([[3.0, 8.0, 1.5]]))[0]
    for lin, sign, t_coeff in [(_Identity(), 1.0, 0.0), (_Identity(), -1.0, 1.0), (_Lyapunov(j, 0.5), -1.0, -1e-9)]:
        con = _eigen_constraint(lin, sign, t_coeff, 0.3, iu)
        fd = approx_fprime(v, con["fun"], 1e-7)
        assert np.allclose(con["jac"](v), fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


@pytest.mark.parametrize("lg", [0.3, 4.0, 80.0])
def test_the_pointwise_data_bound_with_a_kd_tree_equals_the_all_points_minimum(lg, monkeypatch):
    from lipfit.bounds import data_bound

    rng = np.random.default_rng(int(lg * 10))
    x = rng.uniform(-1, 1, (3000, 3))
    y = np.sin(2 * x[:, :2]) + rng.normal(scale=0.2, size=(3000, 2))
    q = np.vstack([rng.uniform(-1.5, 1.5, (1500, 3)), x[:50]])
    fq = np.sin(2 * q[:, :2]) + rng.normal(scale=0.3, size=(q.shape[0], 2))
    tree = data_bound.pointwise_data_bound(q, fq, x, y, lg, 0.05)
    monkeypatch.setattr(data_bound, "TREE_ABOVE", 10**9)
    assert np.array_equal(tree, data_bound.pointwise_data_bound(q, fq, x, y, lg, 0.05))
