"""Second-order bars (--hessian-bound M): sharp on quadratics, never violated on smooth truths
with a known M (uniform, clustered and sliver data, noise, adversarial models, points outside the
hull, on vertices and on facets, collinear data), M bounded from below by the data, and the bars
reached from predict, bound and the Python API with their assumption."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lipfit
from lipfit.bounds.data_bound import pointwise_data_bound
from lipfit.bounds.second_order import WeightFinder, curvature, lower_bound, second_order_bars


def _bars(x, y, q, fq, m, noise, lg):
    weights = WeightFinder(x).weights(q, lambda r2: noise + 0.5 * m * r2)
    first = pointwise_data_bound(q, fq, x, y, lg, noise)
    return second_order_bars(q, fq, x, y, weights, m, noise, lg, first), first, weights


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_equality_on_quadratics_inside_the_hull(dim, sign):
    """g = ±(M/2)||x||^2 + affine: at a point inside the hull the piecewise-linear interpolant's
    error is exactly (M/2) sum_i w_i r_i^2, the bar's Taylor term (a factor-2 slip shows)."""
    rng = np.random.default_rng(dim)
    m = 2.5
    a = rng.normal(size=dim)
    x = rng.uniform(-1, 1, (120, dim))

    def g(z):
        return (sign * 0.5 * m * (z ** 2).sum(axis=1) + z @ a + 0.7)[:, None]

    q = rng.uniform(-0.4, 0.4, (400, dim))
    finder = WeightFinder(x)
    w = finder.weights(q, lambda r2: 0.5 * m * r2)
    inside = np.all(w.weight >= 0, axis=1)
    assert inside.mean() > 0.9
    fq = np.einsum("qk,qkm->qm", w.weight, g(x)[w.index])  # the piecewise-linear interpolant
    bar, _, _ = _bars(x, g(x), q, fq, m, 0.0, 2 * m + np.linalg.norm(a))
    err = np.abs(fq - g(q))[:, 0]
    assert np.all(bar >= err)
    assert np.max((bar - err)[inside]) <= 1e-12


def _sines(rng, dim: int, out: int, terms: int = 3):
    """g_k(x) = sum_t c sin(a.x + phi): ||D^2 g(z)[h, h]|| <= sqrt(sum_k (sum_t |c| |a|^2)^2) |h|^2."""
    c = rng.uniform(-1, 1, (out, terms))
    a = rng.normal(size=(out, terms, dim)) * 1.5
    phi = rng.uniform(0, 2 * np.pi, (out, terms))

    def g(z):
        return np.stack([(c[k] * np.sin(z @ a[k].T + phi[k])).sum(axis=1) for k in range(out)], axis=1)

    norms = np.linalg.norm(a, axis=2)
    m = float(np.sqrt(((np.abs(c) * norms ** 2).sum(axis=1) ** 2).sum()))
    lg = float(np.sqrt(((np.abs(c) * norms).sum(axis=1) ** 2).sum()))
    return g, m, lg


def _points(kind: str, rng, n: int, dim: int) -> np.ndarray:
    if kind == "uniform":
        return rng.uniform(-1, 1, (n, dim))
    if kind == "clustered":
        centres = rng.uniform(-0.8, 0.8, (5, dim))
        return np.clip(centres[rng.integers(0, 5, n)] + rng.normal(scale=0.08, size=(n, dim)), -1, 1)
    x = rng.uniform(-1, 1, (n, dim))  # sliver: all but one coordinate, the last one nearly flat
    x[:, -1] = x[:, -1] * 1e-3
    return x


