"""Floating-point margins that make computations proofs: checked against exact rational arithmetic."""

from fractions import Fraction

import numpy as np
import pytest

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


def test_contraction_verifier_rejects_a_metric_that_fails():
    from lipfit.bounds.contraction import verified

    j = np.array([[[-1.0, 0.0], [0.0, -1.0]]])
    p = np.eye(2)
    assert verified(j, p, 0.999)
    assert not verified(j, p, 1.0)  # J^T P + P J + 2 c P = 0: not definite, never "proven"
    assert not verified(j, p, 1.001)


def test_inflate_and_deflate_bound_every_exact_result_they_cover():
    """For a float v from k roundings, every exact T with v = T prod(1 + d_i), |d_i| <= u, lies
    in [v (1 - gamma_k), v (1 + gamma_k)]: the margins must contain that interval, checked in
    exact rational arithmetic, on normal, subnormal, zero and huge values."""

    from lipfit.exact.rigor import UNIT_ROUNDOFF, deflate_array, inflate_array

    rng = np.random.default_rng(11)
    values = np.concatenate([rng.random(300) * 10.0 ** rng.integers(-300, 300, 300),
                             [0.0, 5e-324, 2.2e-308, 1e-310, 1.0, 1.7e308 / 2, 3.0]])
    u = Fraction(UNIT_ROUNDOFF)
    for k in (0, 1, 2, 5, 30, 64, 1000):
        up, down = inflate_array(values, k), deflate_array(values, k)
        for v, hi, lo in zip(values, up, down):
            exact_hi = Fraction(float(v)) / (1 - u) ** k     # the largest T with fl chain v
            exact_lo = Fraction(float(v)) / (1 + u) ** k
            assert Fraction(float(hi)) >= exact_hi and Fraction(float(lo)) <= exact_lo, (v, k)
    assert np.isinf(inflate_array(np.inf, 3)) and np.isnan(inflate_array(np.nan, 3))
    with pytest.raises(ValueError):
        inflate_array(1.0, 10**8)
