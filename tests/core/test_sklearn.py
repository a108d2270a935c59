"""lipfit.sklearn: scikit-learn's estimator checks, Pipeline, GridSearchCV and the certified outputs."""

import numpy as np
import pytest

sklearn = pytest.importorskip("sklearn")

from sklearn.model_selection import GridSearchCV  # noqa: E402
from sklearn.pipeline import make_pipeline  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402
from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

from lipfit.sklearn import LipschitzRegressor  # noqa: E402
from tests.helpers import torch_available  # noqa: E402

TORCH = torch_available()  # the LipNet estimator's checks need it

# Checks expected to fail, each with its reason (parametrize_with_checks marks them xfail).
LIPNET_SKIPS = {
    "check_fit2d_1sample": "a LipNet needs L_data > 0 and one sample has L_data = 0 (the extensions fit it: "
                           "the constant)",
}

ESTIMATORS = [
    LipschitzRegressor("midpoint"),
    LipschitzRegressor("kirszbraun"),
    # the API contract is the same for every LipNet method; P3 is the quickest to train (P1
    # through the estimator: test_a_p1_lipnet_estimator_is_certified)
    *([LipschitzRegressor("p3", width=8, depth=2, steps=20)] if TORCH else []),
]


def _expected_failures(est):
    return LIPNET_SKIPS if est.method in ("p1", "p2", "p3") else {}


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=_expected_failures)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


def _data(n=60, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 2))
    return x, np.sin(2 * x[:, 0]) + x[:, 1] ** 2


def test_attributes_are_the_lipfit_certificate():
    x, y = _data()
    est = LipschitzRegressor("mcshane").fit(x, y)
    assert est.lipschitz_data_ > 0
    assert est.certified_lipschitz_ == pytest.approx(est.lipschitz_data_, rel=1e-12)  # McShane: L = L_data
    # the certificate is a true upper bound: brute-force pairs of predictions never exceed it
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-1.5, 1.5, (2, 4000, 2))
    ratio = np.abs(est.predict(a) - est.predict(b)) / np.linalg.norm(a - b, axis=1)
    assert ratio.max() <= est.certified_lipschitz_ * (1 + 1e-12)
    np.testing.assert_allclose(est.predict(x), y, atol=1e-12)


@pytest.mark.skipif(not TORCH, reason="needs torch")
def test_a_p1_lipnet_estimator_is_certified():
    x, y = _data()
    est = LipschitzRegressor("p1", width=8, depth=2, steps=40).fit(x, y)
    a, b = np.random.default_rng(1).uniform(-1.5, 1.5, (2, 4000, 2))
    ratio = np.abs(est.predict(a) - est.predict(b)) / np.linalg.norm(a - b, axis=1)
    assert ratio.max() <= est.certified_lipschitz_
    assert est.score(x, y) > 0.5


def test_return_bound_needs_lg_and_bars_hold():
    x, y = _data(200)
    est = LipschitzRegressor("midpoint").fit(x, y)
    with pytest.raises(ValueError, match="needs lg"):
        est.predict(x, return_bound=True)
    truth_l = float(np.hypot(2, 2))  # |grad| = |(2 cos 2x1, 2 x2)| <= 2 sqrt 2 on [-1, 1]^2
    q = np.random.default_rng(3).uniform(-1, 1, (500, 2))
    est.set_params(lg=truth_l)
    assert not est.predict(q, return_bound=True)[2].any()  # noise not stated: bars not certified
    est.set_params(noise_bound=0.0).fit(x, y)
    pred, bar, certified = est.predict(q, return_bound=True)
    assert pred.shape == (500,) and bar.shape == (500,)
    inside = est.domain_.contains(q)
    assert certified[inside].all()
    err = np.abs(pred - (np.sin(2 * q[:, 0]) + q[:, 1] ** 2))
    assert np.all(err <= bar + 1e-12)
    _, _, outside = est.predict(np.array([[3.0, 0.0]]), return_bound=True)
    assert not outside[0]


