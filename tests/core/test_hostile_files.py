"""Hostile files: random bytes, structurally mutated files and byte-flipped files give clean
errors (LipfitError, or a clean CLI exit) and never a crash, a hang or code execution; strings that
look like code or import paths, planted anywhere in a file, are never evaluated or imported."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lipfit.errors import LipfitError

from tests.helpers import BOX, ROOT, edit_h5

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> dict[str, Path]:
    """A dataset, an extension model, a LipNet model and a trajectories file."""
    pytest.importorskip("torch")
    from lipfit.data.dataset import write_dataset
    from lipfit.data.sampling import plan_sample, sample
    from lipfit.domain import load_domain
    from lipfit.fitting.record import write_model
    from lipfit.fitting.stage import fit

    d = tmp_path_factory.mktemp("valid")
    ds = sample(plan_sample(load_domain(BOX), None, False, 2, 12, "uniform", None, 0))
    out = {"dataset": d / "data.h5", "model": d / "model.h5", "lipnet": d / "lipnet.h5"}
    write_dataset(str(out["dataset"]), ds, {"command": "test"})
    write_model(str(out["model"]), fit(ds, "mcshane"), {"command": "test"})
    write_model(str(out["lipnet"]), fit(ds, "p3", options={"width": 4, "depth": 1, "steps": 2, "polish": 0,
                                                           "seed": 0}), {"command": "test"})
    from typer.testing import CliRunner

    from lipfit.cli import app

    out["trajectories"] = d / "traj.h5"
    r = CliRunner().invoke(app, ["simulate", str(out["model"]), "--n", "2", "--t-final", "0.1",
                                 "-o", str(out["trajectories"])])
    assert r.exit_code == 0, r.output
    return out


def _read_everything(path: str) -> None:
    """Every reader a command uses on a file of unknown kind, down to the rebuilt predictor."""
    from lipfit.data.dataset import read_dataset
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.record import read_model
    from lipfit.render.describe import describe

    describe(path)
    try:
        read_dataset(path)
    except LipfitError:
        pass
    try:
        rec, _ = read_model(path)
    except LipfitError:
        return
    pred = load_predictor(rec)
    pred.predict(rec.dataset.x[:3])


def _clean(path: str) -> None:
    try:
        _read_everything(path)
    except LipfitError:
        pass


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(body=st.binary(max_size=4096), signed=st.booleans())
def test_random_bytes_give_clean_errors(tmp_path, body, signed):
    path = tmp_path / "random.h5"
    path.write_bytes((HDF5_SIGNATURE if signed else b"") + body)
    with pytest.raises(LipfitError):
        _read_everything(str(path))


ATTR_VALUES = st.one_of(
    st.text(max_size=30), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(-1e3, 1e3), max_size=5).map(np.array), st.just("{not json"), st.just("[]"),
    st.just('{"a": {"tensor": "nope"}}'), st.just(np.array([], dtype=np.float64)))
ARRAYS = st.one_of(
    st.integers(0, 4).map(lambda n: np.zeros((n, 3))), st.integers(1, 4).map(lambda n: np.ones((n,))),
    st.just(np.array([b"text"])), st.just(np.full((2, 3), np.nan)), st.just(np.zeros((2, 2, 2))),
    st.just(np.array(7.0)))


def _objects(f: h5py.File) -> list[str]:
    names: list[str] = ["/"]
    f.visit(names.append)
    return names


# the same examples on every run (CI stays reproducible); the exhaustive sweep below covers every
# single mutation, this test adds random combinations of up to three
@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["dataset", "model", "lipnet", "trajectories"]), data=st.data())
def test_structural_mutations_give_clean_errors(valid, tmp_path, kind, data):
    path = tmp_path / "mutated.h5"
    shutil.copy(valid[kind], path)
    with edit_h5(path) as f:
        for _ in range(data.draw(st.integers(1, 3))):
            names = _objects(f)
            target = f[data.draw(st.sampled_from(names))]
            action = data.draw(st.sampled_from(["del_attr", "set_attr", "replace", "delete"]))
            if action in ("del_attr", "set_attr") and len(target.attrs):
                key = data.draw(st.sampled_from(sorted(target.attrs)))
                if action == "del_attr":
                    del target.attrs[key]
                else:
                    target.attrs[key] = data.draw(ATTR_VALUES)
            elif action in ("replace", "delete") and target.name != "/":
                parent, name = target.parent, target.name.rsplit("/", 1)[1]
                del parent[name]
                if action == "replace":
                    parent[name] = data.draw(ARRAYS)
    _clean(str(path))


ATTR_CASES = ["", 7, -1.5, float("nan"), np.array([1.0, 2.0]), "{not json", "[]", np.array([], dtype=np.float64)]
ARRAY_CASES = [np.zeros((0, 3)), np.ones((2,)), np.array([b"text"]), np.full((2, 3), np.nan), np.zeros((2, 2, 2)),
               np.array(7.0)]


def _single_mutations(src: Path) -> list[tuple[str, str, object]]:
    with h5py.File(src) as f:
        names = _objects(f)
        cases = []
        for name in names:
            for key in f[name].attrs:
                cases += [(name, "del_attr", key)] + [(name, "set_attr", (key, v)) for v in ATTR_CASES]
            if name != "/":
                cases += [(name, "delete", None)] + [(name, "replace", v) for v in ARRAY_CASES]
    return cases


def _apply(f: h5py.File, name: str, action: str, arg) -> None:
    obj = f[name]
    if action == "del_attr":
        del obj.attrs[arg]
    elif action == "set_attr":
        obj.attrs[arg[0]] = arg[1]
    else:
        parent, leaf = obj.parent, obj.name.rsplit("/", 1)[1]
        del parent[leaf]
        if action == "replace":
            parent[leaf] = arg


KINDS = ["dataset", "model", "lipnet", "trajectories"]
#: make test tries every SAMPLED-th single mutation (a different residue for each kind); the slow
#: tier (make test-slow) tries them all
SAMPLED = 6


def _mutate_each(valid, tmp_path, kind: str, stride: int) -> None:
    cases = _single_mutations(valid[kind])
    assert len(cases) > 50
    for k, (name, action, arg) in list(enumerate(cases))[KINDS.index(kind) % stride::stride]:
        path = tmp_path / f"m{k}.h5"
        shutil.copy(valid[kind], path)
        with edit_h5(path) as f:
            _apply(f, name, action, arg)
        try:
            _clean(str(path))
        except Exception as exc:  # noqa: BLE001 - report which mutation escaped
            raise AssertionError(f"{kind}: {action} {name} {arg!r}: {type(exc).__name__}: {exc}") from exc
        path.unlink()


@pytest.mark.parametrize("kind", KINDS)
def test_a_sample_of_single_mutations_gives_clean_errors(valid, tmp_path, kind):
    """Every SAMPLED-th of the exhaustive cases below."""
    _mutate_each(valid, tmp_path, kind, SAMPLED)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_every_single_mutation_gives_a_clean_error(valid, tmp_path, kind):
    """Exhaustive: each object deleted or replaced by each bad array, each attribute deleted or
    set to each bad value, one at a time."""
    _mutate_each(valid, tmp_path, kind, 1)


BYTE_FLIPPER = r"""
import random, sys
from pathlib import Path
sys.path.insert(0, sys.argv[3])
from tests.core.test_hostile_files import _clean
src, seed = Path(sys.argv[1]), int(sys.argv[2])
raw = bytearray(src.read_bytes())
rng = random.Random(seed)
for k in range(int(sys.argv[4])):
    buf = bytearray(raw)
    for _ in range(rng.randint(1, 8)):
        i = rng.randrange(8, len(buf))
        buf[i] = rng.randrange(256)
    p = src.with_name(f"flip{k}.h5")
    p.write_bytes(bytes(buf))
    _clean(str(p))   # anything but LipfitError propagates and fails the run
