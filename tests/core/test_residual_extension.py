"""Exact interpolation by residual extension (lipfit/fitting/residual.py): a model plus the
least-Lipschitz extension of its residuals passes through every datum, its certificate is the
sum of the parts' and holds against brute force, and the file keeps both parts."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

import lipfit
from lipfit.errors import LipfitError, UsageError
from lipfit.metric import Metric
from tests.helpers import metric_distance, pair_slopes, sha


def _data(out: int = 1, n: int = 90, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, (n, 3))
    y = np.c_[np.sin(3 * x[:, 0]) + x[:, 1] * x[:, 2], np.cos(2 * x[:, 1]) - x[:, 0]][:, :out]
    return lipfit.from_arrays(x, y, domain=lipfit.Box((-1.0,) * 3, (1.0,) * 3), noise_bound=0.0)


@pytest.mark.parametrize("out,extension", [(1, "midpoint"), (2, "kirszbraun")])
def test_the_extended_model_interpolates_and_its_sum_certificate_holds(out, extension):
    ds = _data(out)
    base = lipfit.fit(ds, method="midpoint", eps=0.25)  # a fit within 0.25 of the data, not through it
    assert np.linalg.norm(base.predict(ds.x) - ds.y, axis=1).max() > 0.1
    model = base.with_residual_extension()
    assert model.record.residual.method == extension
    err = np.linalg.norm(model.predict(ds.x) - ds.y, axis=1)
    assert err.max() <= 1e-12 * max(1.0, np.abs(ds.y).max())
    row = model.certify(effort="quick")
    parts = {p["part"]: p["certified_upper"] for p in row["lipschitz"]["parts"]}
    assert parts["model"] == base.certified_lipschitz
    assert row["lipschitz"]["certified_upper"] == model.certified_lipschitz >= sum(parts.values())
    assert row["setup"].endswith("+ residual ext.")
    slope = pair_slopes(model.predict, Metric("l2"), np.random.default_rng(1), n=3000)
    assert slope <= model.certified_lipschitz
    # the residuals' extension has the least constant through them: their L_data, no more
    residuals = ds.y - base.predict(ds.x)
    d = np.linalg.norm(ds.x[:, None] - ds.x[None], axis=2)
    r = np.linalg.norm(residuals[:, None] - residuals[None], axis=2)
    least = (r[d > 0] / d[d > 0]).max()
    assert parts["residual extension"] == pytest.approx(least, rel=1e-9)


def test_bounds_and_bars_of_the_extended_model_hold():
    ds = _data(1, n=120)
    model = lipfit.fit(ds, method="midpoint", eps=0.2, residual_extension=True)

    def truth(q):
        return np.sin(3 * q[:, 0]) + q[:, 1] * q[:, 2]

    lg = float(np.sqrt(9 + 2))  # |grad g| <= sqrt(3^2 + 1 + 1) on [-1, 1]^3
    doc = model.bound(lg=lg)
    assert doc["certified"] and doc["evaluation_error"] is not None and doc["evaluation_error"] < 1e-9
    q = np.random.default_rng(3).uniform(-1, 1, (20000, 3))
    assert np.abs(model.predict(q)[:, 0] - truth(q)).max() <= doc["sup_error_bound_best"]
    y, bar, rows = model.predict(q[:3000], return_bound=True, lg=lg)
    assert rows.all() and np.all(np.abs(y[:, 0] - truth(q[:3000])) <= bar)


def test_a_scalar_output_extends_in_any_metric():
    ds = _data(1)
    m = Metric("l1", (2.0, 0.5, 1.0))
    model = lipfit.fit(ds, method="midpoint", eps=0.3, metric="l1", input_weights="2,0.5,1", residual_extension=True)
    assert np.abs(model.predict(ds.x) - ds.y).max() <= 1e-12
    rng = np.random.default_rng(2)
    a, b = rng.uniform(-1, 1, (4000, 3)), rng.uniform(-1, 1, (4000, 3))
    slopes = np.linalg.norm(model.predict(a) - model.predict(b), axis=1) / metric_distance(m, a, b)
    assert slopes.max() <= model.certified_lipschitz


def test_what_cannot_be_extended_is_refused(fake_backend):
    ds = _data(2)
    with pytest.raises(UsageError, match="Euclidean input metric"):
        lipfit.fit(ds, method="midpoint", metric="linf", residual_extension=True)
    model = lipfit.fit(ds, method="midpoint", eps=0.2).with_residual_extension()
    with pytest.raises(UsageError, match="already has a residual extension"):
        model.with_residual_extension()
    with pytest.raises(LipfitError, match="needs a model with a certified Lipschitz bound"):
        lipfit.fit(ds, method=fake_backend, certified=False).with_residual_extension()


def test_the_file_keeps_both_parts_and_the_cli_extends_a_model_without_refitting(cli, tmp_path):
    ds = _data(2)
    base = tmp_path / "base.h5"
    lipfit.fit(ds, method="midpoint", eps=0.2).save(str(base))
    before = sha(base)
    out = tmp_path / "ext.h5"
    r = cli("fit", str(base), "--residual-extension", "-o", str(out))
    assert r.exit_code == 0, r.output
    assert "+ residual extension (extension/kirszbraun)" in r.stderr
    assert sha(base) == before
    loaded = lipfit.load(str(out))
    with h5py.File(base, "r") as a, h5py.File(out, "r") as b:  # the model itself is not refitted
        for k in a["parameters"]:
            np.testing.assert_array_equal(a["parameters"][k][()], b["parameters"][k][()])
        assert "residual_extension" in b and "residual_extension" not in a
    np.testing.assert_array_equal(loaded.predict(ds.x), lipfit.fit(ds, method="midpoint", eps=0.2)
                                  .with_residual_extension().predict(ds.x))
    r = cli("certify", str(out), "--json")
    row = json.loads(r.stdout)
    assert row["train"]["max"] <= 1e-12 and [p["part"] for p in row["lipschitz"]["parts"]] == [
        "model", "residual extension"]
    r = cli("info", str(out))
    assert r.exit_code == 0 and "sum of the parts" in r.stdout
    # a refit option with a model file and no --method: refused, nothing written
    again = tmp_path / "again.h5"
    r = cli("fit", str(base), "--residual-extension", "--lipschitz", "3", "-o", str(again))
    assert r.exit_code == 2 and "give --method" in r.stderr and not again.exists()
    r = cli("export", str(out), "-o", str(tmp_path / "x.onnx"))
    assert r.exit_code == 1 and "not exported" in r.stderr


def test_a_damaged_residual_part_is_refused(tmp_path):
    path = tmp_path / "ext.h5"
    lipfit.fit(_data(1), method="midpoint", eps=0.2, residual_extension=True).save(str(path))
    with h5py.File(path, "r+") as f:
        d = f["residual_extension/dataset/y"]
        d[0] = d[0] + 1.0
    with pytest.raises(LipfitError, match="does not match its checksum"):
        lipfit.load(str(path))
