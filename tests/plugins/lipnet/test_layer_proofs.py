"""The LipNet plugin's certificate proofs: the Sandwich layer's LMI and its fallback, and the MLP
bounds' verifier, against sampled Jacobians (each a lower bound of the true constant)."""

import numpy as np
import pytest
import torch


def test_sandwich_lmi_proof_and_its_fallback():
    """A genuine Sandwich layer passes the LMI (factor 1 + tiny); weights without the Sandwich
    identity make every tried T fail, and the fallback ||W1|| ||W2|| is returned, still a bound."""
    from lipfit_lipnet.layers import SandwichLayer, sandwich_lmi_factor, spectral_norm

    torch.manual_seed(0)
    layer = SandwichLayer(4, 8).double().eval()
    with torch.no_grad():
        layer.d.add_(0.3 * torch.randn_like(layer.d))
    assert 1.0 <= layer.certified_factor() <= 1 + 1e-7
    w1t, w2t = (t.detach() for t in layer.explicit())
    psi = torch.exp(layer.d.detach())
    w1, w2 = 3 * w1t.T, w2t.T  # the identity A A^T + B B^T = I no longer holds
    f = sandwich_lmi_factor(w1, w2, psi)
    assert f == pytest.approx(spectral_norm(w1) * spectral_norm(w2), rel=1e-12)
    x = torch.randn(400, 4, dtype=torch.float64)
    xp = x + 1e-4 * torch.randn_like(x)

    def g(h):
        return torch.relu(h @ w1.T) @ w2.T

    ratio = torch.linalg.vector_norm(g(x) - g(xp), dim=1) / torch.linalg.vector_norm(x - xp, dim=1)
    assert float(ratio.max()) <= f and f > 1.5


def _mlp(seed=0):
    g = torch.Generator().manual_seed(seed)
    dims = [3, 12, 12, 2]
    return [torch.randn(b, a, generator=g, dtype=torch.float64) / np.sqrt(a) for a, b in zip(dims[:-1], dims[1:])]


def _lipschitz_lower(ws, n=3000, seed=0):
    """max over random points of ||J(x)||_2 for the ReLU MLP (a lower bound of its constant)."""
    rng = np.random.default_rng(seed)
    best = 0.0
    for x in rng.normal(size=(n, ws[0].shape[1])):
        j = np.eye(ws[0].shape[1])
        h = x
        for w in ws[:-1]:
            z = w.numpy() @ h
            d = (z > 0).astype(float)
            j = (d[:, None] * w.numpy()) @ j
            h = np.maximum(z, 0)
        best = max(best, np.linalg.norm(ws[-1].numpy() @ j, 2))
    return best


def test_mlp_verifier_rejects_an_infeasible_certificate():
    from lipfit_lipnet.mlp_bounds import _verified, eclipse_fast, verify

    ws = _mlp()
    low = _lipschitz_lower(ws)
    ecl, ts = eclipse_fast(ws)
    assert ecl is not None and ecl >= low
    for scale in (0.99, 0.9, 0.5):  # below the true constant no multipliers can prove it
        rho = (scale * low) ** 2
        assert not verify(ws, ts, rho)
        for k in range(5):
            g = torch.Generator().manual_seed(k)
            rand_ts = [torch.rand(t.shape, generator=g, dtype=torch.float64) * 10 for t in ts]
            assert not verify(ws, rand_ts, rho)
    assert _verified(ws, ts, ecl**2) >= low


def test_lipsdp_does_not_depend_on_the_clock(monkeypatch):
    """The certificate is a function of the weights: a clock running 100 s per reading changes nothing."""
    import time

    from lipfit_lipnet import mlp_bounds

    ws = _mlp(3)
    _, ts = mlp_bounds.eclipse_fast(ws)
    a = mlp_bounds.lipsdp_neuron(ws, ts)
    clock = iter(range(0, 10**9, 100))
    monkeypatch.setattr(time, "perf_counter", lambda: float(next(clock)))
    b = mlp_bounds.lipsdp_neuron(ws, ts)
    assert a == b and a is not None and a >= _lipschitz_lower(ws)


def test_lipsdp_surrogate_gradient_is_rhos():
    """The linear surrogate's gradient in log T equals central finite differences of rho itself."""
    from lipfit_lipnet import mlp_bounds

    ws = _mlp(5)
    _, ts = mlp_bounds.eclipse_fast(ws)
    log_t = [torch.log(t * 1.05).clone().requires_grad_(True) for t in ts]
    rho, surrogate = mlp_bounds._rho(ws, log_t)
    surrogate.backward()
    h = 1e-6
    for layer, unit in ((0, 0), (0, 3), (len(ts) - 1, 1)):
        values = []
        for sign in (1, -1):
            shifted = [v.detach().clone() for v in log_t]
            shifted[layer][unit] += sign * h
            values.append(mlp_bounds._rho(ws, shifted)[0])
        fd = (values[0] - values[1]) / (2 * h)
        assert abs(float(log_t[layer].grad[unit]) - fd) <= 1e-5 * max(1.0, abs(fd)), (layer, unit, fd)
