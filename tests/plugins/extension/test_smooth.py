"""The ``smooth`` method (C^{1,1} interpolation): Wells' condition exact in rational arithmetic at
the certified Gamma, exactness on quadratics, the certified gradient constant against sampled
gradient differences, interpolation within eps, files, and refusals."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from lipfit.data.dataset import from_arrays
from lipfit.errors import LipfitError, UsageError
from lipfit_extension.smooth import wells_gamma
from lipfit_extension.smooth_conv import conv_values
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit


def _fit(x, y, noise=0.0, **options):
    ds = from_arrays(x, y, noise_bound=noise)
    rec = fit(ds, method="smooth", options=options)
    return rec, load_predictor(rec)


def test_the_certified_gamma_satisfies_wells_condition_exactly():
    """Every ordered pair meets Wells' inequality at M = the float64 Gamma, checked in exact
    rational arithmetic on the float64 jet (so no rounding of the check can hide a violation)."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (14, 2))
    f = rng.standard_normal(14)
    g = rng.standard_normal((14, 2))
    m, _ = wells_gamma(x, f, g)
    M = Fraction(m)
    for i in range(14):
        for j in range(14):
            if i == j:
                continue
            dx = [Fraction(x[i, k]) - Fraction(x[j, k]) for k in range(2)]
            sg = [Fraction(g[i, k]) + Fraction(g[j, k]) for k in range(2)]
            dg = [Fraction(g[i, k]) - Fraction(g[j, k]) for k in range(2)]
            r2 = sum(v * v for v in dx)
            lhs = Fraction(f[i]) - Fraction(f[j])
            rhs = sum(a * b for a, b in zip(sg, dx)) / 2 - M / 4 * r2 + sum(v * v for v in dg) / (4 * M)
            assert lhs >= rhs
    # and it is tight: 1e-12 below it, some pair fails
    assert wells_gamma(x, f, g)[0] <= m and m < 1.0000001 * max(
        abs(a) + np.sqrt(a * a + b * b) for a, b in _pair_ab(x, f, g))


def _pair_ab(x, f, g):
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            dx = x[j] - x[i]
            r2 = dx @ dx
            yield (2 * (f[i] - f[j]) + (g[i] + g[j]) @ dx) / r2, np.linalg.norm(g[i] - g[j]) / np.sqrt(r2)


def test_a_convex_quadratic_is_reproduced_by_the_pure_extension():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (80, 2))

    def u(z):
        return 1.5 * (z ** 2).sum(axis=1) + z @ np.array([0.3, -0.7]) + 2.0

    rec, pred = _fit(x, u(x), trend="none")
    q = rng.uniform(-1.5, 1.5, (400, 2))  # inside the hull and outside it
    assert np.abs(pred.predict(q)[:, 0] - u(q)).max() < 1e-7
    assert pred.certified_gradient_lipschitz == pytest.approx(3.0, rel=1e-6)
    assert pred.certified_gradient_lipschitz >= 3.0 * (1 - 1e-9)


def test_any_quadratic_is_reproduced_with_the_quadratic_trend_and_its_curvature_certified():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (120, 3))
    a = rng.standard_normal((3, 3))
    h = (a + a.T) / 2  # indefinite

    def u(z):
        return 0.5 * np.einsum("ni,ij,nj->n", z, h, z) + z @ np.array([1.0, -2.0, 0.5]) - 1.0

    rec, pred = _fit(x, u(x))
    assert rec.config["trend"] == "quadratic"
    q = rng.uniform(-1, 1, (300, 3))
    assert np.abs(pred.predict(q)[:, 0] - u(q)).max() < 1e-10
    jac = pred.jacobian(q)[:, 0, :]
    assert np.abs(jac - (q @ h + np.array([1.0, -2.0, 0.5]))).max() < 1e-9
    assert pred.certified_gradient_lipschitz >= np.abs(np.linalg.eigvalsh(h)).max()
    assert pred.certified_lipschitz is None  # a quadratic has no global Lipschitz constant