@pytest.mark.parametrize("kind", ["uniform", "clustered", "sliver"])
@pytest.mark.parametrize("dim, out", [(2, 1), (3, 2)])
def test_no_violation_on_smooth_truths_with_a_known_m(kind, dim, out):
    rng = np.random.default_rng([dim, out, len(kind)])
    g, m, lg = _sines(rng, dim, out)
    noise = 0.01
    x = _points(kind, rng, 300, dim)
    e = rng.normal(size=(300, out))
    y = g(x) + noise * e / np.linalg.norm(e, axis=1, keepdims=True) * rng.uniform(0, 1, (300, 1))
    simplices = WeightFinder(x).tri.simplices if dim >= 2 else None
    q = np.vstack([
        rng.uniform(-1, 1, (12000, dim)) * (np.array([1.0] * (dim - 1) + [1e-3]) if kind == "sliver" else 1),
        x,  # on the vertices
        x[simplices[:, 0]] * 0.5 + x[simplices[:, 1]] * 0.5,  # on edges (facets of the 2-D ones)
    ])
    truth = g(q)
    for name, fq in (("interpolant", None), ("truth plus a bump", truth + 0.3 * np.exp(-20 * (q ** 2).sum(axis=1))[:, None]),
                     ("constant", np.zeros_like(truth))):
        if fq is None:
            w = WeightFinder(x).weights(q, lambda r2: noise + 0.5 * m * r2)
            fq = np.einsum("qk,qkm->qm", w.weight, y[w.index])
        bar, first, weights = _bars(x, y, q, fq, m, noise, lg)
        err = np.linalg.norm(fq - truth, axis=1)
        assert np.all(err <= np.minimum(bar, first)), f"{name}: {int((err > bar).sum())} violations"
        assert (weights.weight < -1e-9).any(), "some queries lie outside the hull (negative weights)"
        assert (bar < first).mean() > 0.1, "the second-order bar is the tighter one at many queries"


def test_ten_inputs_use_linear_programs_and_stay_valid():
    rng = np.random.default_rng(10)
    g, m, lg = _sines(rng, 10, 1, terms=2)
    x = rng.uniform(-1, 1, (400, 10))
    q = x[:200] * 0.9 + rng.normal(scale=0.02, size=(200, 10))
    fq = np.zeros((200, 1))
    bar, first, weights = _bars(x, g(x), q, fq, m, 0.0, lg)
    assert weights.ok.all() and np.isfinite(bar).all()
    assert np.all(np.abs(g(q))[:, 0] <= bar)


def test_collinear_data_fall_back_to_the_first_order_bar_off_their_line():
    t = np.linspace(-1, 1, 40)
    x = np.stack([t, 0.5 * t], axis=1)  # on one line: no triangulation

    def g(z):
        return (np.sin(z[:, 0]) + 0.3 * z[:, 1] ** 2)[:, None]

    q = np.vstack([np.stack([t[:-1] + 0.01, 0.5 * (t[:-1] + 0.01)], axis=1), [[0.0, 0.5], [0.3, -0.2]]])
    fq = np.zeros((q.shape[0], 1))
    bar, first, weights = _bars(x, g(x), q, fq, 1.6, 0.0, 1.4)
    assert np.isfinite(bar[:-2]).all() and np.isinf(bar[-2:]).all() and not weights.ok[-2:].any()
    assert np.all(np.abs(g(q))[:, 0] <= np.minimum(bar, first))


def test_the_data_bound_m_from_below_and_flag_a_smaller_prior():
    rng = np.random.default_rng(4)
    g, m, lg = _sines(rng, 3, 1)
    x = rng.uniform(-1, 1, (250, 3))
    low = lower_bound(x, g(x), 0.0, lg)
    assert 0 < low.value <= m
    assert not curvature(m, x, g(x), 0.0, lg).contradicted
    small = curvature(low.value / 2, x, g(x), 0.0, lg)
    assert small.contradicted and small.assumption().status == "violated"
    est = curvature("estimate", x, g(x), 0.0, lg)
    assert est.value >= low.value and est.assumption().status == "unknown"


@pytest.fixture(scope="module")
def paper_model(tmp_path_factory):
    d = tmp_path_factory.mktemp("so")
    ds = lipfit.sample("examples/box.yaml", n=300, grid=3, seed=0, generator="paper", noise=0.0)
    model = lipfit.fit(ds, method="midpoint")
    path = d / "mid.h5"
    model.save(str(path))
    return model, path


PAPER_M = (1 + 5 ** 0.5) / 2  # the paper's field: only x2' = -x1 x3 + x2^2 ... is quadratic (Hessian norm)


