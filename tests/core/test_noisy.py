"""Noisy data: eps and L chosen by cross-validation, l_g estimated and bounded from below."""

import json

import numpy as np
import pytest

from lipfit.bounds.lg_estimate import certified_lower_bound, estimate
from lipfit.bounds.stage import bound_model
from lipfit.data.dataset import make_dataset
from lipfit.data.sampling import plan_sample, sample
from lipfit.domain import Box
from lipfit.fitting.stage import fit
from lipfit.systems.registry import registered_systems
from tests.helpers import torch_available


@pytest.mark.parametrize("system,noise", [("sine", 0.1), ("sine", 0.03), ("linear", 0.05)])
def test_chosen_eps_is_within_a_factor_two_of_the_noise(system, noise):
    ds = sample(plan_sample(None, system, False, None, 300, "uniform", noise, 0))
    rec = fit(ds, "midpoint", options={"eps": "auto", "seed": 0})
    auto = rec.config["auto"]
    assert noise / 2 <= auto["chosen"] <= 2 * noise, auto
    assert rec.config["eps"] == auto["chosen"]
    curve = auto["curve"]
    assert len(curve["values"]) == len(curve["cv_mse"]) >= 10 and curve["values"] == sorted(curve["values"])
    assert auto["cv_mse"] == min(curve["cv_mse"])
    # the optimum is bracketed: values on both sides of it were tried
    assert min(curve["values"]) < auto["chosen"] < max(curve["values"])


def test_the_choice_is_deterministic_for_a_seed():
    ds = sample(plan_sample(None, "sine", False, None, 120, "uniform", 0.1, 0))
    a = fit(ds, "mcshane", options={"eps": "auto", "seed": 4, "cv": 3}).config["auto"]
    b = fit(ds, "mcshane", options={"eps": "auto", "seed": 4, "cv": 3}).config["auto"]
    assert a == b and a["folds"] == 3 and a["seed"] == 4


def test_lipschitz_auto_fits_within_the_tolerance_its_constant_needs():
    ds = sample(plan_sample(None, "sine", False, None, 200, "uniform", 0.1, 0))
    rec = fit(ds, "midpoint", options={"lipschitz": "auto", "seed": 0})
    auto = rec.config["auto"]
    assert auto["parameter"] == "lipschitz" and rec.certificate.upper == pytest.approx(auto["chosen"])
    assert rec.certificate.upper < ds.lipschitz_data  # noise inflates L_data; the choice does not
    from lipfit.fitting.backend import load_predictor

    r = np.abs(load_predictor(rec).predict(ds.x) - ds.y).max()
    assert r <= rec.config["eps"] * (1 + 1e-9)


def test_bad_auto_requests_get_one_line(cli, tmp_path):
    data = tmp_path / "d.h5"
    assert cli("sample", "--generator", "sine", "--n", "40", "--noise", "0.1", "-o", str(data)).exit_code == 0
    cases = [(["--method", "midpoint", "--eps", "auto", "--cv", "1"], "--cv"),
             (["--method", "midpoint", "--eps", "auto", "--lipschitz", "auto"], "one of them"),
             (["--method", "midpoint", "--eps", "lots"], "'auto'"),
             (["--method", "midpoint", "--cv", "3"], "--cv applies")]
    if torch_available():  # the network methods' refusals
        cases += [(["--method", "mse", "--eps", "auto"], "has none"),
                  (["--method", "p1", "--lipschitz", "auto"], "valid:")]
    for args, needle in cases:
        out = tmp_path / "m.h5"
        r = cli("fit", str(data), *args, "-o", str(out))
        assert r.exit_code == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert not out.exists()


@pytest.mark.parametrize("name", ["paper", "pendulum", "linear", "sine", "norm", "lorenz", "friedman1"])
@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_certified_lower_bound_never_exceeds_the_true_constant(name, noise):
    s = registered_systems()[name]
    truth = s.known_lipschitz(s.domain)
    ds = sample(plan_sample(None, name, False, None, 400, "uniform", noise, 1))
    lower = certified_lower_bound(ds.x, ds.y, ds.noise_bound)
    if truth is None:  # friedman1: no closed form; the max Jacobian norm on dense points is below the truth
        from lipfit.bounds.stage import estimate_generator_constant

        truth = estimate_generator_constant(s, s.domain)
        assert lower <= truth * 1.05
    else:
        assert lower <= truth
    e = estimate(ds.x, ds.y, ds.noise_bound)
    assert e["value"] >= lower and e["lower_certified"] == lower


def test_bound_with_an_estimated_lg_says_so(cli, tmp_path):
    rng = np.random.default_rng(0)
    x = rng.random((150, 2))
    y = np.sin(3 * x[:, :1]) + 0.05 * rng.uniform(-1, 1, (150, 1))
    rec = fit(make_dataset(x, y, Box.from_arrays([0, 0], [1, 1]), noise_bound=0.05), "midpoint",
              options={"eps": 0.05})
    b = bound_model(rec, lg="estimate")
    assert b["l_g_source"] == "estimated" and not b["certified"]
    assert "l_g estimated" in b["reason"] and b["l_g_lower_certified"] <= b["l_g"]
    assert b["l_g_lower_certified"] <= 3.0  # the truth's constant
    b = bound_model(rec)
    assert b["l_g_source"] == "data" and "no --lg was given" in b["l_g_note"] and "--lg estimate" in b["l_g_note"]
    from lipfit.fitting.record import write_model

    path = tmp_path / "m.h5"
    write_model(str(path), rec, {})
    r = cli("bound", str(path), "--lg", "estimate", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["l_g_source"] == "estimated"
    r = cli("bound", str(path), "--lg", "steep")
    assert r.exit_code == 2 and "estimate" in r.stderr
