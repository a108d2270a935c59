"""Durability: damaged files are refused, failed writes end in one clean error.

A damaged file is judged by plain h5py, independently of lipfit's checksum code: a flipped file
that lipfit accepts must hold exactly the original's datasets and attributes.
"""

from __future__ import annotations

import hashlib
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from lipfit.data.dataset import read_dataset
from lipfit.errors import LipfitError
from lipfit.files.checksum import ATTRIBUTE
from lipfit.files.guarded import hdf5_writer
from lipfit.fitting.record import read_model

from tests.helpers import BOX, DATA, sha

OLD = DATA / "lipfit-0.2"


def _content(path: Path) -> dict[str, object]:
    """Every dataset and attribute of an HDF5 file, read by plain h5py (no lipfit code)."""
    out: dict[str, object] = {}
    with h5py.File(path, "r") as f:
        def take(name: str, obj: h5py.HLObject) -> None:
            if isinstance(obj, h5py.Dataset):
                out[name] = np.asarray(obj[()])
            for key in obj.attrs:
                if key not in ("DIMENSION_LIST", "REFERENCE_LIST"):
                    out[f"{name}@{key}"] = np.asarray(obj.attrs[key])
        take("/", f)
        f.visititems(take)
    return out


def _same(a: dict[str, object], b: dict[str, object]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _flip(src: Path, dst: Path, bits: np.ndarray) -> None:
    data = bytearray(src.read_bytes())
    for bit in bits:
        data[bit // 8] ^= 1 << (bit % 8)
    dst.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """A dataset (sample, 80 points) and a model (midpoint extension) made by the CLI."""
    from typer.testing import CliRunner

    from lipfit.cli import app

    d = tmp_path_factory.mktemp("durable")
    box = d / "box.yaml"
    shutil.copy(BOX, box)
    run = CliRunner().invoke
    assert run(app, ["sample", "--n", "80", "--domain", str(box), "--seed", "1", "-o", str(d / "data.h5")]).exit_code == 0
    assert run(app, ["fit", str(d / "data.h5"), "--method", "midpoint", "-o", str(d / "model.h5")]).exit_code == 0
    return {"dataset": d / "data.h5", "model": d / "model.h5"}


READERS = {"dataset": read_dataset, "model": read_model}


@pytest.mark.parametrize("kind", sorted(READERS))
@pytest.mark.parametrize("n_bits", [1, 8])
def test_every_flip_that_changes_content_is_refused(files, kind, n_bits, tmp_path):
    src = files[kind]
    original = _content(src)
    rng = np.random.default_rng(100 * n_bits + len(kind))
    refused = same = 0
    damaged_items = 0
    for trial in range(60):
        flipped = tmp_path / f"flip{trial}.h5"
        _flip(src, flipped, rng.integers(0, src.stat().st_size * 8, n_bits))
        try:
            READERS[kind](str(flipped))
        except LipfitError as exc:
            refused += 1
            assert "\n" not in str(exc) and str(flipped) in str(exc)
            damaged_items += "damaged file" in str(exc)
            continue
        # accepted: plain h5py must read exactly the original's content
        assert _same(_content(flipped), original), f"trial {trial}: a changed file was accepted"
        same += 1
    assert refused + same == 60
    assert damaged_items > 0  # some flips changed content that only the checksum can see


@pytest.mark.parametrize("kind,item", [("dataset", "x"), ("dataset", "y"), ("model", "dataset/x")])
def test_a_flip_in_an_array_names_it(files, kind, item, tmp_path):
    src = files[kind]
    with h5py.File(src, "r") as f:
        offset = f[item].id.get_offset()
        assert offset is not None  # small arrays are stored contiguously
    flipped = tmp_path / "flipped.h5"
    _flip(src, flipped, np.array([8 * (offset + 3) + 5]))
    with pytest.raises(LipfitError, match=f"damaged file: '/{item}' does not match its checksum"):
        READERS[kind](str(flipped))


def test_a_changed_number_in_an_attribute_is_refused_by_every_command(files, tmp_path, cli):
    path = tmp_path / "edited.h5"
    shutil.copy(files["dataset"], path)
    with h5py.File(path, "r+") as f:  # an edit that does not re-seal the table
        f.attrs["lipschitz_data"] = float(f.attrs["lipschitz_data"]) * 0.5
    before = sha(path)
    for args in (["fit", str(path), "--method", "midpoint", "-o", str(tmp_path / "m.h5")],
                 ["info", str(path)], ["bound", str(path), "--lg", "5"]):
        r = cli(*args)
        lines = r.stderr.strip().splitlines()
        assert r.exit_code == 1 and len(lines) == 1, (args, r.stderr)
        assert "damaged file: '/@lipschitz_data' does not match its checksum" in lines[0] and str(path) in lines[0]
    assert sha(path) == before and not (tmp_path / "m.h5").exists()
    import lipfit

    with pytest.raises(LipfitError, match="lipschitz_data"):
        lipfit.load(path)


def test_a_model_certificate_edit_is_refused(files, tmp_path):
    path = tmp_path / "edited.h5"
    shutil.copy(files["model"], path)
    with h5py.File(path, "r+") as f:
        group = f["parameters"]
        key = sorted(group)[0]
        data = np.asarray(group[key]).copy()
        data.flat[0] += 1.0
        group[key][...] = data
    with pytest.raises(LipfitError, match=f"'/parameters/{key}' does not match its checksum"):
        read_model(str(path))


def test_missing_or_unreadable_table(files, tmp_path):
    path = tmp_path / "no_table.h5"
    shutil.copy(files["dataset"], path)
    with h5py.File(path, "r+") as f:
        table = f.attrs[ATTRIBUTE]
        del f.attrs[ATTRIBUTE]
    with pytest.raises(LipfitError, match="format 1.1 requires a checksum table and it has none"):
        read_dataset(str(path))
    with h5py.File(path, "r+") as f:
        f.attrs[ATTRIBUTE] = table[:-5]
    with pytest.raises(LipfitError, match="its checksum table cannot be read"):
        read_dataset(str(path))
    with h5py.File(path, "r+") as f:
        f.attrs[ATTRIBUTE] = table
        f.attrs["added"] = 1.0
    with pytest.raises(LipfitError, match="'/@added' is not covered by its checksum table"):
        read_dataset(str(path))


def test_files_from_before_checksums_still_load_and_say_so(cli):
    ds, _ = read_dataset(str(OLD / "data.h5"))
    assert ds.n_points > 0
    r = cli("info", "--json", str(OLD / "p1.h5"))
    assert r.exit_code == 0, r.stderr
    import json

    assert json.loads(r.stdout)["checksum"] == {"present": False, "algorithm": None, "items_verified": 0}


def test_info_reports_the_verified_table(files, cli):
    import json

    r = cli("info", "--json", str(files["model"]))
    check = json.loads(r.stdout)["checksum"]
    n_items = len(_content(files["model"])) - 1  # every dataset and attribute but the table itself
    assert check == {"present": True, "algorithm": "sha256", "items_verified": n_items}


# --- failed writes ----------------------------------------------------------------------------
def _lipfit(args: list[str], cwd: Path, fsize: int | None = None) -> subprocess.CompletedProcess:
    def limit() -> None:
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "lipfit", *args], cwd=cwd, capture_output=True, text=True,
                          preexec_fn=limit, env=env, timeout=300)