def test_the_api_takes_the_second_order_bar_where_tighter(paper_model):
    model, _ = paper_model
    rng = np.random.default_rng(1)
    q = rng.uniform([-2, -10, -2], [2, 10, 2], (3000, 3))
    y, first, ok1 = model.predict(q, return_bound=True)
    y2, bar, ok2 = model.predict(q, return_bound=True, hessian_bound=PAPER_M)
    truth = lipfit.stages.registered_systems()["paper"]
    err = np.linalg.norm(y2 - truth.func(q), axis=1)
    assert np.array_equal(y, y2) and np.all(bar <= first) and np.median(bar) < np.median(first) / 2
    assert np.all(err <= bar) and ok2.all() == ok1.all()
    _, _, flagged = model.predict(q[:10], return_bound=True, hessian_bound=PAPER_M / 4)
    assert not flagged.any()  # a prior the data contradict certifies nothing
    with pytest.raises(lipfit.UsageError, match="hessian_bound"):
        model.predict(q, hessian_bound=1.0)


def test_predict_and_bound_commands(paper_model, cli, tmp_path):
    _, path = paper_model
    pts = tmp_path / "q.csv"
    pts.write_text("x1,x2,x3\n0.1,0.2,0.3\n1.5,-9,1.9\n")
    r = cli("predict", str(path), str(pts), "--with-bound", "--hessian-bound", str(PAPER_M))
    assert r.exit_code == 0 and "second-order (M = 1.61803, user" in r.stderr
    r = cli("predict", str(path), str(pts), "--with-bound", "--hessian-bound", "estimate")
    assert r.exit_code == 0 and "NOT certified" in r.stderr and "M estimated" in r.stderr
    r = cli("predict", str(path), str(pts), "--hessian-bound", "1")
    assert r.exit_code == 2 and "--with-bound" in r.stderr
    r = cli("predict", str(path), str(pts), "--with-bound", "--hessian-bound", "big")
    assert r.exit_code == 2 and "--hessian-bound must be a number" in r.stderr
    r = cli("bound", str(path), "--hessian-bound", str(PAPER_M), "--check", "--json")
    so = json.loads(r.stdout)["second_order"]
    assert so["check_violations"] == 0 and so["certified"] and not so["contradicted"]
    assert so["lower_from_data"]["value"] <= PAPER_M and so["pointwise_only"]
    assert so["median_bar_second_order"] < so["median_bar_first_order"]


def test_the_estimator_takes_hessian_bound():
    pytest.importorskip("sklearn")
    from lipfit.sklearn import LipschitzRegressor

    rng = np.random.default_rng(8)
    g, m, lg = _sines(rng, 2, 1)
    x = rng.uniform(-1, 1, (200, 2))
    q = rng.uniform(-1, 1, (2000, 2))
    plain = LipschitzRegressor(lg=lg, noise_bound=0.0, domain={"bounds": {"a": [-1, 1], "b": [-1, 1]}}).fit(x, g(x)[:, 0])
    smooth = LipschitzRegressor(lg=lg, noise_bound=0.0, hessian_bound=m,
                                domain={"bounds": {"a": [-1, 1], "b": [-1, 1]}}).fit(x, g(x)[:, 0])
    y1, first, _ = plain.predict(q, return_bound=True)
    y2, bar, ok = smooth.predict(q, return_bound=True)
    assert np.array_equal(y1, y2) and ok.all() and np.all(bar <= first) and np.median(bar) < np.median(first)
    assert np.all(np.abs(y2 - g(q)[:, 0]) <= bar)
    scaled = LipschitzRegressor(lg=lg, noise_bound=0.0, hessian_bound=m, input_scaling="standard").fit(x, g(x)[:, 0])
    with pytest.raises(ValueError, match="hessian_bound works on unscaled inputs"):
        scaled.predict(q, return_bound=True)


def test_model_bound_reports_the_second_order_section(paper_model):
    model, _ = paper_model
    so = model.bound(hessian_bound="estimate")["second_order"]
    assert so["source"] == "estimated" and not so["certified"] and "M estimated" in so["not_certified_because"]
    assert so["value"] >= so["lower_from_data"]["value"] > 0
