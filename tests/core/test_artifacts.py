import h5py
import numpy as np
import pytest

from lipfit.data.dataset import read_dataset, write_dataset
from lipfit.errors import LipfitError
from lipfit.files.hdf5 import write_output
from lipfit.fitting.record import Certificate, ModelRecord, read_model, write_model

from tests.helpers import edit_h5, sha


def test_dataset_round_trip(paper_data):
    ds, digest = read_dataset(str(paper_data))
    assert digest == sha(paper_data)
    with h5py.File(paper_data) as f:  # the contract's names, with plain h5py
        assert f.attrs["format"] == "lipfit.dataset" and f.attrs["format_version"] == "1.1"
        assert f["x"].shape == (87, 3) and f["y"].shape == (87, 3)
        assert f.attrs["lipschitz_data"] == ds.lipschitz_data
        assert f.attrs["noise_bound"] == 0.0
        assert "provenance" in f
    again = paper_data.parent / "again.h5"
    write_dataset(str(again), ds, {"command": "test"})
    ds2, _ = read_dataset(str(again))
    np.testing.assert_array_equal(ds.x, ds2.x)
    np.testing.assert_array_equal(ds.y, ds2.y)
    assert ds2.box == ds.box and ds2.lipschitz_pair == ds.lipschitz_pair


def test_model_round_trip(paper_data, tmp_path):
    ds, _ = read_dataset(str(paper_data))
    rec = ModelRecord("b", "m", "l", {"width": 3, "nested": {"a": [1, 2]}},
                      {"w.0": np.arange(6.0).reshape(2, 3), "bias": np.ones(2)},
                      Certificate(1.5, "test"), ds, {"eta": np.array([3.0, 2.0])})
    out = tmp_path / "m.h5"
    write_model(str(out), rec, {"command": "fit", "seed": 4})
    back, _ = read_model(str(out))
    assert back.config == rec.config and back.layer == "l" and back.certificate.upper == 1.5
    np.testing.assert_array_equal(back.parameters["w.0"], rec.parameters["w.0"])
    assert back.history["eta"].tolist() == [3.0, 2.0] and back.provenance["seed"] == 4
    none = ModelRecord("b", "m", None, {}, {}, Certificate(None, "nothing proven"), ds)
    write_model(str(out), none, {})
    assert read_model(str(out))[0].certificate.upper is None


def _copy_with(src, dst, edit):
    import shutil

    shutil.copy(src, dst)
    with edit_h5(dst) as f:
        edit(f)
    return str(dst)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda f: f.attrs.__setitem__("format", "other.thing"), "unknown format"),
        (lambda f: f.attrs.__setitem__("format_version", "2.0"), "unsupported format_version"),
        (lambda f: f.attrs.__delitem__("format"), "not a lipfit file"),
        (lambda f: f.__delitem__("x"), "missing dataset 'x'"),
        (lambda f: f.attrs.__setitem__("lipschitz_data", "abc"), "should be a float"),
        (lambda f: (f.__delitem__("y"), f.create_dataset("y", data=np.ones((2, 3))))[0], "rows"),
        (lambda f: f.__delitem__("domain"), "domain"),
    ],
)
def test_bad_files_give_clean_errors(paper_data, tmp_path, edit, message):
    path = _copy_with(paper_data, tmp_path / "bad.h5", edit)
    with pytest.raises(LipfitError, match=message):
        read_dataset(path)


def test_non_hdf5_and_truncated(paper_data, tmp_path):
    txt = tmp_path / "a.h5"
    txt.write_text("hello")
    with pytest.raises(LipfitError, match="not an HDF5 file"):
        read_dataset(str(txt))
    cut = tmp_path / "cut.h5"
    cut.write_bytes(paper_data.read_bytes()[:3000])
    with pytest.raises(LipfitError, match="corrupt|truncated"):
        read_dataset(str(cut))
    with pytest.raises(LipfitError, match="no such file"):
        read_dataset(str(tmp_path / "missing.h5"))


def test_wrong_kind_of_file(paper_data):
    with pytest.raises(LipfitError, match="expected lipfit.model"):
        read_model(str(paper_data))


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / "out.h5"
    out.write_bytes(b"old content")

    def build(f):
        f.create_dataset("x", data=[1])
        raise RuntimeError("fail mid-write")

    with pytest.raises(RuntimeError):
        write_output(str(out), build)
    assert out.read_bytes() == b"old content"
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]


def test_provenance_is_complete(paper_data):
    ds, _ = read_dataset(str(paper_data))
    from lipfit.files.provenance import make_provenance

    prov = make_provenance("sample", {"n": 3}, 11, {"box.yaml": "abc"})
    for key in ("lipfit_version", "argv", "options", "seed", "inputs", "libraries"):
        assert key in prov
    assert {"numpy", "h5py", "python"} <= set(prov["libraries"])