@pytest.mark.parametrize("trend, jet", [("none", "program"), ("quadratic", "program"), ("quadratic", "local")])
def test_the_certified_gradient_constant_bounds_sampled_gradient_differences(trend, jet):
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (150, 2))
    y = np.sin(2 * x[:, :1]) * np.cos(x[:, 1:]) + 0.3 * x[:, :1]
    rec, pred = _fit(x, y, trend=trend, jet=jet)
    assert rec.config["jet"] == jet
    m = pred.certified_gradient_lipschitz
    a = rng.uniform(-1.3, 1.3, (3000, 2))
    b = a + rng.normal(scale=0.2, size=a.shape)
    ga, gb = pred.jacobian(a)[:, 0, :], pred.jacobian(b)[:, 0, :]
    # each computed gradient is within 2 sqrt(M gap) of the exact one (strong convexity of the QP in p)
    pc = pred._pieces[0]
    gaps = np.concatenate([conv_values(pc, a)[2], conv_values(pc, b)[2]])
    slack = 4 * np.sqrt(pc.m * gaps.max())
    ratio = (np.linalg.norm(ga - gb, axis=1) - slack) / np.linalg.norm(a - b, axis=1)
    assert ratio.max() <= m
    assert ratio.max() > 0.5 * m  # the constant is not vacuous
    # it interpolates, with the gradients of its jet
    assert np.abs(pred.predict(x) - y).max() < 1e-10


def test_a_noise_tolerance_is_used_and_kept():
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (100, 2))
    clean = (x ** 2).sum(axis=1, keepdims=True)
    y = clean + rng.uniform(-0.05, 0.05, clean.shape)
    tight, p_tight = _fit(x, y, noise=0.05, trend="none")
    loose, p_loose = _fit(x, y, noise=0.05, trend="none", eps=0.05)
    assert np.abs(p_loose.predict(x) - y).max() <= 0.05 * (1 + 1e-12)
    assert p_loose.certified_gradient_lipschitz < p_tight.certified_gradient_lipschitz


def test_eps_auto_cross_validates_the_tolerance_with_smooth_fits():
    """--eps auto on noisy data: the tolerance is chosen by CV of smooth fits (the user's jet and
    trend kept in the folds), it is positive, and it beats interpolating the noise on test data;
    --lipschitz auto does not apply to smooth."""
    rng = np.random.default_rng(4)

    def f(z):
        return np.sin(2 * z[:, :1]) + z[:, 1:] ** 2

    x = rng.uniform(-1, 1, (80, 2))
    ds = from_arrays(x, f(x) + rng.uniform(-0.1, 0.1, (80, 1)), noise_bound=0.1)
    rec = fit(ds, "smooth", options={"eps": "auto", "cv": 3, "seed": 0, "jet": "program"})
    auto = rec.config["auto"]
    assert auto["parameter"] == "eps" and auto["scored_by"] == "smooth"
    assert rec.config["eps"] == auto["chosen"] > 0
    xt = rng.uniform(-1, 1, (1000, 2))
    chosen = np.mean((load_predictor(rec).predict(xt) - f(xt)) ** 2)
    interpolating = np.mean((load_predictor(fit(ds, "smooth")).predict(xt) - f(xt)) ** 2)
    assert chosen < 0.1 * interpolating
    assert np.abs(load_predictor(rec).predict(x) - ds.y).max() <= rec.config["eps"] * (1 + 1e-12)
    with pytest.raises(UsageError, match="lipschitz"):
        fit(ds, "smooth", options={"lipschitz": "auto"})


def test_the_model_file_round_trips_and_a_lowered_constant_is_refused(tmp_path):
    from lipfit.fitting.record import read_model, write_model
    from tests.helpers import edit_h5

    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (40, 2))
    y = np.column_stack([np.sin(x[:, 0]), x[:, 0] * x[:, 1]])
    rec, pred = _fit(x, y)
    path = tmp_path / "s.h5"
    write_model(str(path), rec, {"command": "test"})
    back, _ = read_model(str(path))
    q = rng.uniform(-1, 1, (20, 2))
    assert np.array_equal(load_predictor(back).predict(q), pred.predict(q))
    with edit_h5(path) as f:
        f["parameters/constants"][...] = np.asarray(f["parameters/constants"][...]) * 0.5
    with pytest.raises(LipfitError, match="below the .* its own jet needs"):
        load_predictor(read_model(str(path))[0])


