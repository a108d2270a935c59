import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lipfit.data.lipdata import lipschitz_data, lipschitz_data_reference, merge_duplicates
from lipfit.errors import LipfitError

from tests.helpers import random_data


@pytest.mark.parametrize("kind", ["smooth", "linear", "noisy"])
@pytest.mark.parametrize("dim,out", [(2, 1), (3, 3), (5, 2)])
def test_branch_and_bound_equals_reference(kind, dim, out):
    rng = np.random.default_rng(dim * 10 + out)
    x, y = random_data(rng, 3000, dim, out, kind)
    fast, ref = lipschitz_data(x, y), lipschitz_data_reference(x, y)
    assert fast.exact and fast.method == "branch-and-bound"
    assert fast.value == ref.value  # bit for bit
    i, j = fast.pair
    assert np.linalg.norm(y[i] - y[j]) / np.linalg.norm(x[i] - x[j]) == pytest.approx(fast.value, rel=1e-15)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 60), st.integers(1, 4), st.integers(1, 3), st.integers(0, 10_000))
def test_small_sets_match_brute_force(n, dim, out, seed):
    rng = np.random.default_rng(seed)
    x, y = random_data(rng, n, dim, out)
    brute = max(np.linalg.norm(y[i] - y[j]) / np.linalg.norm(x[i] - x[j])
                for i in range(n) for j in range(i + 1, n))
    assert lipschitz_data(x, y).value == pytest.approx(brute, rel=1e-13)


def test_one_dimensional_sorted_path():
    rng = np.random.default_rng(3)
    x, y = random_data(rng, 5000, 1, 2)
    fast = lipschitz_data(x, y)
    assert fast.method.startswith("sorted")
    assert fast.value == pytest.approx(lipschitz_data_reference(x, y).value, rel=1e-14)


def test_close_pairs_are_computed_from_direct_differences():
    x = np.array([[1e8, 0.0], [1e8 + 1e-6, 0.0], [0.0, 1.0]])
    y = np.array([[0.0], [1e-6], [0.0]])
    expected = 1e-6 / (x[1, 0] - x[0, 0])  # the float difference of the two inputs, taken directly
    assert lipschitz_data(x, y).value == pytest.approx(expected, rel=1e-12)


@functools.lru_cache(maxsize=None)
def _bracket_case(kind: str) -> tuple[np.ndarray, np.ndarray, float]:
    """20,000 points in 3-D and their exact L_data (computed once for all the time limits)."""
    x, y = random_data(np.random.default_rng(5), 20000, 3, 2, kind)
    return x, y, lipschitz_data(x, y).value


@pytest.mark.parametrize("limit", [0.0, 0.02, 0.1, 0.3])
@pytest.mark.parametrize("kind", ["linear", "smooth"])
def test_time_limit_gives_a_bracket(kind, limit):
    """Stopped in the tree refinement or in the leaf phase, the bracket contains the exact value."""
    x, y, exact = _bracket_case(kind)
    bracket = lipschitz_data(x, y, time_limit=limit)
    assert bracket.lower <= exact <= bracket.upper
    assert bracket.exact == (bracket.lower == bracket.upper)


def test_sample_time_limit_stores_and_reports_the_bracket(cli, tmp_path):
    import json

    out = tmp_path / "d.h5"
    r = cli("sample", "--generator", "paper", "--n", "30000", "--seed", "0", "--time-limit", "0.01", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    assert "certified bracket" in r.stderr
    ds = json.loads(cli("info", str(out), "--json").stdout)["dataset"]
    assert not ds["lipschitz_data_exact"]
    exact = lipschitz_data(*_read_xy(out)).value
    upper = ds["lipschitz_data_upper"]
    assert ds["lipschitz_data"] <= exact and (upper is None or exact <= upper)


def _read_xy(path):
    import h5py

    with h5py.File(path) as f:
        return f["x"][:], f["y"][:]


def test_duplicates():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    merged = merge_duplicates(x, np.array([[1.0], [2.0], [1.0]]))
    assert merged.merged == 1 and merged.keep.tolist() == [0, 1]
    with pytest.raises(LipfitError, match="rows 0 and 2"):
        merge_duplicates(x, np.array([[1.0], [2.0], [3.0]]))


@pytest.mark.parametrize("kind", ["linear", "smooth"])
def test_node_pairs_refined_in_groups_give_the_same_value(monkeypatch, kind):
    """Past MAX_LIVE_PAIRS live node pairs the search refines them in groups, depth first (so
    linear data, where almost nothing is pruned, stays in bounded memory): the same value as
    every pair, bit for bit, and a time-limited bracket that still holds."""
    import lipfit.data.lipdata as lipdata

    rng = np.random.default_rng(5)
    x, y = random_data(rng, 3000, 3, 2, kind)
    exact = lipschitz_data_reference(x, y).lower
    monkeypatch.setattr(lipdata, "MAX_LIVE_PAIRS", 40)
    assert lipschitz_data(x, y).lower == exact
    part = lipschitz_data(x, y, time_limit=0.0)
    assert part.lower <= exact <= part.upper
