"""lipfit export: plain torch modules and ONNX graphs, certificates recomputed, outputs equal."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import lipfit  # noqa: E402
from lipfit.export.stage import agreement  # noqa: E402

from tests.helpers import sha  # noqa: E402

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (60, 2))
    y = np.stack([np.sin(2 * x[:, 0]) * x[:, 1], np.cos(x[:, 1]) - x[:, 0] ** 2], axis=1)
    return lipfit.from_arrays(x, y, noise_bound=0.0)


def _points(ds, n=10_000, seed=5):
    rng = np.random.default_rng(seed)
    box = ds.box
    return box.lo - box.widths / 4 + rng.random((n, box.dim)) * 1.5 * box.widths


def _onnx_outputs(path, x):
    runtime = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return runtime.run(["y"], {"x": x})[0]


def _torch_outputs(path, x):
    with torch.no_grad():
        return torch.export.load(str(path)).module()(torch.as_tensor(x)).numpy()


NETS = [("p1", {"layer": "sandwich"}), ("p1", {"layer": "orthogonal"}), ("p1", {"layer": "spectral"}),
        ("p1", {"layer": "sll"}), ("p1", {"layer": "aol", "activation": "softplus"}),
        ("mse", {"activation": "tanh"})]


@pytest.mark.parametrize("method, options", NETS, ids=[o.get("layer", m) for m, o in NETS])
def test_networks_export_with_their_certificate(data, tmp_path, method, options):
    model = lipfit.fit(data, method=method, width=16, depth=2, steps=25, seed=1, **options)
    x = _points(data)
    want = model.predict(x)
    for fmt, suffix, tol, run in (("torch", ".pt2", 1e-12, _torch_outputs), ("onnx", ".onnx", 1e-9, _onnx_outputs)):
        path = tmp_path / f"m{suffix}"
        meta = model.export(str(path))
        assert meta["export_format"] == fmt
        got = run(path, x)
        assert got.dtype == np.float64 and got.shape == want.shape
        assert agreement(got, want) <= tol, (fmt, agreement(got, want))
        cert = meta["certified_lipschitz"]
        assert cert == pytest.approx(model.certified_lipschitz, rel=1e-12)
        # the stored certificate bounds the exported function: pairs never exceed it
        a, b = x[:5000], x[5000:] + 1e-3 * np.random.default_rng(2).normal(size=(5000, 2))
        ratio = np.linalg.norm(run(path, a) - run(path, b), axis=1) / np.linalg.norm(a - b, axis=1)
        assert ratio.max() <= cert
    if method == "p1":
        assert meta["layer"] == options["layer"]


def test_certificate_is_recomputed_from_the_exported_weights(data):
    """Scaling the exported output weights scales the recomputed certificate: it is not copied."""
    from dataclasses import replace

    from lipfit.exact.graph import Graph, affine

    model = lipfit.fit(data, method="p1", layer="sandwich", width=8, depth=2, steps=10, seed=0)
    graph = model.predictor.export_graph()
    base = model.predictor.certify_graph(graph)["value"]
    last = graph.ops[-1]
    scaled = replace(graph, ops=graph.ops[:-1] + (affine(3 * last["weight"], last["bias"]),))
    assert isinstance(scaled, Graph)
    assert model.predictor.certify_graph(scaled)["value"] == pytest.approx(3 * base, rel=1e-12)


@pytest.mark.parametrize("method", ["mcshane", "whitney", "midpoint"])
def test_extensions_export_as_explicit_graphs(data, tmp_path, method):
    model = lipfit.fit(data, method=method)
    x = _points(data, 4000)
    want = model.predict(x)
    onnx_path, torch_path = tmp_path / "e.onnx", tmp_path / "e.pt2"
    meta = model.export(str(onnx_path))
    assert agreement(_onnx_outputs(onnx_path, x), want) <= 1e-12
    assert meta["certified_lipschitz"] == model.certified_lipschitz  # re-derived, the same formula
    model.export(str(torch_path))
    assert agreement(_torch_outputs(torch_path, x), want) <= 1e-12
    ops = {n.op_type for n in onnx.load(str(onnx_path)).graph.node}
    assert {"ReduceMin", "ReduceMax"} & ops and "Sqrt" in ops


def test_onnx_metadata_and_info(cli, tmp_path, data):
    path = tmp_path / "m.h5"
    lipfit.fit(data, method="midpoint").save(str(path))
    out = tmp_path / "m.onnx"
    r = cli("export", str(path), "--format", "onnx", "-o", str(out))
    assert r.exit_code == 0, r.output
    props = {p.key: json.loads(p.value) for p in onnx.load(str(out)).metadata_props}
    assert props["lipfit.certified_lipschitz"] > 0
    assert props["lipfit.lipschitz_data"] == data.lipschitz_data
    assert props["lipfit.domain"]["lower"] == list(data.box.lower)
    assert props["lipfit.provenance"]["export"]["inputs"] == {str(path): sha(path)}
    info = json.loads(cli("info", str(out), "--json").stdout)
    assert info["format"] == "lipfit.export" and info["export"]["certified_lipschitz"] == props["lipfit.certified_lipschitz"]
    assert cli("info", str(out)).exit_code == 0
    pt = tmp_path / "m.pt2"
    assert cli("export", str(path), "-o", str(pt)).exit_code == 0
    info = json.loads(cli("info", str(pt), "--json").stdout)
    assert info["export"]["export_format"] == "torch" and info["export"]["domain"]["names"] == ["x1", "x2"]


def test_refusals_are_one_line_and_write_nothing(cli, tmp_path, data):
    path = tmp_path / "k.h5"
    lipfit.fit(data, method="kirszbraun").save(str(path))
    before = sha(path)
    out = tmp_path / "k.onnx"
    r = cli("export", str(path), "-o", str(out))
    assert r.exit_code == 1 and "kirszbraun cannot be exported" in r.output and "Traceback" not in r.output
    assert not out.exists() and sha(path) == before
    mc = tmp_path / "m.h5"
    lipfit.fit(data, method="mcshane").save(str(mc))
    r = cli("export", str(mc), "--format", "tflite", "-o", str(tmp_path / "m.tfl"))
    assert r.exit_code == 2 and "unknown format 'tflite'" in r.output and "onnx" in r.output
    r = cli("export", str(mc), "-o", str(tmp_path / "m.bin"))
    assert r.exit_code == 2 and "--format" in r.output
    assert not list(tmp_path.glob("m.bin*")) and not list(tmp_path.glob(".m.*"))
