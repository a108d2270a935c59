"""Floating-point margins that make computations proofs: checked against exact rational arithmetic."""

from fractions import Fraction

import numpy as np
import pytest
import torch

from lipfit.exact.rigor import eigenvalue_upper, positive_definite, product_error, spectral_norm_upper


def _sylvester(a: list[list[Fraction]]) -> bool:
    """Positive definiteness of a symmetric rational matrix: every leading minor > 0 (exact)."""
    def det(rows):
        rows = [r[:] for r in rows]
        d = Fraction(1)
        for c in range(len(rows)):
            p = next((r for r in range(c, len(rows)) if rows[r][c] != 0), None)
            if p is None:
                return Fraction(0)
            if p != c:
                rows[c], rows[p] = rows[p], rows[c]
                d = -d
            d *= rows[c][c]
            for r in range(c + 1, len(rows)):
                f = rows[r][c] / rows[c][c]
                rows[r] = [rows[r][k] - f * rows[c][k] for k in range(len(rows))]
        return d

    return all(det([row[:k] for row in a[:k]]) > 0 for k in range(1, len(a) + 1))


def _exactly_positive_definite(m: np.ndarray) -> bool:
    """The symmetric part of the float64 matrix m, in exact rationals."""
    n = m.shape[0]
    return _sylvester([[(Fraction(float(m[i, j])) + Fraction(float(m[j, i]))) / 2 for j in range(n)]
                       for i in range(n)])


def test_positive_definite_never_accepts_a_matrix_that_is_not():
    """Near-singular 3x3 matrices, both sides of the boundary: a proof is never wrong, while plain
    Cholesky in float64 does accept some matrices that are exactly indefinite."""
    rng = np.random.default_rng(0)
    plain_wrong = accepted = 0
    for k in range(3000):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = np.array([1.0, rng.uniform(0.1, 1), rng.choice([-1, 1]) * 10 ** rng.uniform(-17, -13)])
        m = (q * lam) @ q.T
        exact = _exactly_positive_definite(m)
        if positive_definite(m):
            accepted += 1
            assert exact, m
        try:
            np.linalg.cholesky((m + m.T) / 2)
            plain_wrong += not exact
        except np.linalg.LinAlgError:
            pass
    assert plain_wrong > 0  # the margin is needed: plain Cholesky is fooled here
    well = np.diag([1.0, 0.5, 1e-6])
    assert positive_definite(well) and not positive_definite(-well)
    assert positive_definite(np.diag([1.0, 1e-20, 1.0]))  # scaling to unit diagonal keeps this provable
    assert not positive_definite(np.array([[1.0, 1.0], [1.0, 1.0]]))


def test_uncertainty_is_charged():
    m = np.diag([1.0, 1e-6])
    assert positive_definite(m, 1e-7) and not positive_definite(m, 2e-6)


@pytest.mark.parametrize("shape", [(3, 3), (4, 2), (2, 5)])
def test_spectral_norm_upper_is_proven_against_exact_arithmetic(shape):
    """s^2 I - W^T W, formed exactly from W's float64 entries, is positive definite: s >= ||W||_2."""
    rng = np.random.default_rng(1)
    for _ in range(40):
        w = rng.normal(size=shape)
        s = spectral_norm_upper(w)
        tall = w if shape[0] >= shape[1] else w.T
        wf = [[Fraction(float(v)) for v in row] for row in tall]
        n = len(wf[0])
        s2 = Fraction(s) ** 2
        exact = [[s2 * (i == j) - sum(r[i] * r[j] for r in wf) for j in range(n)] for i in range(n)]
        assert _sylvester(exact)
        assert s <= np.linalg.norm(w, 2) * (1 + 1e-12)


def test_margins_grow_with_the_dimension():
    rng = np.random.default_rng(2)
    rel = []
    for n in (4, 64, 256):
        q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        rel.append(spectral_norm_upper(q) - 1.0)
    assert 0 < rel[0] < rel[1] < rel[2] < 1e-9
    lam = eigenvalue_upper(np.diag([3.0, 1.0]), 1e-3)
    assert 3.001 <= lam < 3.01
    a = rng.normal(size=(5, 7))
    assert product_error(a, a.T) >= np.abs(a @ a.T - (a.astype(np.longdouble) @ a.T.astype(np.longdouble))).max()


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


def test_contraction_verifier_rejects_a_metric_that_fails():
    from lipfit.bounds.contraction import verified

    j = np.array([[[-1.0, 0.0], [0.0, -1.0]]])
    p = np.eye(2)
    assert verified(j, p, 0.999)
    assert not verified(j, p, 1.0)  # J^T P + P J + 2 c P = 0: not definite, never "proven"
    assert not verified(j, p, 1.001)
