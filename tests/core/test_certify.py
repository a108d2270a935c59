"""certify: metrics as the paper defines them; empirical lower bounds below certified ones."""

import json

import numpy as np
import pytest

import lipfit

from lipfit.certify.stage import CertifyRow, certify_record
from lipfit.data.dataset import make_dataset, read_dataset
from lipfit.domain import Box
from lipfit.fitting.backend import discover, load_predictor
from lipfit.fitting.record import write_model
from lipfit.fitting.stage import fit

from tests.helpers import random_data

FAST = {
    "kirszbraun": {}, "mcshane": {}, "whitney": {}, "midpoint": {}, "lstsq": {},
    "p1": {"width": 12, "depth": 2, "outer": 2, "inner": 3, "warm_steps": 30, "polish": 2, "seed": 0},
    "p2": {"width": 12, "depth": 2, "outer": 2, "inner": 3, "warm_steps": 30, "polish": 2, "seed": 0},
    "p3": {"width": 12, "depth": 2, "steps": 40, "polish": 3, "seed": 0},
    "mse": {"width": 12, "depth": 2, "steps": 60, "polish": 5, "seed": 0},
}
METHODS = [pytest.param(m, marks=pytest.mark.torch) if b.name in ("lipnet", "mlp") else m
           for b in discover().values() for m in sorted(b.methods)]


def _data(scalar: bool):
    rng = np.random.default_rng(0)
    x, y = random_data(rng, 30, 2, 1 if scalar else 2)
    return make_dataset(x, y, Box((-1.0, -1.0), (1.0, 1.0)))


def _brute_force_slope(pred, box, n=3000, seed=5):
    rng = np.random.default_rng(seed)
    a = box.lo + rng.random((n, box.dim)) * box.widths
    b = np.clip(a + 1e-3 * rng.normal(size=a.shape), box.lo, box.hi)
    return float((np.linalg.norm(pred.predict(a) - pred.predict(b), axis=1) / np.linalg.norm(a - b, axis=1)).max())


@pytest.mark.parametrize("method", METHODS)
def test_every_backend_certifies_consistently(method):
    scalar = method in ("mcshane", "whitney", "midpoint")
    ds = _data(scalar)
    rec = fit(ds, method, options=FAST.get(method, {}))
    rec.name = method
    test = _data(scalar)
    row = certify_record(rec, test, seed=0, effort="quick")
    lip = row["lipschitz"]
    assert lip["data"] == ds.lipschitz_data
    if lip["certified_upper"] is not None:
        assert lip["empirical_lower"] <= lip["certified_upper"] * (1 + 1e-9)
    pred = load_predictor(rec)
    err = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    assert row["train"] == {"n": 30, "mse": pytest.approx(np.mean(err**2)), "max": pytest.approx(err.max())}
    # the search finds at least what a dense brute-force pair search finds, up to 2%
    assert lip["empirical_lower"] >= 0.98 * _brute_force_slope(pred, ds.box)
    assert isinstance(row, CertifyRow) and row.certified_upper == lip["certified_upper"]
    json.dumps(row.to_json())


def test_certify_is_deterministic_given_seed():
    ds = _data(False)
    rec = fit(ds, "kirszbraun")  # vector outputs, no Jacobian: the random searches by finite differences
    a = certify_record(rec, None, seed=3, effort="quick")
    b = certify_record(rec, None, seed=3, effort="quick")
    assert a["lipschitz"] == b["lipschitz"] and a["test"] is None


def test_cli_table_json_markdown_csv(cli, tmp_path):
    ds = _data(False)
    paths = []
    for m in ("kirszbraun", "lstsq"):
        p = tmp_path / f"{m}.h5"
        write_model(str(p), fit(ds, m), {})
        paths.append(str(p))
    r = cli("certify", *paths, "--json", "--effort", "quick")
    assert r.exit_code == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [set(x) >= {"model", "backend", "method", "layer", "lipschitz", "train", "test"} for x in rows] == [True, True]
    assert rows[0]["lipschitz"]["certified_upper"] == pytest.approx(ds.lipschitz_data)
    r = cli("certify", *paths, "--markdown", "--effort", "quick")
    assert r.exit_code == 0 and r.stdout.count("\n|") >= 3 and "L_data" in r.stdout
    r = cli("certify", *paths, "--csv", "--effort", "quick")
    assert r.exit_code == 0 and len(r.stdout.strip().splitlines()) == 3
    r = cli("certify", *paths, "--effort", "quick")
    assert r.exit_code == 0 and "Cert. L" in r.stdout


def test_certify_on_paper_data(paper_data, tmp_path):
    ds, _ = read_dataset(str(paper_data))
    rec = fit(ds, "kirszbraun")
    row = certify_record(rec, None, effort="quick")
    assert row["lipschitz"]["certified_upper"] == ds.lipschitz_data
    assert row["train"]["max"] <= 1e-9


def test_the_certify_row_is_typed_read_only_and_reads_as_its_json():
    import dataclasses

    rec = fit(_data(True), "midpoint")
    row = certify_record(rec, None, seed=0, effort="quick")
    assert dict(row) == row.to_json() and row["lipschitz"]["certified_upper"] == row.certified_upper
    with pytest.raises(dataclasses.FrozenInstanceError):
        row.certified_upper = 0.0
    with pytest.raises(TypeError):
        row["model"] = "renamed"  # the mapping view is read-only too
    assert lipfit.Model(rec).certify(seed=0, effort="quick") == row.to_json()  # the object API keeps dicts
