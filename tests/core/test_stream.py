"""predict streams query files in chunks: the same rows and values as the in-memory prediction."""

import h5py
import numpy as np
import pytest

import lipfit

from tests.helpers import BOX, torch_available

TORCH = torch_available()  # the network models need it


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("stream")
    ds = lipfit.sample(str(BOX), grid=2, n=60, seed=0)
    out = {}
    networks = (("p1", "p1", {"width": 8, "depth": 2, "steps": 10, "seed": 0}),
                ("mlp", "mse", {"width": 8, "depth": 2, "steps": 10, "seed": 0}))
    for name, method, opts in (("midpoint", "midpoint", {}), ("kirszbraun", "kirszbraun", {}),
                               *(networks if TORCH else ())):
        path = d / f"{name}.h5"
        lipfit.fit(ds, method, **opts).save(str(path))
        out[name] = path
    return out


def _points(tmp_path, n, kind):
    rng = np.random.default_rng(3)
    x = rng.uniform([-2.5, -11, -2.5], [2.5, 11, 2.5], (n, 3))  # some outside D
    path = tmp_path / f"pts.{kind}"
    if kind == "csv":
        np.savetxt(path, x, delimiter=",", header="x1,x2,x3", comments="", fmt="%.17g")
    elif kind == "npy":
        np.save(path, x)
    else:
        with h5py.File(path, "w") as f:
            f["x"] = x
    return x, path


def _read(path, kind, stdout=None):
    if kind == "stdout":
        return np.loadtxt(stdout.splitlines()[1:], delimiter=",")
    if kind == "csv":
        return np.loadtxt(path, delimiter=",", skiprows=1)
    if kind == "npy":
        y = np.load(path)
        return np.column_stack([y, np.load(str(path)[:-4] + ".bound.npy"), np.load(str(path)[:-4] + ".certified.npy")])
    with h5py.File(path, "r") as f:
        return np.column_stack([f["y"][:], f["bound"][:], f["certified"][:]])


@pytest.mark.parametrize("source", ["csv", "npy", "h5"])
@pytest.mark.parametrize("sink", ["stdout", "csv", "npy", "h5"])
def test_chunked_predict_equals_in_memory(cli, tmp_path, models, source, sink):
    x, pts = _points(tmp_path, 2500, source)
    model = lipfit.load(str(models["midpoint"]))
    y, bar, certified = model.predict(x, return_bound=True, lg=6.0)
    out = tmp_path / f"out.{sink}"
    args = ["predict", str(models["midpoint"]), str(pts), "--with-bound", "--lg", "6", "--chunk", "700"]
    r = cli(*(args + ([] if sink == "stdout" else ["-o", str(out)])))
    assert r.exit_code == 0, r.output
    got = _read(out, sink, r.stdout)
    if sink in ("stdout", "csv"):
        np.testing.assert_array_equal(got[:, :3], x)
        got = got[:, 3:]
    np.testing.assert_array_equal(got[:, :3], y)
    np.testing.assert_array_equal(got[:, 3], bar)
    np.testing.assert_array_equal(got[:, 4].astype(bool), certified)
    assert f"{int(certified.sum())} of 2500 certified" in r.stderr


@pytest.mark.parametrize("name", ["kirszbraun", pytest.param("p1", marks=pytest.mark.torch),
                                  pytest.param("mlp", marks=pytest.mark.torch)])
def test_every_backend_streams(cli, tmp_path, models, name):
    x, pts = _points(tmp_path, 300 if name == "kirszbraun" else 3000, "npy")
    out = tmp_path / "y.npy"
    r = cli("predict", str(models[name]), str(pts), "--chunk", "128", "-o", str(out))
    assert r.exit_code == 0, r.output
    np.testing.assert_array_equal(np.load(out), lipfit.load(str(models[name])).predict(x))


def test_chunks_on_a_dask_cluster(cli, tmp_path, models, dask_client):
    x, pts = _points(tmp_path, 3000, "npy")
    out = tmp_path / "y.h5"
    r = cli("predict", str(models["midpoint"]), str(pts), "--with-bound", "--lg", "6", "--chunk", "250",
            "--scheduler", dask_client.scheduler.address, "-o", str(out))
    assert r.exit_code == 0, r.output
    y, bar, certified = lipfit.load(str(models["midpoint"])).predict(x, return_bound=True, lg=6.0)
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(f["y"][:], y)
        np.testing.assert_array_equal(f["bound"][:], bar)
        np.testing.assert_array_equal(f["certified"][:].astype(bool), certified)


def test_a_bad_row_far_into_a_csv_is_named_and_nothing_is_written(cli, tmp_path, models):
    x, pts = _points(tmp_path, 2000, "csv")
    lines = pts.read_text().splitlines()
    lines[1500] = "0.1,zero,0.3"
    pts.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.csv"
    r = cli("predict", str(models["midpoint"]), str(pts), "--chunk", "500", "-o", str(out))
    assert r.exit_code == 1 and "'zero' is not a number" in r.stderr and "line 1501" in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".out.csv.*"))
