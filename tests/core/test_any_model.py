"""What the core promises for any backend's model, checked on the in-memory fake backend
(tests/fake_backend.py: a constant map, certificate exactly 0, or no certificate claimed): no
torch fit and no particular method needed."""

from __future__ import annotations

import numpy as np
import pytest

import lipfit


@pytest.fixture
def data():
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (50, 2))
    return lipfit.from_arrays(x, np.sin(2 * x[:, 0]) + x[:, 1] ** 2, domain=lipfit.Box((-1.0, -1.0), (1.0, 1.0)),
                              noise_bound=0.0)


def _truth(x):
    return np.sin(2 * x[:, 0]) + x[:, 1] ** 2


def test_bars_around_any_model_hold_and_are_certified_from_the_data_alone(data, fake_backend):
    """|F(x) - g(x)| <= min_i |F(x) - y_i| + l_g d(x, x_i) for every l_g-Lipschitz g through the
    data, whatever F is: a constant model gets certified bars that contain the truth."""
    lg = 2 * np.sqrt(5)  # |grad g| <= sqrt(2^2 + 2^2) on [-1, 1]^2, with room
    for certified in (True, False):
        model = lipfit.fit(data, method=fake_backend, certified=certified)
        q = np.random.default_rng(5).uniform(-1, 1, (4000, 2))
        y, bar, rows = model.predict(q, return_bound=True, lg=lg)
        assert np.all(rows)
        assert np.all(np.abs(y[:, 0] - _truth(q)) <= bar)
        assert model.certified_lipschitz == (0.0 if certified else None)


def test_certify_reports_what_the_backend_proves_and_no_more(data, fake_backend):
    row = lipfit.fit(data, method=fake_backend).certify(seed=0)
    assert row["lipschitz"]["certified_upper"] == 0.0 and row["lipschitz"]["empirical_lower"] == 0.0
    row = lipfit.fit(data, method=fake_backend, certified=False).certify(seed=0)
    assert row["lipschitz"]["certified_upper"] is None


def test_a_model_without_a_certificate_gets_no_certified_sup_bound(data, fake_backend):
    doc = lipfit.fit(data, method=fake_backend, certified=False).bound(lg=5.0)
    assert doc["certified"] is False and doc["l_f"] is None
    doc = lipfit.fit(data, method=fake_backend).bound(lg=5.0)
    assert doc["certified"] is True and doc["l_f"] == 0.0
    # Corollary 1 with L_f = 0 and exact evaluation: above every true error in D
    q = np.random.default_rng(6).uniform(-1, 1, (4000, 2))
    err = np.abs(np.mean(data.y) - _truth(q)).max()
    assert err <= doc["sup_error_bound_best"] <= doc["sup_error_bound"]


def test_the_model_file_round_trips(data, fake_backend, tmp_path):
    model = lipfit.fit(data, method=fake_backend)
    model.save(tmp_path / "m.h5")
    back = lipfit.load(tmp_path / "m.h5")
    q = np.zeros((3, 2))
    np.testing.assert_array_equal(back.predict(q), model.predict(q))
    assert back.record.backend == "fake" and back.certified_lipschitz == 0.0


def test_the_stage_functions_answer_with_typed_results(data, fake_backend):
    """bound_model and predict_with_bound return typed reports whose JSON is the CLI's document."""
    import json

    from lipfit.stages import BoundReport, Prediction, bound_model, predict_with_bound

    plain = lipfit.fit(data, method=fake_backend, certified=False)
    report = bound_model(plain.record, lg=5.0)
    assert isinstance(report, BoundReport) and report.l_f is None and not report.certified
    assert report.sup_error_bound is None and report.sup_error_bound_best is None
    assert "no certified Lipschitz bound" in report.reason
    doc = json.loads(json.dumps(report.to_json()))
    assert doc["reason"] == report.reason and doc["covering_radius"]["lower"] <= doc["covering_radius"]["upper"]
    assert doc == plain.bound(lg=5.0)
    q = np.random.default_rng(8).uniform(-1, 1, (7, 2))
    res = predict_with_bound(plain.record, q, lg=5.0)
    assert isinstance(res, Prediction) and res.y.shape == (7, 1) and res.bound.shape == (7,)
    assert res.certified and res.outside == 0 and res.l_g == 5.0 and res.certified_rows.all()
    assert json.loads(json.dumps(res.to_json()))["bound"] == res.bound.tolist()
    assert predict_with_bound(plain.record, q, False).bound is None
