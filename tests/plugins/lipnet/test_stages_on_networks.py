"""The core's stages on network models (LipNet and the MLP baseline): bounds, certificates in a
weighted metric, the tolerant ``--eps auto``, and the fused Sandwich evaluation the docs claim."""

from __future__ import annotations

import numpy as np
import pytest

import lipfit
from lipfit.bounds.stage import bound_model
from lipfit.fitting.certificates import certified_bounds
from lipfit.data.sampling import plan_sample, sample
from lipfit.domain import Box
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.metric import Metric
from tests.helpers import pair_slopes

torch = pytest.importorskip("torch")


@pytest.mark.parametrize("method", ["p3", "mse"])
def test_bounds_for_network_backends(method):
    ds = sample(plan_sample(None, "pendulum", False, None, 60, "uniform", None, 0))
    opts = {"width": 16, "depth": 2, "steps": 200, "polish": 0, "seed": 0}
    if method == "p3":
        opts["rho"] = 0.1
    rec = fit(ds, method, options=opts)
    b = bound_model(rec, check=True)
    # the MLP's bound uses its best verified constant (product / ECLipsE-Fast / LipSDP-Neuron)
    assert b.l_f is not None and b.certified
    assert b.l_f == min(c["value"] for c in certified_bounds(load_predictor(rec)))
    obs = b["check"]["observed_sup_error"]
    assert obs <= b["sup_error_bound_data"]["upper"] and obs <= b["sup_error_bound_tight"]
    assert b.sup_error_bound_best <= b["sup_error_bound_tight"]


@pytest.mark.parametrize("method", ["p1", "mse"])
@pytest.mark.parametrize("m", [Metric("l1", (3.0, 0.2, 1.0)), Metric("linf", (0.7, 1.3, 4.0))], ids=["wl1", "wlinf"])
def test_networks_certified_in_the_metric(method, m):
    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (150, 3))
    data = lipfit.from_arrays(x, np.c_[np.sin(2 * x[:, 0]) + 0.3 * x[:, 1], np.cos(x[:, 2]) * x[:, 0]],
                              domain=Box.from_arrays([-1.0] * 3, [1.0] * 3))
    model = lipfit.fit(data, method, metric=m.name, input_weights=",".join(map(str, m.w(3))), width=16, depth=2,
                       steps=60, seed=0)
    pred = load_predictor(model.record)
    bounds = certified_bounds(pred)
    assert bounds
    np.testing.assert_array_equal(pred.field()(x), pred.predict(x))  # the ODE path, the same bits
    slope = pair_slopes(model.predict, m, np.random.default_rng(9))
    for b in bounds:
        assert slope <= b["value"], b


def test_lipnet_eps_auto_is_scored_by_the_extension_and_uses_the_tolerant_constant():
    ds = sample(plan_sample(None, "sine", False, None, 80, "uniform", 0.1, 0))
    rec = fit(ds, "p3", options={"eps": "auto", "seed": 0, "width": 8, "depth": 2, "steps": 40, "polish": 0})
    auto = rec.config["auto"]
    assert "midpoint" in auto["scored_by"] and rec.config["eps"] == auto["chosen"]
    assert rec.config["lipschitz_reference"] < ds.lipschitz_data
    assert rec.certificate.upper <= rec.config["lipschitz_reference"] * 1.1 * (1 + 1e-12)


def test_sandwich_fused_evaluation_is_the_certified_layers_to_rounding():
    """A Sandwich LipNet multiplies adjacent layers' matrices once; the map agrees with applying
    the certified layers one by one to 1e-12 (the claim the docs make)."""
    from lipfit_lipnet.network import LipNet, NetConfig

    torch.manual_seed(0)
    net = LipNet(NetConfig(3, 2, "sandwich", 16, 3, "relu", True), 2.0, np.zeros(3), np.zeros(2)).double().eval()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.3 * torch.randn_like(p))
    x = 3 * torch.randn(500, 3, dtype=torch.float64)
    with torch.no_grad():
        fused = net(x)
        s = torch.exp(0.5 * net.log_eta)
        h = s * (x - net.x_shift)
        for layer in net.hidden:
            h = layer(h)
        by_layer = s * net.out(h) + net.out_bias + net.y_shift
    scale = float(by_layer.abs().max())
    assert float((fused - by_layer).abs().max()) <= 1e-12 * scale


def test_a_lipnet_with_its_residual_extension_interpolates_at_the_sum_of_the_certificates():
    ds = sample(plan_sample(None, "paper", False, None, 80, "uniform", 0.0, 0))
    net = lipfit.fit(ds, "p1", width=16, depth=2, steps=150, seed=0)
    assert np.linalg.norm(net.predict(ds.x) - ds.y, axis=1).max() > 1e-3  # a short fit: far from the data
    model = net.with_residual_extension()
    row = model.certify(effort="quick")
    assert row["train"]["max"] <= 1e-12 * np.abs(ds.y).max()
    parts = [p["certified_upper"] for p in row["lipschitz"]["parts"]]
    assert parts[0] == net.certified_lipschitz and row["lipschitz"]["certified_upper"] >= sum(parts)
    assert row["lipschitz"]["empirical_lower"] <= row["lipschitz"]["certified_upper"]
    assert model.bound(check=True)["check"]["within_best_bound"]
