import numpy as np
import pytest

from lipfit.data.sampling import DESIGNS, grid_points, plan_sample, sample, sample_inputs
from lipfit.domain import Box, load_domain
from lipfit.errors import LipfitError, UsageError
from lipfit.systems.registry import evaluate, registered_systems

from tests.helpers import BOX


def test_paper_recipe():
    spec = load_domain(BOX)
    ds = sample(plan_sample(spec, None, False, 3, 500, "uniform", None, 0))
    assert ds.n_points == 527 and ds.n_in == 3 and ds.n_out == 3
    grid = grid_points(spec.box, 3)
    assert {tuple(r) for r in grid} <= {tuple(r) for r in ds.x}
    assert set(np.unique(grid[:, 1])) == {-10.0, 0.0, 10.0}
    np.testing.assert_array_equal(ds.y, evaluate(registered_systems()["paper"], ds.x))
    assert 3.9 < ds.lipschitz_data < 5.0  # the recipe's range over seeds (never pinned to 4.3282)


@pytest.mark.parametrize("scheme", sorted(DESIGNS))
def test_schemes_stay_in_box_and_repeat_with_seed(scheme):
    box = Box((-1.0, 0.0), (1.0, 5.0))
    spec_kwargs = dict(n=64, scheme=scheme)
    from lipfit.data.sampling import SampleRequest

    s = registered_systems()["linear"]
    a = sample_inputs(SampleRequest(box, s, None, seed=7, **spec_kwargs))
    b = sample_inputs(SampleRequest(box, s, None, seed=7, **spec_kwargs))
    c = sample_inputs(SampleRequest(box, s, None, seed=8, **spec_kwargs))
    assert a.shape == (64, 2) and np.all(box.contains(a))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_maximin_shrinks_the_covering_radius():
    from scipy.spatial import cKDTree

    from lipfit.data.sampling import SampleRequest

    box = Box((0.0, 0.0), (1.0, 1.0))
    s = registered_systems()["linear"]
    probe = np.random.default_rng(0).random((50000, 2))

    def h(scheme):
        x = sample_inputs(SampleRequest(box, s, None, 100, scheme, seed=1))
        return cKDTree(x).query(probe)[0].max()

    assert h("maximin") < 0.8 * h("uniform")


def test_noise_is_bounded():
    spec = load_domain(BOX)
    ds = sample(plan_sample(spec, None, False, None, 300, "sobol", 0.05, 3))
    err = np.linalg.norm(ds.y - evaluate(registered_systems()["paper"], ds.x), axis=1)
    assert err.max() <= 0.05 and err.max() > 0.02 and ds.noise_bound == 0.05


def test_refusals():
    spec = load_domain(BOX)
    with pytest.raises(UsageError):
        plan_sample(spec, "nope", False, None, 5, "uniform", None, 0)
    with pytest.raises(UsageError):
        sample(plan_sample(spec, None, False, None, 5, "lhs", None, 0))
    with pytest.raises(UsageError):
        sample(plan_sample(spec, None, False, None, 0, "uniform", None, 0))
    with pytest.raises(LipfitError, match="GiB"):
        sample(plan_sample(spec, None, False, None, 10**12, "uniform", None, 0))
    with pytest.raises(LipfitError, match="inputs"):
        plan_sample(spec, "sine", False, None, 5, "uniform", None, 0)
