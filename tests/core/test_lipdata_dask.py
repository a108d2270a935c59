"""Exact L_data as tile-pair tasks on a Dask cluster: the serial value, or a certified bracket."""

import numpy as np
import pytest

from lipfit.data.lipdata import lipschitz_data, lipschitz_data_reference

from tests.helpers import BOX, random_data

pytest.importorskip("distributed")

from lipfit.data.lipdata_dask import lipschitz_data_distributed  # noqa: E402


@pytest.mark.parametrize("n, dim, kind", [(6000, 3, "smooth"), (5000, 2, "noisy"), (4000, 4, "linear")])
def test_distributed_equals_serial(dask_client, n, dim, kind):
    x, y = random_data(np.random.default_rng(n), n, dim, 2, kind)
    serial = lipschitz_data(x, y)
    dist = lipschitz_data_distributed(x, y, dask_client, tile_level=3)
    assert dist.exact and dist.value == serial.value
    if n <= 5000:
        assert dist.value == lipschitz_data_reference(x, y).value


def test_time_limited_bracket_is_certified(dask_client):
    x, y = random_data(np.random.default_rng(7), 60_000, 3, 1, "smooth")
    exact = lipschitz_data(x, y).value
    res = lipschitz_data_distributed(x, y, dask_client, tile_level=4, time_limit=1e-3)
    assert not res.exact and "time limit" in res.method  # the deadline passed before any task ran
    assert res.lower <= exact <= res.upper
    assert res.lower == pytest.approx(exact, rel=0.5)
    longer = lipschitz_data_distributed(x, y, dask_client, tile_level=4, time_limit=60)
    assert longer.exact and longer.value == exact


def test_sample_computes_l_data_on_the_cluster(cli, tmp_path, dask_client):
    import lipfit

    out = tmp_path / "d.h5"
    r = cli("sample", "--domain", str(BOX), "--n", "3000", "--seed", "2", "--scheduler", dask_client.scheduler.address,
            "-o", str(out))
    assert r.exit_code == 0, r.output
    ds = lipfit.load(str(out))
    assert ds.lipschitz_method == "distributed branch-and-bound"
    assert ds.lipschitz_data == lipschitz_data(ds.x, ds.y).value