print("ok")
"""


@pytest.mark.parametrize("kind", ["dataset", "lipnet"])
def test_byte_flips_never_crash_or_hang(valid, tmp_path, kind):
    """In a child process (a crash of the HDF5 C library would show as a signal) with a time
    limit (a hang as a timeout)."""
    src = tmp_path / "src.h5"
    shutil.copy(valid[kind], src)
    root = str(ROOT)
    r = subprocess.run([sys.executable, "-c", BYTE_FLIPPER, str(src), "0", root, "40"], capture_output=True,
                       text=True, timeout=240, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


# --- planted code -------------------------------------------------------------------------------
PLANTS = ["__import__('os').system('touch {canary}')", "os:system", "evilmod:run", "evilmod.py:run",
          "!!python/object/apply:os.system ['touch {canary}']", "eval(open('{canary}','w'))",
          "{{\"__reduce__\": \"os.system\"}}", "cos\nsystem\n(S'touch {canary}'\ntR."]


@pytest.fixture
def evil_module(tmp_path, monkeypatch):
    """A module that, if ever imported, writes a canary file."""
    canary = tmp_path / "CANARY"
    (tmp_path / "evilmod.py").write_text(f"open({str(canary)!r}, 'w').write('imported')\n"
                                         "def run(x):\n    return x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return canary


def _plant(path: Path, canary: Path) -> None:
    with edit_h5(path) as f:
        for name in _objects(f):
            obj = f[name]
            for key in list(obj.attrs):
                value = obj.attrs[key]
                if isinstance(value, (str, bytes)) and key not in ("format",):
                    if key in ("config", "design") or key in obj.attrs and _is_json(value):
                        continue
                    obj.attrs[key] = PLANTS[hash((name, key)) % len(PLANTS)].format(canary=canary)
            for k, plant in enumerate(PLANTS):
                obj.attrs[f"planted_{k}"] = plant.format(canary=canary)


def _is_json(value) -> bool:
    try:
        json.loads(value)
        return True
    except (ValueError, TypeError):
        return False


@pytest.mark.parametrize("kind", ["dataset", "model", "lipnet", "trajectories"])
def test_planted_code_is_never_run_or_imported(valid, tmp_path, evil_module, kind, cli):
    path = tmp_path / f"{kind}.h5"
    shutil.copy(valid[kind], path)
    _plant(path, evil_module)
    with edit_h5(path) as f:  # and as the generator / backend names the readers look up
        for g in (f, f.get("dataset")):
            if g is not None and "generator" in g.attrs:
                g.attrs["generator"] = "evilmod:run"
        if "backend" in f.attrs:
            f.attrs["backend"] = "evilmod"
    _clean(str(path))
    for args in (["info", str(path), "--json"], ["certify", str(path)], ["bound", str(path)],
                 ["simulate", str(path), "--n", "2", "--t-final", "0.1", "-o", str(tmp_path / "t.h5")],
                 ["fit", str(path), "--method", "mcshane", "-o", str(tmp_path / "m.h5")]):
        r = cli(*args)
        assert r.exit_code in (0, 1, 2), (args, r.output)
        assert "Traceback" not in r.stderr and "internal error" not in r.stderr, (args, r.stderr)
    assert not evil_module.exists(), "a planted string was imported or executed"
    assert "evilmod" not in sys.modules


def test_yaml_tags_are_not_constructed(tmp_path, evil_module, cli):
    bad = tmp_path / "box.yaml"
    bad.write_text("bounds: !!python/object/apply:os.system ['touch %s']\n" % evil_module)
    r = cli("sample", "--domain", str(bad), "--n", "3", "-o", str(tmp_path / "o.h5"))
    assert r.exit_code == 1 and r.stderr.startswith("error: ")
    assert not evil_module.exists()