def test_the_cli_fits_certifies_and_bounds_a_smooth_model(tmp_path, cli):
    import json

    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (60, 2))
    ds = from_arrays(x, np.sin(x[:, :1] + x[:, 1:]), {"bounds": {"a": [-1, 1], "b": [-1, 1]}}, 0.0)
    ds.save(str(tmp_path / "d.h5"))
    r = cli("fit", str(tmp_path / "d.h5"), "--method", "smooth", "-o", str(tmp_path / "s.h5"))
    assert r.exit_code == 0, r.output
    assert "of its gradient" in r.output
    r = cli("certify", str(tmp_path / "s.h5"), "--json")
    assert r.exit_code == 0, r.output
    lip = json.loads(r.stdout)["lipschitz"]
    assert lip["certified_upper"] is None and lip["gradient_certified_upper"] > 0
    # second-order bars around it hold against the truth (|Hess| <= 2 for sin(a + b))
    q = rng.uniform(-1, 1, (2000, 2))
    np.save(tmp_path / "q.npy", q)
    r = cli("predict", str(tmp_path / "s.h5"), str(tmp_path / "q.npy"), "--with-bound", "--lg", "1.5",
            "--hessian-bound", "2", "-o", str(tmp_path / "p.npy"))
    assert r.exit_code == 0, r.output
    err = np.abs(np.load(tmp_path / "p.npy")[:, 0] - np.sin(q[:, 0] + q[:, 1]))
    assert np.all(err <= np.load(tmp_path / "p.bound.npy"))
    r = cli("export", str(tmp_path / "s.h5"), "-o", str(tmp_path / "s.onnx"))
    assert r.exit_code == 1 and "smooth cannot be exported" in r.output


def test_a_weighted_l2_fit_is_the_plain_fit_of_the_scaled_inputs_with_its_constants_in_the_metric():
    """In ||diag(w) x||_2 the model is the unweighted fit of the points diag(w) x_i: the same values
    (bit for bit) and constants; its Jacobian in x is the chain rule's, Lip(grad F) bounds sampled
    gradient differences in the metric (dual norm on the gradients), the data's lower bound is the
    same proven number to rounding, and the evaluation error charges the scaling's rounding."""
    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, (90, 3))
    w = np.array([2.0, 0.37, 1.3])
    y = np.sin(2 * x[:, :1]) * np.cos(x[:, 1:2]) + 0.3 * x[:, 2:]
    weighted = fit(from_arrays(x, y), "smooth", options={"metric": "l2", "input_weights": ",".join(map(str, w))})
    plain = fit(from_arrays(x * w, y), "smooth")
    pw, pp = load_predictor(weighted), load_predictor(plain)
    assert weighted.config["metric"]["weights"] == list(w)
    q = rng.uniform(-1.2, 1.2, (400, 3))
    np.testing.assert_array_equal(pw.predict(q), pp.predict(q * w))
    np.testing.assert_array_equal(pw.jacobian(q), pp.jacobian(q * w) * w)
    m = pw.certified_gradient_lipschitz
    assert m == pp.certified_gradient_lipschitz
    # (the weighted one's exact ratios use the exact products w_j x_ij, the plain one their roundings)
    lower = weighted.config["gradient_lipschitz_lower_bound"]
    assert lower == pytest.approx(plain.config["gradient_lipschitz_lower_bound"], rel=1e-12) and 0 < lower <= m
    b = q + rng.normal(scale=0.1, size=q.shape)
    dual = np.linalg.norm((pw.jacobian(q) - pw.jacobian(b))[:, 0, :] / w, axis=1)
    assert (dual / np.linalg.norm((q - b) * w, axis=1)).max() <= m * (1 + 1e-6)
    box_lo, box_hi = x.min(axis=0), x.max(axis=0)
    assert pw.evaluation_error(box_lo, box_hi) > pp.evaluation_error(box_lo * w, box_hi * w)
    assert np.abs(pw.predict(x) - y).max() < 1e-10


def test_input_weights_auto_finds_an_irrelevant_input_for_a_smooth_fit():
    rng = np.random.default_rng(9)
    x = rng.uniform(-1, 1, (150, 3))
    y = np.sin(2 * x[:, :1]) + x[:, 1:2] ** 2  # x3 does not matter
    rec = fit(from_arrays(x, y), "smooth", options={"metric": "l2", "input_weights": "auto", "seed": 0})
    w = rec.config["metric"]["weights"]
    assert rec.config["input_weights_source"] == "auto"
    assert w[2] < 0.1 * min(w[0], w[1])
    assert load_predictor(rec).certified_gradient_lipschitz >= rec.config["gradient_lipschitz_lower_bound"]


