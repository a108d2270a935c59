import numpy as np
import pytest

from lipfit.errors import LipfitError
from lipfit.systems.registry import evaluate, registered_systems, resolve_generator

SYSTEMS = registered_systems()


@pytest.mark.parametrize("name", sorted(SYSTEMS))
def test_system_shapes_and_jacobian(name):
    s = SYSTEMS[name]
    rng = np.random.default_rng(0)
    box = s.domain
    x = box.lo + rng.random((200, box.dim)) * box.widths
    y = evaluate(s, x)
    assert y.shape[0] == 200 and np.all(np.isfinite(y))
    if s.jacobian is not None:  # analytic Jacobian agrees with central differences
        h = 1e-6
        j = s.jacobian(x[:20])
        for k in range(box.dim):
            e = np.zeros(box.dim)
            e[k] = h
            fd = (evaluate(s, x[:20] + e) - evaluate(s, x[:20] - e)) / (2 * h)
            np.testing.assert_allclose(j[:, :, k], fd, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("name", sorted(n for n, s in SYSTEMS.items() if s.lipschitz is not None))
def test_exact_lipschitz_constants_against_dense_jacobians(name):
    """The stated constant is never exceeded by Jacobian norms at dense points, and is attained
    (within 2%) by some of them, including the box vertices."""
    s = SYSTEMS[name]
    box = s.domain
    rng = np.random.default_rng(1)
    x = np.vstack([box.lo + rng.random((20000, box.dim)) * box.widths, box.vertices()])
    norms = np.linalg.norm(s.jacobian(x), ord=2, axis=(1, 2))
    exact = s.known_lipschitz(box)
    assert norms.max() <= exact * (1 + 1e-12)
    assert norms.max() >= 0.98 * exact


def test_paper_constant():
    s = SYSTEMS["paper"]
    assert abs(s.known_lipschitz(s.domain) - 5.284732) < 1e-6


def test_user_generator_needs_permission(tmp_path):
    f = tmp_path / "mygen.py"
    f.write_text("import numpy as np\ndef g(x):\n    return x.sum(axis=1)\n")
    spec = f"{f}:g"
    with pytest.raises(LipfitError, match="user code"):
        resolve_generator(spec)
    s = resolve_generator(spec, allow_import=True)
    assert evaluate(s, np.ones((3, 2))).tolist() == [[2.0], [2.0], [2.0]]


def test_unknown_generator_lists_choices():
    with pytest.raises(LipfitError) as err:
        resolve_generator("nope")
    assert "paper" in str(err.value) and err.value.exit_code == 2


def test_generator_failures_are_clean_errors(tmp_path):
    f = tmp_path / "bad.py"
    f.write_text("def g(x):\n    raise ValueError('boom')\ndef h(x):\n    return x[:1]\n")
    with pytest.raises(LipfitError, match="boom"):
        evaluate(resolve_generator(f"{f}:g", True), np.ones((3, 2)))
    with pytest.raises(LipfitError, match="shape"):
        evaluate(resolve_generator(f"{f}:h", True), np.ones((3, 2)))
