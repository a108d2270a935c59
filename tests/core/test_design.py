"""Where to measure next (`lipfit next`) and adaptive sampling (`sample --adaptive`): the points
lie in D and lower the certified bound; the loop stops exactly when the certified bound is at
most the target (recomputed from the written file); a generator failing mid-loop leaves a
complete dataset of what was measured and one error line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lipfit
from lipfit.bounds.covering import covering_radius
from lipfit.bounds.stage import certified_sup_bound
from lipfit.data.dataset import read_dataset


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    ds = lipfit.sample("examples/box.yaml", n=60, seed=3, generator="paper", noise=0.0)
    model = lipfit.fit(ds, method="midpoint")
    ds.save(str(d / "data.h5"))
    model.save(str(d / "mid.h5"))
    return ds, model, d


def test_next_points_from_a_dataset_lie_in_d_and_shrink_the_covering_radius(small):
    ds, _, _ = small
    res = lipfit.next_points(ds, k=12)
    assert res.points.shape == (12, 3) and ds.box.contains(res.points).all()
    before = covering_radius(ds.x, ds.box)
    after = covering_radius(np.vstack([ds.x, res.points]), ds.box)
    assert res.sup_before["covering_radius"]["upper"] == before.upper
    assert res.sup_after["covering_radius"]["upper"] == after.upper < before.lower
    assert np.all(np.diff(res.removes) <= 1e-12)  # greedy: each point removes no more than the one before
    assert res.removes[0] >= before.lower * (1 - 1e-9)


def test_next_points_from_a_model_lower_its_certified_bound(small):
    ds, model, _ = small
    res = lipfit.next_points(model, k=10)
    assert ds.box.contains(res.points).all()
    assert res.sup_after["sup_error_bound"] < res.sup_before["sup_error_bound"]
    assert "model's value" in res.sup_after["predicted"]
    from lipfit.stages import registered_systems

    truth = registered_systems()["paper"].func
    more = lipfit.from_arrays(np.vstack([ds.x, res.points]), np.vstack([ds.y, truth(res.points)]),
                              domain=ds.box, noise_bound=0.0)
    refit = lipfit.fit(more, method="midpoint")
    assert certified_sup_bound(refit.record)["sup_error_bound_best"] < res.sup_before["sup_error_bound"]


def test_a_batch_stops_once_the_predicted_bound_is_enough(small):
    """``enough``: the greedy choice stops once the bound over the candidates is at most it (at
    least one point); the points it does choose are the first of the full choice."""
    from lipfit.design.next import next_points

    _, model, _ = small
    rec = model.record
    full = next_points(rec, 10, sups=False)
    assert full.points.shape[0] == 10
    assert next_points(rec, 10, sups=False, enough=np.inf).points.shape[0] == 1
    enough = float(full.removes[4])  # removes[j]: the largest bound left before pick j
    part = next_points(rec, 10, sups=False, enough=enough)
    assert part.points.shape[0] == min(j for j in range(1, 10) if full.removes[j] <= enough)
    np.testing.assert_array_equal(part.points, full.points[: part.points.shape[0]])


def test_the_next_command_writes_each_format(small, cli, tmp_path):
    _, _, d = small
    r = cli("next", str(d / "mid.h5"), "--k", "5", "--json")
    doc = json.loads(r.stdout)
    assert r.exit_code == 0 and doc["k"] == 5 and doc["sup_after"]["sup_error_bound"] < doc["sup_before"]["sup_error_bound"]
    for suffix in (".csv", ".npy", ".h5"):
        out = tmp_path / f"p{suffix}"
        r = cli("next", str(d / "data.h5"), "--k", "4", "-o", str(out))
        assert r.exit_code == 0 and out.is_file()
    assert np.load(tmp_path / "p.npy").shape == (4, 4)
    assert (tmp_path / "p.csv").read_text().splitlines()[0] == "x1,x2,x3,removes"
    pred = cli("predict", str(d / "mid.h5"), str(tmp_path / "p.h5"))
    assert pred.exit_code == 0 and len(pred.stdout.splitlines()) == 5  # the points feed predict
    for args, code, text in ((["--k", "0"], 2, "--k must be"), (["-o", str(tmp_path / "p.txt")], 2, "unknown points format"),
                             (["--lg", "3"], 2, "--lg applies to a model")):
        r = cli("next", str(d / "data.h5"), *args)
        assert r.exit_code == code and text in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "p.txt").exists()


def test_adaptive_sampling_stops_exactly_at_the_target(cli, tmp_path):
    out = tmp_path / "adaptive.h5"
    r = cli("sample", "--adaptive", "--target", "14", "--generator", "paper", "--domain", "examples/box.yaml",
            "--batch", "8", "--max-n", "200", "--seed", "0", "--json", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    info = json.loads(r.stdout)
    history = info["history"]
    assert info["target_reached"] and history[-1]["bound"] <= 14 < min(h["bound"] for h in history[:-1])
    ds, _ = read_dataset(str(out))
    assert ds.n_points == history[-1]["n"] and ds.design["adaptive"]["history"] == history
    again = certified_sup_bound(lipfit.fit(ds, method="midpoint").record)
    assert again["sup_error_bound_best"] == history[-1]["bound"] <= 14 and again["certified"]


def test_adaptive_sampling_stops_at_max_n_and_says_so(cli, tmp_path):
    out = tmp_path / "capped.h5"
    r = cli("sample", "--adaptive", "--target", "0.001", "--generator", "paper", "--batch", "10", "--max-n", "36",
            "--seed", "1", "-o", str(out))
    assert r.exit_code == 0 and "NOT reached: --max-n 36 points reached" in r.stderr
    ds, _ = read_dataset(str(out))
    assert ds.n_points == 36 and ds.design["adaptive"]["target_reached"] is False


def test_a_generator_failing_mid_loop_leaves_what_was_measured(cli, tmp_path):
    gen = tmp_path / "flaky.py"
    gen.write_text("import numpy as np\nCALLS = [0]\n"
                   "def field(x):\n    CALLS[0] += 1\n    y = np.sin(x)\n"
                   "    return y * np.nan if CALLS[0] > 2 else y\n")
    box = tmp_path / "box.yaml"
    box.write_text("bounds:\n  a: [0, 1]\n  b: [0, 1]\n")
    out = tmp_path / "partial.h5"
    r = cli("sample", "--adaptive", "--target", "1e-6", "--generator", f"{gen}:field", "--domain", str(box),
            "--lg", "1.5", "--batch", "4", "-o", str(out))
    assert r.exit_code == 1 and r.stderr.splitlines()[-1].startswith("error:") and "non-finite" in r.stderr
    ds, _ = read_dataset(str(out))
    assert ds.n_points == 8 + 4 and np.all(np.isfinite(ds.y))  # the start and the one good batch


def test_adaptive_usage_errors(cli, tmp_path):
    for args, text in ((["--adaptive", "--generator", "paper"], "--target"),
                       (["--target", "1", "--generator", "paper"], "--adaptive"),
                       (["--adaptive", "--target", "-1", "--generator", "paper"], "--target must be"),
                       (["--adaptive", "--target", "1", "--generator", "paper", "--batch", "0"], "--batch must be")):
        r = cli("sample", *args, "-o", str(tmp_path / "x.h5"))
        assert r.exit_code == 2 and text in r.stderr and not (tmp_path / "x.h5").exists()


def test_adaptive_sampling_on_a_dask_cluster_measures_the_same(dask_client):
    address = dask_client.scheduler.address
    here = lipfit.sample(generator="sine", adaptive=True, target=0.05, batch=8, max_n=120, seed=2)
    there = lipfit.sample(generator="sine", adaptive=True, target=0.05, batch=8, max_n=120, seed=2, scheduler=address)
    assert np.array_equal(here.x, there.x) and np.array_equal(here.y, there.y)
    assert here.design["adaptive"]["history"] == there.design["adaptive"]["history"]


def test_info_describes_points_and_predictions_files(small, cli, tmp_path):
    _, _, d = small
    pts, pred = tmp_path / "p.h5", tmp_path / "y.h5"
    assert cli("next", str(d / "data.h5"), "--k", "4", "-o", str(pts)).exit_code == 0
    info = json.loads(cli("info", str(pts), "--json").stdout)
    assert info["format"] == "lipfit.points" and info["points"]["datasets"] == {"x": [4, 3], "removes": [4]}
    assert info["provenance"]["command"] == "next" and str(d / "data.h5") in info["provenance"]["inputs"]
    assert cli("predict", str(d / "mid.h5"), str(pts), "--with-bound", "-o", str(pred)).exit_code == 0
    info = json.loads(cli("info", str(pred), "--json").stdout)
    assert info["format"] == "lipfit.predictions" and info["predictions"]["datasets"]["bound"] == [4]