def test_pipeline_and_grid_search():
    x, y = _data(120)
    pipe = make_pipeline(StandardScaler(), LipschitzRegressor("midpoint"))
    pipe.fit(x[:80], y[:80])
    assert pipe.score(x[80:], y[80:]) > 0.9
    noisy = y + np.random.default_rng(4).uniform(-0.05, 0.05, y.shape)
    search = GridSearchCV(LipschitzRegressor("midpoint"), {"eps": [0.0, 0.05, 0.2]}, cv=3)
    search.fit(x, noisy)
    assert search.best_params_["eps"] in (0.0, 0.05, 0.2)
    assert set(search.cv_results_["param_eps"]) == {0.0, 0.05, 0.2}
    best = search.best_estimator_
    assert best.certified_lipschitz_ <= best.lipschitz_data_ * (1 + 1e-12)  # a tolerance only lowers L


def test_multioutput_vector_field():
    x, _ = _data(50)
    y = np.stack([x[:, 1], -np.sin(x[:, 0])], axis=1)
    est = LipschitzRegressor("kirszbraun").fit(x, y)
    assert est.predict(x).shape == (50, 2)
    assert est.certified_lipschitz_ == pytest.approx(est.lipschitz_data_)


def test_bad_option_is_the_cli_message():
    x, y = _data(20)
    from lipfit.errors import UsageError

    with pytest.raises(UsageError, match="does not apply to method 'midpoint'"):
        LipschitzRegressor("midpoint", layer="sandwich").fit(x, y)


def _sine():
    x = np.linspace(-10, 10, 41)[:, None]
    q = np.linspace(-10, 10, 2001)[:, None]
    return x, np.sin(x[:, 0]), q, np.sin(q[:, 0])


def test_bars_behind_a_scaler_are_not_certified_in_the_wrong_units():
    from lipfit.errors import LipfitWarning

    x, y, q, truth = _sine()
    pipe = make_pipeline(StandardScaler(), LipschitzRegressor("midpoint", lg=1.0, noise_bound=0.0)).fit(x, y)
    with pytest.warns(LipfitWarning, match="look standardised"):
        pred, bar, certified = pipe[-1].predict(pipe[0].transform(q), return_bound=True)
    wrong = np.abs(pred - truth) > bar
    assert wrong.sum() > 100  # lg = 1 taken in scaled units: the bars are too narrow ...
    assert not certified.any()  # ... and no longer marked certified
    # lg converted to the scaled units by the user and declared so: certified and right
    sigma = float(pipe[0].scale_[0])
    pipe[-1].set_params(lg=1.0 * sigma * (1 + 1e-12), lg_units="inputs")
    pred, bar, certified = pipe[-1].predict(pipe[0].transform(q), return_bound=True)
    assert certified.all() and np.all(np.abs(pred - truth) <= bar)


@pytest.mark.parametrize("scaling", ["standard", "minmax"])
def test_the_estimator_scales_inputs_itself_with_lg_in_the_users_units(scaling):
    x, y, q, truth = _sine()
    x2 = np.hstack([x, 1e3 * np.cos(x)])  # two inputs of very different units; y depends on the first
    q2 = np.hstack([q, 1e3 * np.cos(q)])
    for xs, qs in ((x, q), (x2, q2)):
        est = LipschitzRegressor("midpoint", lg=1.0, noise_bound=0.0, input_scaling=scaling).fit(xs, y)
        pred, bar, certified = est.predict(qs, return_bound=True)
        assert np.all(np.abs(pred - truth) <= bar)  # 0 violations in 2,001 points
        assert certified.sum() >= (2001 if xs is x else 1900)  # the rest lie outside D
        np.testing.assert_allclose(est.predict(xs), y, atol=1e-12)
        # the certificate is in the user's units: brute-force slopes of predictions stay below it
        a, b = qs[:-1], qs[1:]
        slopes = np.abs(est.predict(a) - est.predict(b)) / np.linalg.norm(a - b, axis=1)
        assert slopes.max() <= est.certified_lipschitz_ * (1 + 1e-12)


def test_input_scaling_and_lg_units_reject_unknown_names():
    x, y, _, _ = _sine()
    with pytest.raises(Exception, match="standard"):
        LipschitzRegressor("midpoint", input_scaling="robust").fit(x, y)
    with pytest.raises(Exception, match="inputs"):
        LipschitzRegressor("midpoint", lg_units="meters").fit(x, y)
