"""Batched evaluation of the QP extensions (lipfit_extension.faces): the interior-point face guess
against the exact active-set solver, and the batched path against the one-at-a-time path (forced
by a guess that accepts nothing), for Kirszbraun's extension and the smooth model's conv(h)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("lipfit_extension")
from lipfit.data.lipdata import lipschitz_data_reference  # noqa: E402
from lipfit_extension import faces, kirszbraun, smooth_conv  # noqa: E402
from lipfit_extension.kirszbraun import Kirszbraun, simplex_qp  # noqa: E402

from tests.helpers import random_data  # noqa: E402


def _nothing_guessed(c, d, **_):
    return np.zeros(c.shape, dtype=bool)


def test_the_batched_guess_finds_the_exact_solvers_face():
    """On random simplex QPs (24 weights, rank-4 curvature) the interior-point guess is the
    support of the active-set solver's minimiser for nearly all of them."""
    rng = np.random.default_rng(0)
    g_n, k, p = 300, 24, 4
    c = rng.normal(size=(g_n, k))
    d = rng.normal(size=(g_n, k, p))
    guess = faces.simplex_qp_batch(c, d)
    exact = np.array([simplex_qp(c[r], d[r]) > 0 for r in range(g_n)])
    agree = (guess == exact).all(axis=1).mean()
    assert agree >= 0.95, agree


def test_face_maps_solve_the_face_kkt_system():
    """l0 + l1 q' minimises (a - b q') . lam + ||D^T lam||^2 on sum(lam) = 1: the gradient is a
    multiple of the ones vector there, and a face with two equal rows is flagged singular."""
    rng = np.random.default_rng(1)
    d = rng.normal(size=(5, 3, 4))
    a = rng.normal(size=(5, 3))
    b = rng.normal(size=(5, 3, 2))
    l0, l1, regular = faces.face_maps(d, a, b)
    assert regular.all()
    q = rng.normal(size=(5, 2))
    lam = faces.map_weights(l0, l1, q)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    grad = a - np.einsum("gkn,gn->gk", b, q) + 2 * np.einsum("gkp,gp->gk", d, np.einsum("gk,gkp->gp", lam, d))
    np.testing.assert_allclose(grad - grad.mean(axis=1, keepdims=True), 0.0, atol=1e-10)
    d[0, 1] = d[0, 0]
    a[0, 1] = a[0, 0]
    assert not faces.face_maps(d, a, b)[2][0]


@pytest.mark.parametrize("dim, out", [(2, 2), (3, 3)])
def test_kirszbraun_batched_values_equal_the_one_at_a_time_values(monkeypatch, dim, out):
    rng = np.random.default_rng(dim)
    x, y = random_data(rng, 120, dim, out)
    q = rng.uniform(-1.5, 1.5, (300, dim))
    L = lipschitz_data_reference(x, y).value
    k = Kirszbraun(x, y, L)
    assert k._batch(q, np.empty((q.shape[0], out)), np.arange(q.shape[0])).mean() > 0.9  # the batch does the work
    batched = k(q)
    monkeypatch.setattr(kirszbraun, "simplex_qp_batch", _nothing_guessed)
    alone = Kirszbraun(x, y, L)(q)
    np.testing.assert_allclose(batched, alone, rtol=0, atol=1e-13)


def _smooth_jet(rng, n=80):
    """A jet of a smooth function of two inputs (values and gradients of a sine plus a quadratic)
    and M slightly above its Gamma: the arguments of ``smooth_conv.pieces``."""
    from lipfit_extension.smooth import wells_gamma

    x = rng.uniform(-1, 1, (n, 2))
    w = np.array([1.0, -0.5])
    f = np.sin(x @ w) + 0.2 * (x**2).sum(axis=1)
    g = np.cos(x @ w)[:, None] * w + 0.4 * x
    return x, f, g, wells_gamma(x, f, g)[0] * (1 + 1e-9)


def test_smooth_values_do_not_depend_on_the_batch_or_the_path(monkeypatch):
    """The same values (and gradients) in one batch, in reverse order, and one at a time; each
    fresh set of pieces starts with no cached face maps."""
    rng = np.random.default_rng(3)
    jet = _smooth_jet(rng)
    q = rng.uniform(-1.3, 1.3, (200, 2))
    assert smooth_conv._batch(smooth_conv.pieces(*jet), q)[3].mean() > 0.9  # the batch does the work
    together = smooth_conv.conv_values(smooth_conv.pieces(*jet), q)
    reverse = smooth_conv.conv_values(smooth_conv.pieces(*jet), q[::-1])
    monkeypatch.setattr(smooth_conv, "simplex_qp_batch", _nothing_guessed)
    alone = smooth_conv.conv_values(smooth_conv.pieces(*jet), q)
    scale = 1.0 + float(np.abs(together[0]).max())
    for other in (alone, tuple(v[::-1] for v in reverse)):
        np.testing.assert_allclose(together[0], other[0], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(together[1], other[1], rtol=0, atol=1e-9 * scale)
    assert together[2].max() <= smooth_conv.CLOSED * (scale + 1)


def test_evaluators_pickle_without_their_cache():
    """Both QP evaluators pickle (scikit-learn's estimators must), and a copy evaluates alike."""
    import pickle

    rng = np.random.default_rng(4)
    x, y = random_data(rng, 60, 2, 2)
    k = Kirszbraun(x, y, lipschitz_data_reference(x, y).value)
    pc = smooth_conv.pieces(*_smooth_jet(rng))
    q = rng.uniform(-1, 1, (20, 2))
    kv, sv = k(q), smooth_conv.conv_values(pc, q)[0]
    k2, pc2 = pickle.loads(pickle.dumps(k)), pickle.loads(pickle.dumps(pc))
    np.testing.assert_array_equal(k2(q), kv)
    np.testing.assert_array_equal(smooth_conv.conv_values(pc2, q)[0], sv)
