"""The exact backend: interpolation, Lipschitz constant over data and queries, brute force."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lipfit.data.dataset import make_dataset
from lipfit.data.lipdata import lipschitz_data_reference
from lipfit.domain import Box
from lipfit.errors import UsageError
from lipfit.fitting.stage import fit

from tests.helpers import ROOT, random_data

pytest.importorskip("lipfit_extension")
from lipfit.exact import cones  # noqa: E402
from lipfit.exact.cones import ConeEnvelope, upper_bruteforce  # noqa: E402
from lipfit_extension.kirszbraun import Kirszbraun  # noqa: E402


def _dataset(x, y):
    return make_dataset(x, y, Box.from_arrays(x.min(0) - 1e-9, x.max(0) + 1e-9))


def _queries(rng, x, n=150):
    """Queries inside and outside the hull, each with a partner 1e-6 away."""
    lo, hi = x.min(0), x.max(0)
    span = hi - lo
    q = lo - 0.5 * span + rng.random((n, x.shape[1])) * 2 * span
    d = rng.normal(size=q.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.vstack([q, q + 1e-6 * d])


def _max_ratio(p, f):
    return lipschitz_data_reference(p, f).value


@settings(max_examples=12, deadline=None)
@given(st.integers(5, 80), st.integers(1, 4), st.integers(2, 3), st.integers(0, 10_000))
def test_kirszbraun_is_an_exact_L_lipschitz_interpolant(n, dim, out, seed):
    rng = np.random.default_rng(seed)
    x, y = random_data(rng, n, dim, out)
    ds = _dataset(x, y)
    pred = _load(fit(ds, "kirszbraun"))
    L = ds.lipschitz_data
    assert pred.certified_lipschitz == L
    fx = pred.predict(x)
    assert np.abs(fx - y).max() <= 1e-9 * max(1.0, np.abs(y).max())
    q = _queries(rng, x)
    fq = pred.predict(q)
    assert _max_ratio(np.vstack([x, q]), np.vstack([y, fq])) <= L * (1 + 1e-8)


def test_kirszbraun_is_one_function_whatever_the_batch():
    rng = np.random.default_rng(0)
    x, y = random_data(rng, 60, 2, 2)
    k = Kirszbraun(x, y, lipschitz_data_reference(x, y).value)
    q = rng.uniform(-1.5, 1.5, (40, 2))
    together = k(q)
    alone = np.vstack([k(q[i : i + 1]) for i in range(40)])
    reversed_ = k(q[::-1])[::-1]
    np.testing.assert_allclose(together, alone, rtol=0, atol=1e-13)
    np.testing.assert_allclose(together, reversed_, rtol=0, atol=1e-13)


def _load(rec):
    from lipfit.fitting.backend import load_predictor

    return load_predictor(rec)


@pytest.mark.parametrize("method", ["mcshane", "whitney", "midpoint"])
@settings(max_examples=10, deadline=None)
@given(n=st.integers(3, 120), dim=st.integers(1, 5), seed=st.integers(0, 10_000))
def test_scalar_extensions(method, n, dim, seed):
    rng = np.random.default_rng(seed)
    x, y = random_data(rng, n, dim, 1)
    ds = _dataset(x, y)
    pred = _load(fit(ds, method))
    L = ds.lipschitz_data
    assert pred.certified_lipschitz == L
    assert np.abs(pred.predict(x) - y).max() <= 1e-9 * max(1.0, np.abs(y).max())
    q = _queries(rng, x)
    fq = pred.predict(q)
    assert _max_ratio(np.vstack([x, q]), np.vstack([y, fq])) <= L * (1 + 1e-8)
    band = pred.band(q)
    u = upper_bruteforce(x, y[:, 0], L, q)
    l = -upper_bruteforce(x, -y[:, 0], L, q)
    np.testing.assert_allclose(band, (u - l) / 2, rtol=0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_fast_envelope_equals_brute_force(dim):
    rng = np.random.default_rng(dim)
    x, y = random_data(rng, 4000, dim, 1)
    L = lipschitz_data_reference(x, y).value
    env = ConeEnvelope(x, y[:, 0], L)
    q = rng.uniform(-1.3, 1.3, (3000, dim))
    np.testing.assert_array_equal(env.upper(q), upper_bruteforce(x, y[:, 0], L, q))
    np.testing.assert_array_equal(env.lower(q), -upper_bruteforce(x, -y[:, 0], L, q))
    few = q[:8]  # few queries take the brute-force branch: the same bits as the tree's
    assert few.shape[0] * x.shape[0] <= cones.BRUTE_PAIRS < q.shape[0] * x.shape[0]
    np.testing.assert_array_equal(env.upper(few), env.upper(q)[:8])
    np.testing.assert_array_equal(env.lower(few), env.lower(q)[:8])


def test_componentwise_vector_certificate_holds():
    # the notes' example: L_data = 1 but common-L McShane has slope sqrt(2) on [0, 1/2]
    x = np.array([[0.0], [1.0], [2.0]])
    y = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    ds = _dataset(x, y)
    rec = fit(ds, "mcshane", options={"lipschitz": 1.0})
    pred = _load(rec)
    assert rec.certificate.upper == pytest.approx(np.sqrt(2))
    q = np.linspace(-1, 3, 801)[:, None]
    slope = _max_ratio(q, pred.predict(q))
    assert slope > 1.3 and slope <= rec.certificate.upper * (1 + 1e-12)
    inf = fit(ds, "mcshane", options={"output_norm": "inf"})
    assert inf.config["lipschitz_inf"] == pytest.approx(1.0)


def test_lipschitz_below_data_is_refused():
    rng = np.random.default_rng(1)
    x, y = random_data(rng, 30, 2, 1)
    ds = _dataset(x, y)
    with pytest.raises(UsageError, match="below"):
        fit(ds, "mcshane", options={"lipschitz": 0.5 * ds.lipschitz_data})
    bigger = fit(ds, "midpoint", options={"lipschitz": 2 * ds.lipschitz_data})
    assert bigger.certificate.upper == pytest.approx(2 * ds.lipschitz_data)


def test_option_of_another_backend_is_refused():
    rng = np.random.default_rng(1)
    x, y = random_data(rng, 30, 2, 1)
    with pytest.raises(UsageError, match="does not apply"):
        fit(_dataset(x, y), "mcshane", options={"layer": "sandwich"})


@pytest.mark.parametrize("method", ["mcshane", "whitney", "midpoint"])
def test_scalar_tolerance_closed_form(method):
    rng = np.random.default_rng(4)
    x, y = random_data(rng, 80, 2, 1)
    y = y + rng.uniform(-0.05, 0.05, y.shape)
    ds = _dataset(x, y)
    eps = 0.05
    rec = fit(ds, method, options={"eps": eps})
    pred = _load(rec)
    assert np.abs(pred.predict(x) - y).max() <= eps * (1 + 1e-12)
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    dy = np.abs(y[:, None, 0] - y[None, :, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        star = np.nanmax(np.where(d > 0, np.maximum(dy - 2 * eps, 0) / d, 0))
    assert rec.certificate.upper == pytest.approx(star, rel=1e-12)
    assert star < ds.lipschitz_data
    q = _queries(rng, x)
    assert _max_ratio(np.vstack([x, q]), pred.predict(np.vstack([x, q]))) <= star * (1 + 1e-8)


def test_vector_tolerance_smoothing():
    rng = np.random.default_rng(5)
    x, y = random_data(rng, 60, 2, 2)
    ds = _dataset(x, y)
    eps = 0.05
    rec = fit(ds, "kirszbraun", options={"eps": eps})
    pred = _load(rec)
    assert np.linalg.norm(pred.predict(x) - y, axis=1).max() <= eps * (1 + 1e-9)
    L = rec.certificate.upper
    assert rec.config["lipschitz_lower_bound"] <= L < ds.lipschitz_data
    q = _queries(rng, x, 80)
    assert _max_ratio(np.vstack([x, q]), pred.predict(np.vstack([x, q]))) <= L * (1 + 1e-8)


def test_kirszbraun_evaluation_never_exceeds_its_certificate_near_data_points():
    """Regression: the computed map was locally constant within ~1e-10 of data points (a near-tied
    constraint left out of the support), so the pair ascent of `certify` found slopes 1.2e-8
    above L on the own-data example.  Near ties now join the support when the weights allow."""
    from lipfit.certify.empirical import empirical_lipschitz
    from lipfit.data.sampling import import_dataset
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.stage import fit

    root = ROOT / "examples" / "own-data"
    ds, _ = import_dataset(str(root / "measurements.csv"), "theta,omega", "accel", str(root / "box.yaml"), None)
    pred = load_predictor(fit(ds, "kirszbraun"))
    est = empirical_lipschitz(pred, ds.box, [ds.x], 0, 2000, 16, 30)
    assert est.value <= pred.certified_lipschitz * (1 + 1e-12), est.by_method


def test_kirszbraun_interpolates_near_duplicate_points():
    """Two data 3e-7 apart whose z vectors almost coincide: the KKT system on both is singular,
    and its least-squares weights (about 1/2 each) would return the midpoint of the two values
    at either point.  Found by hypothesis (n=6, dim=1, out=2, seed=275)."""
    rng = np.random.default_rng(275)
    x, y = random_data(rng, 6, 1, 2)
    assert np.abs(x[1] - x[5]).max() < 1e-6
    k = Kirszbraun(x, y, lipschitz_data_reference(x, y).value)
    np.testing.assert_allclose(k(x), y, rtol=0, atol=1e-12)
    base = np.random.default_rng(1).uniform(-1, 1, (20, 3))
    close = np.vstack([base, base[:5] + 1e-8 * np.random.default_rng(2).normal(size=(5, 3))])
    vals = np.random.default_rng(3).normal(size=(25, 2))
    vals[20:] = vals[:5] + 1e-9
    k = Kirszbraun(close, vals, lipschitz_data_reference(close, vals).value)
    np.testing.assert_allclose(k(close), vals, rtol=0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(5, 40), st.integers(1, 3), st.integers(2, 3), st.floats(-10, -5), st.floats(-11, -6),
       st.integers(0, 10_000))
def test_kirszbraun_with_planted_near_duplicates(n, dim, out, log_dx, log_dy, seed):
    """Three data within 10^log_dx of each other, values within 10^log_dy: the centred QP, the
    scale-free tolerances and the cycling guard keep F an exact L-Lipschitz interpolant."""
    rng = np.random.default_rng(seed)
    x, y = random_data(rng, n, dim, out)
    j = rng.choice(n, 3, replace=False)
    x[j[:2]] = x[j[2]] + 10**log_dx * rng.normal(size=(2, dim))
    y[j[:2]] = y[j[2]] + 10**log_dy * rng.normal(size=(2, out))
    L = lipschitz_data_reference(x, y).value
    k = Kirszbraun(x, y, L)
    np.testing.assert_allclose(k(x), y, rtol=0, atol=1e-12)
    q = np.vstack([_queries(rng, x, 40), x[j] + 1e-6 * rng.normal(size=(3, dim))])
    assert _max_ratio(np.vstack([x, q]), np.vstack([y, k(q)])) <= L * (1 + 1e-8)
