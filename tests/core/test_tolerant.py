"""The tolerant lower bound and the envelopes' gap ratio: the branch and bound above 2,000 points
returns the all-pairs maximum bit for bit, in every metric, with one tolerance or one per sample,
rounded down or not."""

import numpy as np
import pytest

from lipfit.data.tolerant import GapSlopes, TolerantSlopes, gap_ratio, pair_maximum, tolerant_lower_bound
from lipfit.metric import Metric

METRICS = [Metric(), Metric("l1", (3.0, 0.5, 1.0)), Metric("linf", (1.0, 2.0, 0.25))]


def _all_pairs(terms) -> float:
    """Every pair i < j, directly (the definition)."""
    n = terms.x.shape[0]
    i, j = np.triu_indices(n, k=1)
    return float(terms.terms(i, j).max(initial=0.0))


def _data(rng, n: int, dim: int, out: int, kind: str):
    x = rng.uniform(-1, 1, (n, dim))
    base = x @ rng.normal(size=(dim, out)) if kind == "linear" else np.sin(3 * x[:, [k % dim for k in range(out)]])
    return x, base + 0.02 * rng.standard_normal((n, out))


@pytest.mark.parametrize("metric,kind", [(METRICS[0], "smooth"), (METRICS[0], "linear"), (METRICS[1], "linear"),
                                         (METRICS[2], "smooth")], ids=["l2-smooth", "l2-linear", "l1-linear", "linf-smooth"])
def test_the_tree_equals_every_pair(metric, kind):
    rng = np.random.default_rng([len(kind), METRICS.index(metric)])
    x, y = _data(rng, 2100, 3, 2, kind)
    for eps, round_down in ((0.01, False), (rng.uniform(0, 0.05, x.shape[0]), True)):
        terms = TolerantSlopes(x, y, eps, round_down, metric)
        want = _all_pairs(terms)
        assert want > 0
        assert pair_maximum(terms) == want
        assert tolerant_lower_bound(x, y, eps, round_down=round_down, metric=metric) == want
    lower, upper = y[:, 0] - rng.uniform(0, 0.05, x.shape[0]), y[:, 0] + rng.uniform(0, 0.05, x.shape[0])
    gaps = GapSlopes(x, lower, upper, metric)
    d = metric.dist_sqsum(x[:, None, :], x[None, :, :])
    np.fill_diagonal(d, np.inf)
    ordered = float((np.maximum(lower[:, None] - upper[None, :], 0.0) / d).max())  # i != j, both orders
    assert _all_pairs(gaps) == ordered
    assert pair_maximum(gaps) == ordered == gap_ratio(x, lower, upper, metric=metric)


def test_one_input_and_tolerances_above_every_difference():
    rng = np.random.default_rng(3)
    x, y = _data(rng, 2500, 1, 1, "smooth")
    terms = TolerantSlopes(x, y, 0.03, False, Metric())
    assert pair_maximum(terms) == _all_pairs(terms) > 0
    assert tolerant_lower_bound(x, y, 10.0) == 0.0  # every |y_i - y_j| <= 2 eps: no slope is forced
    assert gap_ratio(x, y[:, 0] - 10.0, y[:, 0] + 10.0) == 0.0


def test_the_envelopes_check_their_constant_with_it():
    """A stored eps-fit at N > 2,000 is checked against the exact gap ratio (the tree's)."""
    from lipfit_extension.tolerance import envelope_gap_ratio

    rng = np.random.default_rng(4)
    x, y = _data(rng, 2400, 2, 1, "smooth")
    lower, upper = y[:, 0] - 0.01, y[:, 0] + 0.01
    assert envelope_gap_ratio(x, lower, upper) == _all_pairs(GapSlopes(x, lower, upper, Metric()))


def test_a_stored_constant_below_what_the_targets_need_is_refused():
    """An eps-fit's envelopes at N > 2,000 (the tree's path): the fitted constant passes the load's
    check, one just below what the stored targets need is refused."""
    from lipfit_extension.envelopes import envelope_certificate

    import lipfit
    from lipfit.errors import LipfitError

    rng = np.random.default_rng(6)
    x, y = _data(rng, 2200, 2, 1, "smooth")
    rec = lipfit.fit(lipfit.from_arrays(x, y, noise_bound=0.01), "midpoint", eps=0.01).record
    constants = np.asarray(rec.parameters["constants"], dtype=np.float64)
    assert envelope_certificate("m", rec.dataset.x, rec.parameters, constants) == pytest.approx(constants[0])
    with pytest.raises(LipfitError, match="below the"):
        envelope_certificate("m", rec.dataset.x, rec.parameters, constants * (1 - 1e-9))