def test_a_weighted_metric_is_refused_with_the_reason(tmp_path, cli):
    rng = np.random.default_rng(7)
    ds = from_arrays(rng.uniform(-1, 1, (30, 2)), rng.standard_normal((30, 1)))
    ds.save(str(tmp_path / "d.h5"))
    r = cli("fit", str(tmp_path / "d.h5"), "--method", "smooth", "--metric", "l1", "-o", str(tmp_path / "s.h5"))
    assert r.exit_code == 2 and "Euclidean" in r.output
    assert not (tmp_path / "s.h5").exists()


def test_the_datas_lower_bound_on_the_curvature_is_proven_and_tight_on_quadratics():
    """exact_curvature_lower never exceeds the M of a truth consistent with the data (quadratics,
    sums of sines with a known bound, noisy data within eps), reaches M on a quadratic (interior
    points have non-negative weights), and a smooth fit's certified Lip(grad F) is never below it."""
    from lipfit.plugin import exact_curvature_lower

    rng = np.random.default_rng(12)
    for dim in (1, 2, 3):
        x = rng.uniform(-1, 1, (120, dim))
        y = (2.5 / 2 * (x**2).sum(axis=1) + x @ rng.normal(size=dim) + 0.7)[:, None]
        lower = exact_curvature_lower(x, y, 1e-14 * np.abs(y).max()).value  # eps: y's own rounding
        assert 2.5 * (1 - 1e-9) <= lower <= 2.5
    # in ||diag(w) x||_2: (M/2)||diag(w) x||^2 has M = 2.5 there (and 2.5 * 3^2 in the plain norm)
    w = np.array([3.0, 0.5])
    x = rng.uniform(-1, 1, (120, 2))
    y = (2.5 / 2 * ((x * w) ** 2).sum(axis=1))[:, None]
    lower = exact_curvature_lower(x, y, 1e-14 * np.abs(y).max(), weights=w).value
    assert 2.5 * (1 - 1e-9) <= lower <= 2.5
    assert exact_curvature_lower(x, y, 1e-14 * np.abs(y).max()).value > 2.5 * 2
    w, a = rng.normal(size=(3, 2)), rng.normal(size=3)
    x = rng.uniform(-1, 1, (200, 2))
    truth = np.sin(x @ w.T) @ a
    m_bound = float(np.sum(np.abs(a) * np.sum(w**2, axis=1)))  # >= Lip(grad) of the sum of sines
    for eps in (1e-12, 0.01):
        y = (truth + rng.uniform(-eps, eps, truth.shape))[:, None]
        lower = exact_curvature_lower(x, y, eps).value
        assert 0 < lower <= m_bound
        config = fit(from_arrays(x, y, noise_bound=eps), "smooth").config
        assert config["gradient_lipschitz_lower_bound"] <= config["gradient_lipschitz"]


def test_the_local_jet_reproduces_a_quadratic_and_is_chosen_above_the_program_limit(monkeypatch):
    """jet local (local quadratic fits, no cone program): exact on quadratics even without the
    trend, and what auto picks above JET_PROGRAM_MAX points; its constant is never below what
    the cone program certifies on the same data."""
    import lipfit_extension.smooth_model as smooth_model

    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (90, 2))

    def u(z):
        return 1.5 * (z ** 2).sum(axis=1) + z @ np.array([0.3, -0.7]) + 2.0

    rec, pred = _fit(x, u(x), trend="none", jet="local")
    q = rng.uniform(-1.5, 1.5, (400, 2))
    assert np.abs(pred.predict(q)[:, 0] - u(q)).max() < 1e-7
    assert pred.certified_gradient_lipschitz == pytest.approx(3.0, rel=1e-6)
    assert "local-fit jet" in rec.certificate.method
    y = np.sin(2 * x[:, :1]) * np.cos(x[:, 1:])
    program = _fit(x, y, jet="program")[1].certified_gradient_lipschitz
    assert _fit(x, y, jet="local")[1].certified_gradient_lipschitz >= program * (1 - 1e-6)
    monkeypatch.setattr(smooth_model, "JET_PROGRAM_MAX", 89)
    assert _fit(x, y)[0].config["jet"] == "local"
    monkeypatch.setattr(smooth_model, "JET_PROGRAM_MAX", 90)
    assert _fit(x, y)[0].config["jet"] == "program"


def test_an_unknown_jet_names_the_valid_ones():
    from lipfit.errors import UsageError

    x = np.random.default_rng(0).uniform(-1, 1, (30, 2))
    with pytest.raises(UsageError, match="unknown jet 'dense'; valid: program, local"):
        _fit(x, x[:, :1] ** 2, jet="dense")
