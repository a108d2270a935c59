"""Input metrics ||diag(w) x||_p: distances, conversions, every stage's certificate in the metric
checked against brute force and dense sampling, and the files, CLI and estimator around them."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lipfit
from lipfit.bounds.covering import covering_radius
from lipfit.bounds.data_bound import pointwise_data_bound
from lipfit.bounds.stage import simulation_bounds
from lipfit.data.lipdata import lipschitz_data, lipschitz_data_reference
from lipfit.domain import Box
from lipfit.errors import UsageError
from lipfit.exact.cones import ConeEnvelope, upper_bruteforce
from lipfit.metric import Metric

from tests.helpers import edit_h5, metric_distance, pair_slopes, random_data

METRICS = [Metric("l1"), Metric("linf"), Metric("l2", (0.5, 2.0, 1.5)), Metric("l1", (3.0, 0.2, 1.0)),
           Metric("linf", (0.7, 1.3, 4.0))]
IDS = ["l1", "linf", "wl2", "wl1", "wlinf"]


def _box(n: int = 3) -> Box:
    return Box.from_arrays([-1.0] * n, [1.0] * n)


# --- the metric itself ----------------------------------------------------------------------------
@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_distances_and_conversions(m):
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((500, 3)), rng.standard_normal((500, 3))
    assert np.allclose(m.dist(a, b), metric_distance(m, a, b), rtol=1e-14)
    v = rng.standard_normal((20000, 3))
    l2, mv = np.linalg.norm(v, axis=1), metric_distance(m, v, 0 * v)
    # ||I||_{2 -> M} and ||I||_{M -> 2}: never exceeded, and nearly attained by random directions
    assert (mv / l2).max() <= m.from_l2(3) and (mv / l2).max() >= 0.9 * m.from_l2(3)
    assert (l2 / mv).max() <= m.to_l2(3) and (l2 / mv).max() >= 0.9 * m.to_l2(3)


@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_per_input_constants_convert_exactly(m):
    """sum_j l_j |dx_j| <= L ||dx|| always, with equality in the worst direction: L is the least."""
    l = np.array([2.0, 0.0, 0.5])
    L = m.lipschitz_of_per_input(l)
    rng = np.random.default_rng(1)
    dx = rng.standard_normal((20000, 3))
    assert ((np.abs(dx) * l).sum(1) <= L * metric_distance(m, dx, 0 * dx) * (1 + 1e-12)).all()
    w = m.w(3)
    worst = {"l1": np.eye(3)[np.argmax(l / w)], "l2": l / w**2, "linf": 1 / w}[m.name]
    assert (np.abs(worst) * l).sum() == pytest.approx(L * metric_distance(m, worst, 0 * worst), rel=1e-12)


def test_weights_must_be_positive_and_match_the_inputs():
    with pytest.raises(UsageError, match="> 0"):
        Metric("l1", (1.0, 0.0))
    with pytest.raises(UsageError, match="one per input"):
        Metric("l1", (1.0, 2.0)).w(3)
    with pytest.raises(UsageError, match="valid choices"):
        Metric("l3")


# --- exact geometry in the metric -------------------------------------------------------------------
@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_ldata_branch_and_bound_equals_reference(m):
    rng = np.random.default_rng(2)
    x, y = random_data(rng, 3000, 3, 2, "smooth")
    fast, ref = lipschitz_data(x, y, metric=m), lipschitz_data_reference(x, y, metric=m)
    assert fast.method == "branch-and-bound" and fast.value == ref.value


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 40), st.sampled_from(range(len(METRICS))), st.integers(0, 10_000))
def test_ldata_matches_brute_force(n, k, seed):
    m = METRICS[k]
    rng = np.random.default_rng(seed)
    x, y = random_data(rng, n, 3, 2)
    brute = max(np.linalg.norm(y[i] - y[j]) / metric_distance(m, x[i], x[j]) for i, j in itertools.combinations(range(n), 2))
    assert lipschitz_data(x, y, metric=m).value == pytest.approx(brute, rel=1e-13)


@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_cone_envelopes_equal_brute_force(m):
    rng = np.random.default_rng(3)
    x, y = random_data(rng, 3000, 3, 1, "smooth")
    L = lipschitz_data(x, y, metric=m).value
    q = rng.uniform(-1.2, 1.2, (700, 3))
    env = ConeEnvelope(x, y[:, 0], L, metric=m)
    assert np.array_equal(env.upper(q), upper_bruteforce(x, y[:, 0], L, q, metric=m))


@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_covering_radius_bracket_holds(m):
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (60, 3))
    h = covering_radius(x, _box(), 1e-3, metric=m)
    dense = np.vstack([rng.uniform(-1, 1, (200_000 - 8, 3)), _box().vertices()])
    seen = max(metric_distance(m, dense[s:s + 20000, None, :], x[None]).min(axis=1).max() for s in range(0, 200_000, 20000))
    at = metric_distance(m, np.asarray(h.argmax)[None, None, :], x[None]).min()
    assert at == pytest.approx(h.lower, rel=1e-12) and seen <= h.upper


@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_pointwise_data_bound_tree_equals_all_pairs(m):
    rng = np.random.default_rng(5)
    x, y = random_data(rng, 2500, 3, 2, "smooth")
    q = rng.uniform(-1, 1, (300, 3))
    fq = np.sin(q[:, :2])
    fast = pointwise_data_bound(q, fq, x, y, 1.7, 0.01, m)
    d = metric_distance(m, q[:, None, :], x[None])
    brute = (np.linalg.norm(fq[:, None] - y[None], axis=2) + 1.7 * d + 0.01).min(axis=1)
    assert np.all(fast >= brute) and np.allclose(fast, brute, rtol=1e-12)


def test_gronwall_curve_in_a_metric_bounds_a_linear_system():
    """f(x) = A x learned, g(x) = A x + c true: ||x_f(t) - x_g(t)||_2 stays under the curve whose
    l_f is A's operator norm in the metric (weighted l1: columns' weighted norms)."""
    m = Metric("l1", (2.0, 0.5))
    a = np.array([[0.3, -1.0], [0.8, 0.1]])
    c = np.array([0.05, -0.02])
    l_f = float(np.linalg.norm(a / m.w(2), axis=0).max()) * 1.000001  # ||A diag(1/w)||_{1 -> 2}
    t = np.linspace(0, 3, 301)
    from scipy.linalg import expm
    exact = [np.linalg.norm(np.linalg.solve(a, (expm(a * s) - np.eye(2)) @ c)) for s in t]
    curve = simulation_bounds(float(np.linalg.norm(c)), l_f, t, metric=m, dim=2)["curves"]["gronwall"]["values"]
    assert np.all(np.asarray(exact) <= curve)


# --- every backend certified in the metric ----------------------------------------------------------
@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (150, 3))
    y = np.c_[np.sin(2 * x[:, 0]) + 0.3 * x[:, 1], np.cos(x[:, 2]) * x[:, 0]]
    return lipfit.from_arrays(x, y, domain=_box())


@pytest.mark.parametrize("method", ["mcshane", "whitney", "midpoint"])
@pytest.mark.parametrize("m", METRICS, ids=IDS)
def test_extension_certificates_hold_in_the_metric(data, method, m):
    model = lipfit.fit(data, method, metric=m.name, input_weights=",".join(map(str, m.w(3))) if m.weights else "none")
    assert model.record.dataset.metric == m
    cert = model.certified_lipschitz
    assert pair_slopes(model.predict, m, np.random.default_rng(7)) <= cert
    assert model.record.dataset.lipschitz_data == lipschitz_data(data.x, data.y, metric=m).value
    assert np.allclose(model.predict(data.x), data.y, atol=1e-12)  # still an interpolant


def test_kirszbraun_in_weighted_l2(data):
    m = Metric("l2", (0.5, 2.0, 1.5))
    model = lipfit.fit(data, "kirszbraun", input_weights="0.5,2,1.5")
    assert pair_slopes(model.predict, m, np.random.default_rng(8), n=600) <= model.certified_lipschitz
    assert np.allclose(model.predict(data.x), data.y, atol=1e-7)
    with pytest.raises(UsageError, match="Hilbert"):
        lipfit.fit(data, "kirszbraun", metric="linf")


# --- bounds, bars and the per-input l_g ------------------------------------------------------------
def _sensitive(x: np.ndarray) -> np.ndarray:
    """|g(x) - g(x')| <= 3 |dx_1| + 0.5 |dx_2|: the other inputs do nothing."""
    return (3 * np.sin(x[:, 0]) + 0.5 * x[:, 1])[:, None]


LG = (3.0, 0.5, 0.0, 0.0)


@pytest.fixture(scope="module")
def irrelevant():
    rng = np.random.default_rng(10)
    x = rng.uniform(-1, 1, (400, 4))
    return lipfit.from_arrays(x, _sensitive(x), domain=_box(4), noise_bound=0.0), rng.uniform(-1, 1, (2000, 4))


def test_a_scalar_lg_is_euclidean_and_converted_to_the_models_metric(irrelevant):
    ds, q = irrelevant
    model = lipfit.fit(ds, "midpoint", metric="l1", input_weights="3,0.5,0.01,0.01")
    l2_true = float(np.hypot(3, 0.5)) * (1 + 1e-12)  # g's constant in the Euclidean norm of the raw inputs
    _, b_vec, c_vec = model.predict(q, return_bound=True, lg=LG)
    _, b_sca, c_sca = model.predict(q, return_bound=True, lg=l2_true)
    assert c_vec.all() and c_sca.all()
    # per-input constants say more than one Euclidean constant: never wider bars
    assert np.all(b_vec <= b_sca) and np.median(b_vec) < np.median(b_sca)
    truth = _sensitive(q)[:, 0]
    assert np.all(np.abs(model.predict(q)[:, 0] - truth) <= b_sca)
    doc = model.bound(lg=l2_true, tolerance=0.05)
    m = Metric("l1", (3, 0.5, 0.01, 0.01))
    assert doc["l_g_norm"] == "weighted l1" and doc["l_g"] >= l2_true * m.to_l2(4) * (1 - 1e-15)


def test_per_input_bars_hold_and_are_narrower_than_isotropic(irrelevant):
    ds, q = irrelevant
    truth = _sensitive(q)
    iso = lipfit.fit(ds, "midpoint")
    weighted = lipfit.fit(ds, "midpoint", metric="l1", input_weights="3,0.5,0.01,0.01")
    y_w, b_w, c_w = weighted.predict(q, return_bound=True, lg=LG)
    l2_true = float(np.hypot(3, 0.5))  # the Euclidean constant of g
    y_i, b_i, c_i = iso.predict(q, return_bound=True, lg=l2_true * (1 + 1e-12))
    assert c_w.all() and c_i.all()
    assert np.all(np.abs(y_w - truth)[:, 0] <= b_w) and np.all(np.abs(y_i - truth)[:, 0] <= b_i)
    assert np.median(b_w) * 2 <= np.median(b_i)


def test_bound_holds_in_a_weighted_metric():
    ds = lipfit.sample(n=300, domain="examples/box.yaml", seed=0)
    model = lipfit.fit(ds, "midpoint", metric="linf", input_weights="std")
    b = model.bound(check=True)
    assert b["metric"]["label"] == "weighted linf"
    assert b["check"]["observed_sup_error"] <= b["sup_error_bound_best"]
    assert b["check"]["observed_sup_error"] <= b["sup_error_bound"]


def test_lg_estimate_per_metric(irrelevant):
    ds, _ = irrelevant
    l1 = lipfit.fit(ds, "midpoint", metric="l1", input_weights="3,0.5,0.01,0.01").bound(lg="estimate", tolerance=0.05)
    assert l1["l_g_source"] == "estimated"
    # the certified lower bound in weighted l1 never exceeds the true constant there (max_j l_j / w_j = 1)
    assert l1["l_g_lower"]["value"] <= 1.0 + 1e-12


# --- input weights by cross-validation --------------------------------------------------------------
def test_auto_weights_find_the_irrelevant_inputs(irrelevant):
    ds, q = irrelevant
    model = lipfit.fit(ds, "midpoint", metric="l1", input_weights="auto", cv=4, seed=1)
    found = model.record.config["input_weights_auto"]
    w = np.asarray(found["chosen"])
    assert w[0] > 5 * max(w[2], w[3]) and w[1] > 2 * max(w[2], w[3])
    assert found["cv_mse"] == min(found["curve"]["cv_mse"])
    assert np.asarray(model.record.dataset.metric.weights) == pytest.approx(w)
    iso = lipfit.fit(ds, "midpoint")
    err = lambda mdl: float(((mdl.predict(q) - _sensitive(q)) ** 2).mean())  # noqa: E731
    assert err(model) < err(iso)


# --- files and the estimator ------------------------------------------------------------------------
def test_metric_round_trips_and_old_files_read_as_l2(data, tmp_path):
    model = lipfit.fit(data, "midpoint", metric="l1", input_weights="std")
    path = tmp_path / "m.h5"
    model.save(str(path))
    back = lipfit.load(str(path))
    assert back.record.dataset.metric == model.record.dataset.metric
    assert back.certified_lipschitz == model.certified_lipschitz
    plain = lipfit.fit(data, "midpoint")
    old = tmp_path / "old.h5"
    plain.save(str(old))
    with edit_h5(old) as f:  # as written before metrics were recorded
        del f["dataset"].attrs["metric"]
    assert lipfit.load(str(old)).record.dataset.metric == Metric()


def test_estimator_takes_metric_weights_and_vector_lg(irrelevant):
    pytest.importorskip("sklearn")
    from sklearn.model_selection import GridSearchCV

    from lipfit.sklearn import LipschitzRegressor

    ds, q = irrelevant
    est = LipschitzRegressor("midpoint", metric="l1", input_weights=[3, 0.5, 0.01, 0.01], lg=LG, domain=_box(4),
                             noise_bound=0.0).fit(ds.x, ds.y[:, 0])
    y, bound, certified = est.predict(q, return_bound=True)
    assert certified.all() and np.all(np.abs(y - _sensitive(q)[:, 0]) <= bound)
    grid = GridSearchCV(LipschitzRegressor("midpoint", input_weights="std"), {"metric": ["l2", "l1", "linf"]}, cv=3)
    grid.fit(ds.x, ds.y[:, 0])
    assert grid.best_params_["metric"] in ("l2", "l1", "linf")


def test_column_sums_and_maxima_are_numpys_bit_for_bit():
    """The column loops of the short last axis give numpy's own reductions exactly."""
    from lipfit.metric import l2_rows, last_axis_max, last_axis_sum

    rng = np.random.default_rng(8)
    for n in range(1, 9):
        for shape in ((5000, n), (300, 7, n), (n,)):
            a = np.abs(rng.normal(size=shape)) * 10.0 ** rng.integers(-8, 8, shape)
            assert np.array_equal(last_axis_sum(a), a.sum(axis=-1))
            assert np.array_equal(last_axis_max(a), a.max(axis=-1, initial=0.0))
            assert np.array_equal(last_axis_sum(a * a), (a * a).sum(axis=-1))
            signed = a * rng.choice([-1.0, 1.0], shape)
            assert np.array_equal(l2_rows(signed), np.linalg.norm(signed, axis=-1))
            assert type(last_axis_sum(a)) is type(a.sum(axis=-1))  # a scalar for one row, as numpy gives
