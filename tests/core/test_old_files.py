"""Files written by lipfit 0.2 read the same: the same predictions bit for bit, the same
re-derived certificates to their rounding margins' last bits (the margins are formed differently
since 0.5: a few units in the last place; tests/data/lipfit-0.2: a dataset and two models written
by 0.2.0, with the predictions 0.2.0 computed from them)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lipfit
from lipfit.data.dataset import read_dataset
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.record import read_model

from tests.helpers import DATA

OLD = DATA / "lipfit-0.2"
EXPECTED = json.loads((OLD / "expected.json").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED["models"]))
def test_models_written_by_0_2_predict_and_certify_the_same(name):
    if name.startswith("p1"):
        pytest.importorskip("torch")
    want = EXPECTED["models"][name]
    rec, _ = read_model(str(OLD / name))
    pred = load_predictor(rec)
    got = pred.predict(np.array(EXPECTED["query"]))
    assert np.array_equal(got, np.array(want["predict"]))
    ulps = pytest.approx(want["certified_lipschitz"], rel=8 * 2.0**-52, abs=0)
    assert pred.certified_lipschitz == ulps and pred.certified_lipschitz >= want["lipschitz_data"]
    assert rec.dataset.lipschitz_data == want["lipschitz_data"]
    model = lipfit.load(str(OLD / name))
    assert model.certified_lipschitz == pred.certified_lipschitz


def test_a_dataset_written_by_0_2_reads_the_same(cli):
    ds, _ = read_dataset(str(OLD / "data.h5"))
    assert ds.n_points == 40 and ds.generator == "paper"
    assert ds.lipschitz_data == EXPECTED["models"]["midpoint.h5"]["lipschitz_data"]
    info = json.loads(cli("info", str(OLD / "data.h5"), "--json").stdout)
    assert info["format"] == "lipfit.dataset" and info["dataset"]["n"] == 40
