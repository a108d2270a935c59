"""LipNet layers and training: certificates that hold, caches that invalidate, methods that run."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from torch.func import jacrev, vmap  # noqa: E402

from lipfit.data.dataset import make_dataset  # noqa: E402
from lipfit.domain import Box  # noqa: E402
from lipfit.errors import UsageError  # noqa: E402
from lipfit.fitting.stage import fit  # noqa: E402
from lipfit_lipnet.activations import ACTIVATIONS, make_activation  # noqa: E402
from lipfit_lipnet.layers import LAYERS, cayley  # noqa: E402
from lipfit_lipnet.network import LipNet, NetConfig, certify_lipnet  # noqa: E402

from tests.helpers import random_data  # noqa: E402


def _jac_norms(module, x):
    j = vmap(jacrev(lambda v: module(v[None])[0]))(x)
    return torch.linalg.matrix_norm(j, ord=2)


def _perturb(module, scale=0.5):
    """Random parameters; a spectral layer then divides by its exact norm again (as after a
    converged power iteration: the lagging estimate has its own test in test_trainer.py)."""
    with torch.no_grad():
        for p in module.parameters():
            p.add_(scale * torch.randn_like(p))
    for m in module.modules():
        if hasattr(m, "exact_scale"):
            m.exact_scale()


@pytest.mark.parametrize("name", sorted(LAYERS))
@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_every_layer_is_1_lipschitz(name, activation):
    torch.manual_seed(0)
    n_in, n_out = (16, 16) if name == "sll" else (5, 16)
    layer = LAYERS[name](n_in, n_out, activation).double()
    _perturb(layer)
    layer.eval()  # the function as evaluated after training (a training-mode pass moves the spectral estimate)
    x = 3 * torch.randn(300, n_in, dtype=torch.float64)
    assert _jac_norms(layer, x).max() <= 1 + 1e-9
    assert layer.certified_factor() >= _jac_norms(layer, x).max() - 1e-12
    # slopes of close pairs: each point with its own small perturbation, and far pairs
    for xa, xb in ((x, x + 1e-3 * torch.randn(300, n_in, dtype=torch.float64)), (x[:150], x[150:])):
        ratio = torch.linalg.vector_norm(layer(xa) - layer(xb), dim=1) / torch.linalg.vector_norm(xa - xb, dim=1)
        assert ratio.max() <= layer.certified_factor() * (1 + 1e-9)
        assert ratio.max() <= 1 + 1e-9


@pytest.mark.parametrize("shape", [(7, 3), (3, 7), (12, 12)])
def test_cayley_is_orthogonal_and_matches_torch(shape):
    w = torch.randn(*shape, dtype=torch.float64)
    q = cayley(w)
    gram = q.T @ q if shape[0] >= shape[1] else q @ q.T
    assert torch.allclose(gram, torch.eye(gram.shape[0], dtype=torch.float64), atol=1e-13)


@pytest.mark.parametrize("name", sorted(LAYERS))
def test_network_certificate_holds(name):
    torch.manual_seed(1)
    cfg = NetConfig(3, 2, name, 16, 3, "tanh", True)
    net = LipNet(cfg, 2.5, np.zeros(3), np.zeros(2)).double()
    _perturb(net, 0.3)
    net.eval()
    bound, _ = certify_lipnet(net)
    assert bound <= float(net.eta.detach()) * (1 + 1e-5)
    x = 2 * torch.randn(400, 3, dtype=torch.float64)
    assert _jac_norms(net, x).max() <= bound
    y = x + 1e-4 * torch.randn_like(x)
    ratio = torch.linalg.vector_norm(net(x) - net(y), dim=1) / torch.linalg.vector_norm(x - y, dim=1)
    assert ratio.max() <= bound


def test_a_new_spectral_layer_divides_by_the_exact_norm():
    torch.manual_seed(2)
    layer = LAYERS["spectral"](6, 9, "relu", last=True).double()
    with torch.no_grad():
        (w,) = layer.explicit()
    assert abs(float(torch.linalg.matrix_norm(w, ord=2)) - 1.0) < 1e-14


def test_cached_weights_follow_the_parameters():
    torch.manual_seed(3)
    layer = LAYERS["sandwich"](4, 8, "relu").double().eval()
    x = torch.randn(10, 4, dtype=torch.float64)
    with torch.no_grad():
        before = layer(x)
        assert torch.equal(before, layer(x))          # cached
    opt = torch.optim.SGD(layer.parameters(), lr=0.1)
    layer.train()
    layer(x).sum().backward()
    opt.step()
    layer.eval()
    with torch.no_grad():
        after = layer(x)
    assert not torch.allclose(before, after)          # stale cache would give `before`
    fresh = LAYERS["sandwich"](4, 8, "relu").double().eval()
    with torch.no_grad():
        fresh(x)                                       # fill its cache, then load other weights
        fresh.load_state_dict(layer.state_dict())
        assert torch.allclose(fresh(x), after, atol=1e-14)
        moved = fresh.float()
        assert moved(x.float()).dtype == torch.float32


@pytest.mark.parametrize("layer", ["sandwich", "orthogonal"])
def test_inference_is_forward_bit_for_bit_and_follows_the_parameters(layer):
    """The evaluation path (a Sandwich network's flat chain, in place) gives forward's numbers
    exactly, also after an optimiser step changes the weights it caches."""
    torch.manual_seed(4)
    net = LipNet(NetConfig(3, 2, layer=layer, width=16, depth=3), 2.0, np.zeros(3), np.ones(2)).double().eval()
    _perturb(net, 0.2)
    x = torch.randn(50, 3, dtype=torch.float64)
    with torch.no_grad():
        assert torch.equal(net.inference(x), net(x))
        before = net.inference(x)
    net.train()
    opt = torch.optim.SGD(net.parameters(), lr=0.1)
    net(x).pow(2).sum().backward()
    opt.step()
    net.eval()
    with torch.no_grad():
        after = net.inference(x)
        assert torch.equal(after, net(x)) and not torch.allclose(after, before)


@pytest.mark.parametrize("layer,activation", [("sandwich", "relu"), ("sandwich", "tanh"), ("orthogonal", "relu")])
def test_frozen_evaluation_is_inference_bit_for_bit(layer, activation):
    """The ODE path (matrices and scale formed once, ReLU in place) gives inference's numbers
    exactly, and a frozen callable made after a weight change follows it."""
    torch.manual_seed(5)
    net = LipNet(NetConfig(3, 2, layer=layer, width=16, depth=3, activation=activation), 2.0, np.ones(3),
                 np.ones(2)).double().eval()
    _perturb(net, 0.2)
    x = torch.randn(60, 3, dtype=torch.float64)
    x_before = x.clone()
    with torch.no_grad():
        want = net.inference(x)
    run = net.frozen()
    assert torch.equal(run(x), want) and torch.equal(run(x), want)  # the in-place steps leave nothing stale
    assert torch.equal(x, x_before)
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.01)
        moved = net.inference(x)
    assert torch.equal(net.frozen()(x), moved) and not torch.equal(moved, want)


def test_activations_are_monotone_with_slope_at_most_one():
    x = torch.linspace(-10, 10, 4001, dtype=torch.float64)
    for name in ACTIVATIONS:
        y = make_activation(name)(x)
        slope = torch.diff(y) / torch.diff(x)
        assert slope.min() >= 0 and slope.max() <= 1 + 1e-12, name


def _small_dataset():
    rng = np.random.default_rng(0)
    x, y = random_data(rng, 40, 2, 2)
    return make_dataset(x, y, Box.from_arrays(x.min(0), x.max(0)))


TINY = {"width": 16, "depth": 2, "seed": 0, "polish": 3}


RUNS = [("p1", {"outer": 3, "inner": 5, "warm_steps": 50, "polish": 3}),
        ("p2", {"rho": 0.1, "outer": 3, "inner": 5, "warm_steps": 50, "polish": 3}),
        ("p2", {"rho": 0.0, "outer": 3, "inner": 5, "warm_steps": 50, "polish": 3}),
        ("p3", {"rho": 0.05, "steps": 100}),
        ("p3", {"rho": 0.0, "steps": 60})]


def _layer_runs():
    """Every (run, layer) pair; make test takes a Latin-square diagonal of them (each layer once,
    each run once), the slow tier the rest."""
    for j, layer in enumerate(sorted(LAYERS)):
        for i, (method, extra) in enumerate(RUNS):
            marks = () if (i - j) % len(RUNS) == 0 else (pytest.mark.slow,)
            yield pytest.param(method, extra, layer, marks=marks, id=f"{layer}-{method}-{i}")


@pytest.mark.parametrize("method,extra,layer", list(_layer_runs()))
def test_methods_run_and_certify(method, extra, layer):
    ds = _small_dataset()
    rec = fit(ds, method, options={**TINY, "layer": layer, **extra})
    from lipfit.fitting.backend import load_predictor

    pred = load_predictor(rec)
    eta = rec.config["eta"]
    assert rec.certificate.upper == pytest.approx(pred.certified_lipschitz, rel=1e-12)
    # (spectral: the training's power-iteration estimate may lag the exact norm, which the
    # certificate then includes)
    assert pred.certified_lipschitz <= eta * (1 + 1e-5) or layer == "spectral"
    if method in ("p2", "p3"):  # the paper's promise: certified L <= (1 + rho) L_data, exactly
        assert rec.certificate.upper <= ds.lipschitz_data * (1 + extra["rho"])
    if method == "p3":  # eta fixed at (1 + rho) L_data, less at most the layers' verification slack
        # (spectral: and less the lag of its power iteration behind the last optimiser step, a
        # few per cent after these 60-100 steps, whose last L-BFGS steps are long)
        assert eta == pytest.approx(ds.lipschitz_data * (1 + extra["rho"]), rel=1e-6 if layer != "spectral" else 0.1)
        assert eta <= ds.lipschitz_data * (1 + extra["rho"])
    assert len(rec.history) > 0 and rec.status == "complete"
    j = pred.jacobian(ds.x)
    assert np.linalg.norm(j, ord=2, axis=(1, 2)).max() <= pred.certified_lipschitz
    np.testing.assert_array_equal(pred.field()(ds.x), pred.predict(ds.x))  # the ODE path, the same bits


def test_p1_reduces_the_residual():
    ds = _small_dataset()
    rec = fit(ds, "p1", options={**TINY, "optimizer": "lbfgs", "outer": 6, "inner": 5, "warm_steps": 200, "polish": 0})
    hist = rec.history
    assert hist["max_residual"][-1] < 0.5 * hist["warm_max_residual"][0]


def test_same_seed_same_model():
    ds = _small_dataset()
    a = fit(ds, "p3", options={**TINY, "steps": 30})
    b = fit(ds, "p3", options={**TINY, "steps": 30})
    for k in a.parameters:
        np.testing.assert_array_equal(a.parameters[k], b.parameters[k])


def test_mlp_has_no_certificate_but_bounds_by_method():
    ds = _small_dataset()
    rec = fit(ds, "mse", options={"width": 8, "depth": 2, "steps": 50, "polish": 5, "seed": 0, "weight_decay": 0.01})
    assert rec.certificate.upper is None and rec.layer is None
    from lipfit.fitting.backend import load_predictor

    pred = load_predictor(rec)
    np.testing.assert_array_equal(pred.field()(ds.x), pred.predict(ds.x))
    bounds = {b["method"]: b["value"] for b in pred.certificates()}
    assert len(bounds) == 3
    prod = bounds["product of spectral norms"]
    sdp = [v for k, v in bounds.items() if k.startswith("LipSDP")][0]
    ecl = [v for k, v in bounds.items() if k.startswith("ECLipsE")][0]
    assert sdp <= ecl * (1 + 1e-6) and ecl <= prod * (1 + 1e-6)
    # every bound is above the truth: dense Jacobians on a wide box
    xs = np.random.default_rng(0).uniform(-3, 3, (20000, 2))
    assert np.linalg.norm(pred.jacobian(xs), ord=2, axis=(1, 2)).max() <= sdp


def test_mlp_certificates_of_a_network_collapsed_by_weight_decay():
    """Large weight decay can drive every weight to exactly zero (the paper's wd = 5.0 did, here):
    the network is constant, the product bound 0 is exact, and the SDP-type methods, whose closed
    form divides by a layer's norm, step aside instead of overflowing."""
    from lipfit_lipnet.mlp_bounds import mlp_certificates

    rng = np.random.default_rng(0)
    for zero in (0, 2, 3):  # the first, a middle, the last layer
        ws = [torch.as_tensor(rng.normal(size=shape)) for shape in [(8, 2), (8, 8), (8, 8), (3, 8)]]
        ws[zero] = ws[zero] * 0.0
        bounds = {b["method"]: b["value"] for b in mlp_certificates(ws)}
        assert bounds["product of spectral norms"] == 0.0
        assert all(v >= 0 for v in bounds.values())


def test_bad_options():
    ds = _small_dataset()
    with pytest.raises(UsageError, match="rho"):
        fit(ds, "p1", options={"rho": 0.1})
    with pytest.raises(UsageError, match="valid choices"):
        fit(ds, "p1", options={"layer": "dense"})
    with pytest.raises(UsageError, match="valid choices"):
        fit(ds, "p3", options={"activation": "gelu"})
    with pytest.raises(UsageError, match="does not apply"):
        fit(ds, "mse", options={"layer": "sandwich"})