def _left_behind(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.fixture()
def folder(tmp_path, files) -> Path:
    shutil.copy(BOX, tmp_path / "box.yaml")
    shutil.copy(files["dataset"], tmp_path / "old.h5")
    shutil.copy(files["model"], tmp_path / "model.h5")
    np.save(tmp_path / "points.npy", np.random.default_rng(0).uniform(-1, 1, (40_000, 3)))
    return tmp_path


@pytest.mark.parametrize("args", [
    ["sample", "--n", "200000", "--domain", "box.yaml", "--seed", "1", "-o", "old.h5"],
    ["predict", "model.h5", "points.npy", "--with-bound", "--lg", "20", "-o", "old.h5"],
    ["predict", "model.h5", "points.npy", "-o", "old.npy"],
    ["predict", "model.h5", "points.npy", "-o", "old.csv"],
], ids=["sample-h5", "predict-h5", "predict-npy", "predict-csv"])
def test_a_size_limited_write_ends_in_one_clean_error(folder, args):
    target = args[-1]
    if not (folder / target).exists():
        (folder / target).write_bytes(b"previous content")
    before = hashlib.sha256((folder / target).read_bytes()).hexdigest()
    r = _lipfit(args, folder, fsize=64 * 1024)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert lines[-1] == f"error: cannot write '{target}': File too large", r.stderr
    assert not any(line.startswith("error") for line in lines[:-1]) and "Traceback" not in r.stderr
    assert hashlib.sha256((folder / target).read_bytes()).hexdigest() == before
    assert _left_behind(folder) == []


def test_stdout_on_a_full_device(folder):
    with open("/dev/full", "wb") as full:
        r = subprocess.run([sys.executable, "-m", "lipfit", "sample", "--n", "50", "--domain", "box.yaml"],
                           cwd=folder, stdout=full, stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 1 and r.stderr.strip().splitlines()[-1] == "error: cannot write stdout: No space left on device"


def test_no_space_left_closes_hdf5_before_the_error():
    """/dev/full refuses every write with ENOSPC, as a full disk does."""
    with pytest.raises(LipfitError, match="^cannot write 'out.h5': No space left on device$"):
        with hdf5_writer("/dev/full", "out.h5") as f:
            f.create_dataset("x", data=np.zeros((1000, 3)))
            handle = f
    assert not handle.id.valid  # closed before the error reached the caller


@pytest.mark.parametrize("target,message", [
    ("out", "cannot write 'out': it is a folder; give a file name"),
    ("missing/out.h5", "cannot write 'missing/out.h5': folder 'missing' does not exist"),
], ids=["folder-as-path", "missing-folder"])
def test_unwritable_paths_are_refused_before_any_work(folder, target, message, cli, monkeypatch):
    (folder / "out").mkdir()
    monkeypatch.chdir(folder)
    r = cli("sample", "--n", "50", "--domain", "box.yaml", "-o", target)
    assert r.exit_code == 1 and r.stderr.strip().splitlines() == [f"error: {message}"], r.stderr
    r = cli("fit", "old.h5", "--method", "midpoint", "-o", target)
    assert r.exit_code == 1 and r.stderr.strip().splitlines() == [f"error: {message}"], r.stderr
    assert _left_behind(folder) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder(folder, cli, monkeypatch):
    ro = folder / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    monkeypatch.chdir(folder)
    try:
        r = cli("sample", "--n", "50", "--domain", "box.yaml", "-o", "ro/out.h5")
        assert r.exit_code == 1
        assert r.stderr.strip().splitlines() == ["error: cannot write 'ro/out.h5': permission denied (folder 'ro')"]
        r = cli("predict", "model.h5", "points.npy", "-o", "ro/p.csv")
        assert r.exit_code == 1 and "cannot write 'ro/p.csv'" in r.stderr and "ermission denied" in r.stderr
    finally:
        ro.chmod(0o755)
    assert list(ro.iterdir()) == []


def test_a_refused_permission_names_the_users_path(folder, cli, monkeypatch):
    """As root the folder check passes, so the system's refusal at creating the temporary file is
    simulated: the error still names the path the user gave, not the temporary one."""
    import errno
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(folder / ".out.h5.x.tmp"))

    monkeypatch.chdir(folder)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    r = cli("sample", "--n", "50", "--domain", "box.yaml", "-o", "out.h5")
    assert r.exit_code == 1 and r.stderr.strip().splitlines()[-1] == "error: cannot write 'out.h5': Permission denied"
    assert not (folder / "out.h5").exists()


def test_the_checksum_of_a_large_array_does_not_depend_on_the_slab_it_is_read_in(tmp_path, monkeypatch):
    """Arrays above a size are hashed a slab of rows at a time (memory stays bounded for files
    of any size): the table is the same whether they are read whole or in slabs."""
    from lipfit.files import checksum

    path = tmp_path / "big.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.random.default_rng(0).normal(size=(1000, 7))
        f["n"] = np.arange(999, dtype=">i4")
        whole = checksum._items(f)
        monkeypatch.setattr(checksum, "_SLAB_BYTES", 800)
        assert checksum._items(f) == whole
