"""Bad input, every command: the contract's exit code, exactly one ``error:`` line on stderr, no
traceback, no output file (nor a stray temporary one), and every input file byte-for-byte
unchanged.  Each case names the words the message must contain."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import BOX, edit_h5, sha, torch_available

GOOD_YAML = BOX.read_text()
YAML = {
    "malformed.yaml": "bounds: [1, 2\n",
    "notmapping.yaml": "- 1\n- 2\n",
    "wrongtype.yaml": "bounds: 5\n",
    "nonnumeric.yaml": "bounds:\n  x1: [a, b]\n",
    "inverted.yaml": "bounds:\n  x1: [2, -2]\n",
    "zerowidth.yaml": "bounds:\n  x1: [1, 1]\n  x2: [0, 1]\n",
    "infinite.yaml": "bounds:\n  x1: [0, .inf]\n",
    "unknownkey.yaml": GOOD_YAML + "colour: blue\n",
    "badnoise.yaml": GOOD_YAML.replace("noise: 0.0", "noise: -1"),
    "badgen.yaml": GOOD_YAML.replace("generator: paper", "generator: nosuchsystem"),
    "fitbad.yaml": "polish: [1, 2]\n",
    "fitunknown.yaml": "learning_rate_of_doom: 3\n",
    "sweep_ok.yaml": "datasets: {d: data.h5}\ngrid: {method: mcshane}\n",
    "sweep_unknownkey.yaml": "datasets: {d: data.h5}\ngrid: {method: mcshane}\ncolour: blue\n",
    "sweep_badmethod.yaml": "datasets: {d: data.h5}\ngrid: {method: p9}\n",
    "sweep_empty.yaml": "datasets: {d: data.h5}\ngrid: {method: []}\n",
    "sweep_nothing.yaml": "datasets: {d: data.h5}\n",
    "sweep_nodata.yaml": "datasets: {d: missing.h5}\ngrid: {method: mcshane}\n",
    "sweep_option.yaml": "datasets: {d: data.h5}\ngrid: {method: mcshane, layr: sandwich}\n",
    "sweep_layer.yaml": "datasets: {d: data.h5}\ngrid: {method: p1, layer: dense}\n",
    "sweep_runopt.yaml": "datasets: {d: data.h5}\nruns: [{method: mcshane, layer: sandwich}]\n",
    "sweep_rundata.yaml": "datasets: {d: data.h5}\nruns: [{method: mcshane, dataset: e}]\n",
}
CSV = {
    "conflict.csv": "x1,x2,x3,y\n0,0,0,1\n0,0,0,2\n1,1,1,0\n",
    "outside.csv": "x1,x2,x3,y\n0,0,0,1\n5,0,0,2\n1,1,1,0\n",
    "nan.csv": "x1,x2,x3,y\n0,0,0,1\nnan,0,0,2\n1,1,1,0\n",
    "empty.csv": "x1,x2,x3,y\n",
    "ragged.csv": "x1,x2,x3,y\n0,0,0,1\n1,1\n",
    "text.csv": "x1,x2,x3,y\n0,0,zero,1\n1,1,1,0\n",
    "traj_ok.csv": "id,t,x1,x2\n0,0,1,0\n0,0.1,0.99,-0.1\n0,0.2,0.98,-0.2\n1,0,0,1\n1,0.1,0.1,0.99\n",
    "traj3.csv": "t,x1,x2,x3\n0,1,0,0\n0.1,0.99,-0.1,0\n0.2,0.98,-0.2,0.1\n",
    "traj_single.csv": "id,t,x1,x2\n0,0,1,0\n0,0.1,0.99,-0.1\n1,0,0,1\n",
    "traj_backwards.csv": "id,t,x1,x2\n0,0,1,0\n0,0.1,0.99,-0.1\n0,0.1,0.98,-0.2\n",
    "traj_nan.csv": "id,t,x1,x2\n0,0,1,0\n0,0.1,nan,-0.1\n0,0.2,0.98,-0.2\n",
}


def _edit(src: Path, dst: Path, fn) -> Path:
    shutil.copy(src, dst)
    with edit_h5(dst) as f:
        fn(f)
    return dst


def _replace(name: str, value):
    def fn(f):
        del f[name]
        f[name] = value
    return fn


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """Valid inputs (data.h5, model.h5, vec1d.h5 ...) and broken variants of them."""
    from lipfit.data.dataset import write_dataset
    from lipfit.data.sampling import plan_sample, sample
    from lipfit.domain import load_domain
    from lipfit.fitting.record import write_model
    from lipfit.fitting.stage import fit

    d = tmp_path_factory.mktemp("inputs")
    ds = sample(plan_sample(load_domain(BOX), None, False, 3, 40, "uniform", None, 0))
    p = {"data.h5": d / "data.h5"}
    write_dataset(str(p["data.h5"]), ds, {"command": "test"})
    write_model(str(d / "model.h5"), fit(ds, "mcshane"), {"command": "test"})
    write_model(str(d / "l1model.h5"), fit(ds, "mcshane", options={"metric": "l1"}), {"command": "test"})
    p["model.h5"] = d / "model.h5"
    p["l1model.h5"] = d / "l1model.h5"
    for name, domain, system in (("scalar.h5", load_domain(BOX), "norm"), ("vec1d.h5", None, "sine")):
        other = sample(plan_sample(domain, system, False, None, 30, "uniform", None, 0))
        write_dataset(str(d / name), other, {"command": "test"})
        p[name] = d / name
    write_model(str(d / "scalarmodel.h5"), fit(read(p["scalar.h5"]), "mcshane"), {"command": "test"})
    p["scalarmodel.h5"] = d / "scalarmodel.h5"
    good = p["data.h5"].read_bytes()
    (d / "text.h5").write_text("this is not an HDF5 file\n")
    (d / "truncated.h5").write_bytes(good[: len(good) // 2])
    (d / "empty.h5").write_bytes(b"")
    p.update({k: d / k for k in ("text.h5", "truncated.h5", "empty.h5")})
    n = ds.n_points
    edits = {
        "wrongformat.h5": lambda f: f.attrs.__setitem__("format", "someone.else"),
        "futureversion.h5": lambda f: f.attrs.__setitem__("format_version", 99),
        "noformat.h5": lambda f: f.attrs.__delitem__("format"),
        "missing_y.h5": lambda f: f.__delitem__("y"),
        "nan_x.h5": _replace("x", np.where(np.arange(n)[:, None] == 0, np.nan, ds.x)),
        "inf_y.h5": _replace("y", np.where(np.arange(n)[:, None] == 1, np.inf, ds.y)),
        "rows.h5": _replace("y", ds.y[:-1]),
        "zerorows.h5": lambda f: (_replace("x", np.empty((0, 3)))(f), _replace("y", np.empty((0, 3)))(f)),
        "strings.h5": _replace("x", np.array([b"a", b"b"])),
        "outside.h5": _replace("x", ds.x * 10),
    }
    for name, fn in edits.items():
        p[name] = _edit(p["data.h5"], d / name, fn)
    model_edits = {
        "model_badbackend.h5": lambda f: f.attrs.__setitem__("backend", "nosuchbackend"),
        "model_badmethod.h5": lambda f: f.attrs.__setitem__("method", "nosuchmethod"),
        "model_noparams.h5": lambda f: f.__delitem__("parameters"),
        "model_version.h5": lambda f: f.attrs.__setitem__("format_version", 99),
        "model_badjson.h5": lambda f: f.attrs.__setitem__("config", "{not json"),
    }
    for name, fn in model_edits.items():
        p[name] = _edit(p["model.h5"], d / name, fn)
    for name, text in {**YAML, **CSV}.items():
        (d / name).write_text(text)
        p[name] = d / name
    np.save(d / "points2d.npy", np.zeros((4, 2)))
    np.save(d / "pointsnan.npy", np.array([[0.0, np.nan, 0.0]]))
    np.save(d / "points.npy", np.zeros((4, 3)))
    np.save(d / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    for k in ("points2d.npy", "pointsnan.npy", "points.npy", "objects.npy"):
        p[k] = d / k
    return p


def read(path: Path):
    from lipfit.data.dataset import read_dataset
    return read_dataset(str(path))[0]


S = ["sample", "--seed", "0"]
CASES = [
    # --- sample: names, sizes, YAML, imports
    (S + ["--generator", "nosuch", "--n", "5"], 2, "unknown generator"),
    (S + ["--domain", "{malformed.yaml}", "--n", "5"], 1, "malformed.yaml"),
    (S + ["--domain", "{notmapping.yaml}", "--n", "5"], 1, "mapping"),
    (S + ["--domain", "{wrongtype.yaml}", "--n", "5"], 1, "bounds"),
    (S + ["--domain", "{nonnumeric.yaml}", "--n", "5"], 1, "x1"),
    (S + ["--domain", "{inverted.yaml}", "--n", "5", "--generator", "norm"], 1, "bounds.x1"),
    (S + ["--domain", "{zerowidth.yaml}", "--n", "5", "--generator", "norm"], 1, "bounds.x1"),
    (S + ["--domain", "{infinite.yaml}", "--n", "5", "--generator", "norm"], 1, "finite"),
    (S + ["--domain", "{unknownkey.yaml}", "--n", "5"], 1, "colour"),
    (S + ["--domain", "{badnoise.yaml}", "--n", "5"], 1, "noise"),
    (S + ["--domain", "{badgen.yaml}", "--n", "5"], 2, "nosuchsystem"),
    (S + ["--domain", "missing.yaml", "--n", "5"], 1, "cannot read"),
    (S + ["--domain", str(BOX), "--n", "-3"], 2, "--n"),
    (S + ["--domain", str(BOX), "--n", "1000000000000"], 1, "GiB"),
    (S + ["--domain", str(BOX), "--grid", "100000"], 1, "GiB"),
    (S + ["--domain", str(BOX), "--grid", "1"], 2, "--grid"),
    (S + ["--domain", str(BOX), "--n", "5", "--noise", "-1"], 2, "--noise"),
    (S + ["--domain", str(BOX), "--n", "5", "--scheme", "lhs"], 2, "sobol"),
    (S + ["--domain", str(BOX), "--n", "5", "--time-limit", "0"], 2, "--time-limit"),
    (["sample", "--domain", str(BOX), "--n", "5", "--seed", "-1"], 2, "--seed"),
    (S + ["--domain", str(BOX)], 2, "nothing to sample"),
    (S + ["--from", "{conflict.csv}"], 1, "rows"),
    (S + ["--from", "{outside.csv}", "--domain", str(BOX)], 1, "outside"),
    (S + ["--from", "{nan.csv}"], 1, "NaN"),
    (S + ["--from", "{empty.csv}"], 1, "no data"),
    (S + ["--from", "{ragged.csv}"], 1, "ragged.csv"),
    (S + ["--from", "{text.csv}"], 1, "number"),
    (S + ["--from", "{objects.npy}"], 1, "objects.npy"),
    (S + ["--from", "{text.h5}"], 1, "not an HDF5 file"),
    (S + ["--from", "{conflict.csv}", "--inputs", "x9"], 2, "x9"),
    (S + ["--from", "missing.csv"], 1, "no such file"),
    (S + ["--from", "{nan.csv}", "--n", "4"], 2, "--from"),
    # --- sample --from-trajectories
    (S + ["--from-trajectories", "{traj_single.csv}", "--trajectory", "id", "--noise", "0", "--lg", "1"], 1,
     "at least 2"),
    (S + ["--from-trajectories", "{traj_backwards.csv}", "--trajectory", "id", "--noise", "0", "--lg", "1"], 1,
     "do not increase"),
    (S + ["--from-trajectories", "{traj_nan.csv}", "--trajectory", "id", "--noise", "0", "--lg", "1"], 1, "NaN"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--trajectory", "id", "--lg", "1"], 2, "--noise"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--trajectory", "id", "--noise", "0"], 2, "--lg"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--noise", "0", "--lg", "lots"], 2, "--lg"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--noise", "0", "--lg", "1", "--stride", "0"], 2, "--stride"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--noise", "0", "--lg", "1", "--trajectory", "run"], 2, "run"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--noise", "0", "--lg", "1", "--n", "5"], 2, "--n"),
    (S + ["--from-trajectories", "{traj_ok.csv}", "--trajectory", "id", "--noise", "0", "--lg", "1e6"], 1,
     "phi >= 1"),
    (S + ["--domain", str(BOX), "--n", "5", "--stride", "3"], 2, "--from-trajectories"),
    (["simulate", "{model.h5}", "--against", "{traj3.csv}", "--n", "3"], 2, "--n"),
    (["simulate", "{model.h5}", "--against", "{traj_ok.csv}", "--trajectory", "id"], 1, "the model 3"),
    (["simulate", "{model.h5}", "--n", "3", "--noise", "0.1"], 2, "--against"),
    # --- fit: bad data files, names, numbers, configs
    (["fit", "{text.h5}"], 1, "not an HDF5 file"),
    (["fit", "{empty.h5}"], 1, "not an HDF5 file"),
    (["fit", "{truncated.h5}"], 1, "truncated.h5"),
    (["fit", "{wrongformat.h5}"], 1, "someone.else"),
    (["fit", "{noformat.h5}"], 1, "format"),
    (["fit", "{futureversion.h5}"], 1, "format_version"),
    (["fit", "{missing_y.h5}"], 1, "'y'"),
    (["fit", "{nan_x.h5}"], 1, "NaN"),
    (["fit", "{inf_y.h5}"], 1, "NaN"),
    (["fit", "{rows.h5}"], 1, "rows"),
    (["fit", "{zerorows.h5}"], 1, "empty"),
    (["fit", "{strings.h5}"], 1, "'x'"),
    (["fit", "{outside.h5}"], 1, "outside"),
    (["fit", "{data.h5}", "--method", "p3", "--resume", "{data.h5}"], 1, "lipfit.dataset"),
    (["fit", "missing.h5"], 1, "no such file"),
    (["fit", "{data.h5}", "--method", "nope"], 2, "kirszbraun"),
    # --- fit: metrics and input weights
    (["fit", "{data.h5}", "--method", "midpoint", "--metric", "l3"], 2, "linf"),
    (["fit", "{data.h5}", "--method", "midpoint", "--input-weights", "1,-2"], 2, "std"),
    (["fit", "{data.h5}", "--method", "midpoint", "--input-weights", "heavy"], 2, "auto"),
    (["fit", "{data.h5}", "--method", "midpoint", "--input-weights", "1,2,3,4,5,6,7"], 2, "one per input"),
    (["fit", "{data.h5}", "--method", "kirszbraun", "--metric", "l1"], 2, "Hilbert"),
    (["fit", "{data.h5}", "--method", "midpoint", "--input-weights", "auto", "--cv", "1"], 2, "--cv"),
    (["fit", "{data.h5}", "--backend", "nope"], 2, "lipnet"),
    (["fit", "{data.h5}", "--method", "p1", "--backend", "extension"], 2, "belongs to backend"),
    (["fit", "{data.h5}", "--method", "p1", "--layer", "dense"], 2, "sandwich"),
    (["fit", "{data.h5}", "--method", "p1", "--activation", "swish"], 2, "relu"),
    (["fit", "{data.h5}", "--method", "p1", "--width", "0"], 2, "--width"),
    (["fit", "{data.h5}", "--method", "p1", "--depth", "-1"], 2, "--depth"),
    (["fit", "{data.h5}", "--method", "p3", "--steps", "0"], 2, "--steps"),
    (["fit", "{data.h5}", "--method", "p2", "--rho", "-0.1"], 2, "--rho"),
    (["fit", "{data.h5}", "--method", "p1", "--rho", "0.1"], 2, "p2 and p3"),
    (["fit", "{data.h5}", "--method", "mcshane", "--eps", "-1"], 2, "--eps"),
    (["fit", "{data.h5}", "--method", "mcshane", "--lipschitz", "0.5"], 2, "L_data"),
    (["fit", "{data.h5}", "--method", "mcshane", "--output-norm", "7"], 2, "inf"),
    (["fit", "{data.h5}", "--method", "mcshane", "--width", "3"], 2, "does not apply"),
    (["fit", "{data.h5}", "--method", "mse", "--weight-decay", "-1"], 2, "weight_decay"),
    (["fit", "{data.h5}", "--method", "p1", "--device", "tpu"], 2, "cuda"),
    (["fit", "{data.h5}", "--method", "p1", "--config", "{malformed.yaml}"], 1, "malformed.yaml"),
    (["fit", "{data.h5}", "--method", "p1", "--config", "{fitbad.yaml}"], 2, "polish"),
    (["fit", "{data.h5}", "--method", "p1", "--config", "{fitunknown.yaml}"], 2, "learning-rate-of-doom"),
    (["fit", "{data.h5}", "--method", "p3", "--resume", "{text.h5}"], 1, "not an HDF5 file"),
    (["fit", "{data.h5}", "--method", "p3", "--resume", "{model.h5}"], 2, "--resume"),
    # --- certify
    (["certify", "{text.h5}"], 1, "not an HDF5 file"),
    (["certify", "{data.h5}"], 1, "lipfit.dataset"),
    (["certify", "{model.h5}", "--test", "{vec1d.h5}"], 1, "model is 3"),
    (["certify", "{model.h5}", "--test", "{truncated.h5}"], 1, "truncated.h5"),
    (["certify", "{model.h5}", "--test", "{nan_x.h5}"], 1, "NaN"),
    (["certify", "{model.h5}", "--effort", "huge"], 2, "thorough"),
    (["certify", "{model.h5}", "--json", "--csv"], 2, "one of"),
    (["certify", "{model_badbackend.h5}"], 1, "nosuchbackend"),
    (["certify", "{model_badmethod.h5}"], 1, "nosuchmethod"),
    (["certify", "{model_noparams.h5}"], 1, "parameters"),
    (["certify", "{model_version.h5}"], 1, "format_version"),
    (["certify", "{model_badjson.h5}"], 1, "config"),
    # --- simulate
    (["simulate", "{model.h5}", "--method", "euler", "--n", "5"], 2, "dopri5"),
    (["simulate", "{model.h5}", "--dt", "0", "--n", "5"], 2, "--dt"),
    (["simulate", "{model.h5}", "--t-final", "-1", "--n", "5"], 2, "--t-final"),
    (["simulate", "{model.h5}", "--n", "-1"], 2, "--n"),
    (["simulate", "{model.h5}", "--n", "1000000000"], 1, "GiB"),
    (["simulate", "{model.h5}", "--n", "2000000"], 1, "GiB"),
    (["simulate", "{model.h5}", "--method", "dopri5", "--rtol", "0", "--n", "5"], 2, "--rtol"),
    (["simulate", "{model.h5}", "--initial", "{vec1d.h5}"], 1, "coordinates"),
    (["simulate", "{model.h5}", "--generator", "nosuch", "--n", "5"], 2, "unknown generator"),
    (["simulate", "{scalarmodel.h5}", "--n", "5"], 1, "vector field"),
    (["simulate", "{data.h5}"], 1, "lipfit.dataset"),
    # --- bound
    (["bound", "{model.h5}", "--delta", "0"], 2, "--delta"),
    (["bound", "{model.h5}", "--lg", "1,2,3,4,5,6,7"], 2, "per-input"),
    (["bound", "{model.h5}", "--lg", "1,-2"], 2, "per-input"),
    (["bound", "{l1model.h5}", "--hessian-bound", "1"], 2, "Euclidean norm of the raw inputs"),
    (["predict", "{l1model.h5}", "{points.npy}", "--with-bound", "--lg", "1", "--hessian-bound", "1"], 2,
     "Euclidean norm of the raw inputs"),
    (["export", "{l1model.h5}", "-o", "{OUT}.onnx"], 1, "cannot be exported"),
    (["bound", "{model.h5}", "--delta", "1.5"], 2, "--delta"),
    (["bound", "{model.h5}", "--tolerance", "0"], 2, "--tolerance"),
    (["bound", "{model.h5}", "--t-final", "0"], 2, "--t-final"),
    (["bound", "{model.h5}", "--gain", "-2"], 2, "--gain"),
    (["bound", "{model.h5}", "--lg", "-1"], 2, "--lg"),
    (["bound", "{model.h5}", "--plan"], 2, "--target"),
    (["bound", "{model.h5}", "--plan", "--target", "-1"], 2, "--target"),
    (["bound", "{text.h5}"], 1, "not an HDF5 file"),
    # --- predict
    (["predict", "{model.h5}", "{points2d.npy}"], 1, "3"),
    (["predict", "{model.h5}", "{pointsnan.npy}"], 1, "finite"),
    (["predict", "{model.h5}", "{objects.npy}"], 1, "objects.npy"),
    (["predict", "{model.h5}", "missing.npy"], 1, "no such file"),
    (["predict", "{model.h5}", "{points.npy}", "--lg", "-1", "--with-bound"], 2, "--lg"),
    (["predict", "{model.h5}", "{points.npy}", "-o", "{OUT}.txt"], 2, ".csv"),
    (["predict", "{text.h5}", "{points.npy}"], 1, "not an HDF5 file"),
    (["predict", "{model.h5}", "{points.npy}", "--hessian-bound", "1"], 2, "--with-bound"),
    (["predict", "{model.h5}", "{points.npy}", "--with-bound", "--hessian-bound", "x"], 2, "--hessian-bound"),
    # --- bars (more in tests/core/test_envelope_bars.py)
    (["bars", "{data.h5}", "--lg", "1", "-o", "{OUT}.csv"], 2, "exactly one"),
    (["bars", "{text.h5}", "--predictions", "{points.npy}", "-o", "{OUT}.csv"], 1, "not an HDF5 file"),
    (["bars", "{data.h5}", "--model", "{model.h5}", "-o", "{OUT}.csv"], 2, "--points"),
    (["bars", "{data.h5}", "--model", "{model.h5}", "--points", "{points2d.npy}", "-o", "{OUT}.csv"], 1, "3"),
    (["bars", "{data.h5}", "--model", "{model.h5}", "--points", "{points.npy}", "--lg", "-1", "-o", "{OUT}.csv"],
     2, "--lg"),
    (["bars", "{data.h5}", "--predictions", "{points.npy}", "-o", "{OUT}.csv"], 2, "CSV"),
    # --- next
    (["next", "{text.h5}", "--k", "3", "-o", "{OUT}.csv"], 1, "not an HDF5 file"),
    (["next", "missing.h5", "--k", "3", "-o", "{OUT}.csv"], 1, "no such file"),
    (["next", "{data.h5}", "--k", "0", "-o", "{OUT}.csv"], 2, "--k must be"),
    (["next", "{data.h5}", "--k", "3", "-o", "{OUT}.txt"], 2, "unknown points format"),
    (["next", "{data.h5}", "--lg", "2", "-o", "{OUT}.csv"], 2, "--lg applies to a model"),
    # --- info
    (["info", "{text.h5}"], 1, "not an HDF5 file"),
    (["info", "{truncated.h5}"], 1, "truncated.h5"),
    (["info", "{wrongformat.h5}"], 1, "someone.else"),
    (["info", "missing.h5"], 1, "no such file"),
    # --- export
    (["export", "{text.h5}", "-o", "{OUT}.onnx"], 1, "not an HDF5 file"),
    (["export", "missing.h5", "-o", "{OUT}.onnx"], 1, "no such file"),
    (["export", "{data.h5}", "-o", "{OUT}.onnx"], 1, "expected lipfit.model"),
    (["export", "{model.h5}", "--format", "tflite", "-o", "{OUT}.onnx"], 2, "valid choices: onnx, torch"),
    (["export", "{model.h5}", "-o", "{OUT}.bin"], 2, "--format"),
    (["export", "{model_noparams.h5}", "-o", "{OUT}.onnx"], 1, "parameters"),
    # --- sweep: specs are checked before any directory is made
    (["sweep", "{sweep_unknownkey.yaml}", "-o", "{OUT}"], 2, "colour"),
    (["sweep", "{sweep_badmethod.yaml}", "-o", "{OUT}"], 2, "unknown method 'p9'"),
    (["sweep", "{sweep_empty.yaml}", "-o", "{OUT}"], 2, "empty"),
    (["sweep", "{sweep_nothing.yaml}", "-o", "{OUT}"], 2, "empty"),
    (["sweep", "{sweep_nodata.yaml}", "-o", "{OUT}"], 1, "no such file"),
    (["sweep", "{sweep_option.yaml}", "-o", "{OUT}"], 2, "layr"),
    (["sweep", "{sweep_layer.yaml}", "-o", "{OUT}"], 2, "sandwich"),
    (["sweep", "{sweep_runopt.yaml}", "-o", "{OUT}"], 2, "does not apply to method 'mcshane'"),
    (["sweep", "{sweep_rundata.yaml}", "-o", "{OUT}"], 2, "unknown dataset 'e'; valid choices: d"),
    (["sweep", "{malformed.yaml}", "-o", "{OUT}"], 1, "not valid YAML"),
    (["sweep", "missing.yaml", "-o", "{OUT}"], 1, "cannot read"),
    (["sweep", "{sweep_ok.yaml}"], 2, "-o DIR"),
    (["sweep", "{sweep_ok.yaml}", "-o", "{OUT}", "--scheduler", "tcp://127.0.0.1:9"], 1, "cannot reach"),
    (["sweep", "{sweep_ok.yaml}", "-o", "{OUT}", "--workers", "0"], 2, "--workers"),
    (["sweep", "--report", "{OUT}"], 1, "not a sweep directory"),
]
WRITES = {"sample", "fit", "simulate", "predict"}


#: the LipNet and MLP methods, and the inputs that name one: those cases need torch
TORCH_METHODS = {"p1", "p2", "p3", "mse"}
TORCH_INPUTS = {"{sweep_layer.yaml}"}


def _case(args, code, needle):
    torch = bool(TORCH_METHODS & set(args) or TORCH_INPUTS & set(args))
    return pytest.param(args, code, needle, id=" ".join(args)[:70], marks=[pytest.mark.torch] if torch else [])


@pytest.fixture(autouse=True)
def _no_training(monkeypatch):
    """Bad input must be refused before any training starts (without torch none can)."""
    if not torch_available():
        return
    import lipfit_lipnet.backend as backend

    def refuse(*args, **kw):
        raise AssertionError("training started on bad input")

    for name in ("augmented_lagrangian", "minimise_mse", "polish"):
        monkeypatch.setattr(backend, name, refuse)


def _expand(args, files, out):
    done = []
    for a in args:
        if a.startswith("{OUT}"):
            done.append(str(out) + a[5:])
        elif a.startswith("{") and a.endswith("}"):
            done.append(str(files[a[1:-1]]))
        else:
            done.append(a)
    return done


@pytest.mark.parametrize("args, code, needle", [_case(*c) for c in CASES])
def test_bad_input_fails_cleanly(cli, files, tmp_path, args, code, needle):
    out = tmp_path / "out.h5"
    argv = _expand(args, files, tmp_path / "out")
    if args[0] in WRITES and "-o" not in argv:
        argv += ["-o", str(out)]
    inputs = {p: sha(p) for p in files.values()}
    r = cli(*argv)
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == code, (r.exit_code, r.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr + r.stdout
    assert list(tmp_path.iterdir()) == [], "an output (or temporary) file was left behind"
    assert {p: sha(p) for p in files.values()} == inputs, "an input file changed"


def test_the_suite_covers_every_command():
    from lipfit.cli import app

    names = {c.name or c.callback.__name__ for c in app.registered_commands} - {"backends"}
    assert names <= {c[0][0] for c in CASES}
