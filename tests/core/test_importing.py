"""`sample --from`: a user's measurements in CSV/NPY/NPZ/HDF5."""

import json

import h5py
import numpy as np
import pytest

from lipfit.data.dataset import read_dataset

from tests.helpers import BOX, sha


def _csv(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text)
    return p


def test_csv_with_names_and_bounding_box(cli, tmp_path):
    p = _csv(tmp_path, "t,u,out\n0,0,1\n1,0,2\n0,2,3\n")
    out = tmp_path / "d.h5"
    r = cli("sample", "--from", str(p), "--inputs", "t,u", "--outputs", "out", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    assert "bounding box" in r.stderr
    ds, _ = read_dataset(str(out))
    assert ds.input_names == ("t", "u") and ds.output_names == ("out",)
    assert ds.box.lower == (0.0, 0.0) and ds.box.upper == (1.0, 2.0)
    assert ds.lipschitz_data == pytest.approx(1.0)


def test_indices_and_default_split(cli, tmp_path):
    p = _csv(tmp_path, "1,2,3\n4,5,6\n7,8,10\n")
    out = tmp_path / "d.h5"
    assert cli("sample", "--from", str(p), "-o", str(out)).exit_code == 0
    ds, _ = read_dataset(str(out))
    assert ds.n_in == 2 and ds.n_out == 1
    assert cli("sample", "--from", str(p), "--outputs", "0", "-o", str(out)).exit_code == 0
    ds, _ = read_dataset(str(out))
    assert ds.y[:, 0].tolist() == [1.0, 4.0, 7.0]


@pytest.mark.parametrize("suffix", [".npy", ".npz", ".h5"])
def test_binary_formats(cli, tmp_path, suffix):
    rng = np.random.default_rng(0)
    x, y = rng.random((20, 3)), rng.random((20, 2))
    p = tmp_path / f"m{suffix}"
    if suffix == ".npy":
        np.save(p, np.hstack([x, y]))
        args = ["--outputs", "3,4"]
    elif suffix == ".npz":
        np.savez(p, x=x, y=y)
        args = []
    else:
        with h5py.File(p, "w") as f:
            f["x"], f["y"] = x, y
        args = []
    out = tmp_path / "d.h5"
    r = cli("sample", "--from", str(p), *args, "--domain", str(_box3(tmp_path)), "-o", str(out))
    assert r.exit_code == 0, r.stderr
    ds, _ = read_dataset(str(out))
    np.testing.assert_array_equal(ds.x, x)
    np.testing.assert_array_equal(ds.y, y)


def _box3(tmp_path):
    p = tmp_path / "unit.yaml"
    p.write_text("bounds:\n  a: [0, 1]\n  b: [0, 1]\n  c: [0, 1]\n")
    return p


@pytest.mark.parametrize(
    "text, needle",
    [
        ("a,b\n1,2\nnan,3\n", "NaN or inf"),
        ("a,b\n1,2\nx,3\n", "not a number"),
        ("a,b\n", "no data rows"),
        ("a,b\n1,2\n1,3\n", "same input but different outputs"),
        ("a,b\n1,2,3\n", "fields"),
    ],
)
def test_bad_measurements(cli, tmp_path, text, needle):
    p = _csv(tmp_path, text)
    before = sha(p)
    out = tmp_path / "d.h5"
    r = cli("sample", "--from", str(p), "-o", str(out))
    assert r.exit_code == 1 and needle in r.stderr and r.stderr.startswith("error:")
    assert not out.exists() and sha(p) == before


def test_points_outside_the_domain_are_named(cli, tmp_path):
    p = _csv(tmp_path, "a,b,c,y\n0.5,0.5,0.5,1\n2,0,0,1\n")
    r = cli("sample", "--from", str(p), "--domain", str(_box3(tmp_path)), "-o", str(tmp_path / "d.h5"))
    assert r.exit_code == 1 and "outside the domain, rows 1" in r.stderr


def test_identical_duplicates_are_merged_with_a_warning(cli, tmp_path):
    p = _csv(tmp_path, "a,y\n0,1\n1,2\n0,1\n")
    out = tmp_path / "d.h5"
    r = cli("sample", "--from", str(p), "-o", str(out))
    assert r.exit_code == 0 and "merged 1 identical duplicate" in r.stderr
    assert read_dataset(str(out))[0].n_points == 2


def test_stdin_stdout_in_process(cli, tmp_path):
    r = cli("sample", "--domain", str(BOX), "--n", "7", "--seed", "1")
    assert r.exit_code == 0 and r.stdout_bytes.startswith(b"\x89HDF")
    r2 = cli("info", "--json", input=r.stdout_bytes)
    assert r2.exit_code == 0 and json.loads(r2.stdout)["dataset"]["n"] == 7
    r3 = cli("info", input=b"not hdf5 at all")
    assert r3.exit_code == 1 and "not an HDF5 file" in r3.stderr
