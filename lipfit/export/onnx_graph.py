"""A :class:`~lipfit.exact.graph.Graph` as an explicit float64 ONNX graph (opset 17).

Every operation is written with basic ONNX operators (MatMul, Add, Mul, Sub, Sqrt, ReduceSum,
ReduceMin/Max, Where...), in double precision, so onnxruntime's CPU kernels evaluate the same
formulas as lipfit.  The input is ``x`` (N, n), the output ``y`` (N, m), N free.  lipfit's metadata
is in the model's ``metadata_props`` (keys ``lipfit.*``, JSON values).
"""

from __future__ import annotations

import json
from typing import Any, BinaryIO

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from lipfit.exact.graph import Graph

OPSET = 17


class _Builder:
    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.inits: list[onnx.TensorProto] = []
        self.count = 0

    def name(self, stem: str) -> str:
        self.count += 1
        return f"{stem}_{self.count}"

    def const(self, arr: Any, stem: str = "c") -> str:
        n = self.name(stem)
        self.inits.append(numpy_helper.from_array(np.asarray(arr, dtype=np.float64), n))
        return n

    def ints(self, values: list[int]) -> str:
        n = self.name("axes")
        self.inits.append(numpy_helper.from_array(np.asarray(values, dtype=np.int64), n))
        return n

    def op(self, kind: str, *inputs: str, **attrs: Any) -> str:
        out = self.name(kind.lower())
        self.nodes.append(helper.make_node(kind, list(inputs), [out], **attrs))
        return out

    def affine(self, h: str, weight: np.ndarray, bias: np.ndarray) -> str:
        return self.op("Add", self.op("MatMul", h, self.const(np.ascontiguousarray(weight.T), "w")),
                       self.const(bias, "b"))

    def activation(self, h: str, name: str) -> str:
        if name == "relu":
            return self.op("Relu", h)
        if name == "tanh":
            return self.op("Tanh", h)
        if name == "sigmoid":
            return self.op("Sigmoid", h)
        positive = self.op("Greater", h, self.const(0.0))
        if name == "leaky_relu":  # torch: x if x >= 0 else 0.01 x (equal at 0)
            return self.op("Where", positive, h, self.op("Mul", h, self.const(0.01)))
        if name == "elu":  # alpha = 1
            return self.op("Where", positive, h, self.op("Sub", self.op("Exp", h), self.const(1.0)))
        if name == "softplus":  # relu(x) + log(1 + e^-|x|): exactly log(1 + e^x), no switch point
            tail = self.op("Log", self.op("Add", self.const(1.0), self.op("Exp", self.op("Neg", self.op("Abs", h)))))
            return self.op("Add", self.op("Relu", h), tail)
        raise ValueError(name)


def _lower(b: _Builder, h: str, op) -> str:
    kind = op.kind
    if kind == "affine":
        return b.affine(h, op["weight"], op["bias"])
    if kind == "activation":
        return b.activation(h, op["name"])
    if kind == "sandwich":
        z = b.activation(b.affine(h, op["weight_in"], op["bias"]), op["activation"])
        return b.op("MatMul", z, b.const(np.ascontiguousarray(op["weight_out"].T), "w"))
    if kind == "sll":
        w = op["weight"]
        a = b.activation(b.affine(h, w, op["bias"]), op["activation"])
        step = b.op("MatMul", b.op("Mul", a, b.const(op["t"], "t")), b.const(w, "w"))
        return b.op("Sub", h, b.op("Mul", b.const(2.0), step))
    # envelope: distances (N, M, 1) to the stored points, then min / max over them
    diff = b.op("Sub", b.op("Unsqueeze", h, b.ints([1])), b.const(op["points"][None], "points"))
    d = b.op("Sqrt", b.op("ReduceSum", b.op("Mul", diff, diff), b.ints([2]), keepdims=1))
    scaled = b.op("Mul", d, b.const(op["constants"][None, None, :], "L"))
    u = b.op("ReduceMin", b.op("Add", b.const(op["upper"][None], "upper"), scaled), axes=[1], keepdims=0)
    lo = b.op("ReduceMax", b.op("Sub", b.const(op["lower"][None], "lower"), scaled), axes=[1], keepdims=0)
    which = op["kind"]
    if which == "mcshane":
        return u
    if which == "whitney":
        return lo
    return b.op("Mul", b.op("Add", u, lo), b.const(0.5))


def build(graph: Graph, meta: dict[str, Any]) -> onnx.ModelProto:
    b = _Builder()
    h = "x"
    for op in graph.ops:
        h = _lower(b, h, op)
    b.nodes.append(helper.make_node("Identity", [h], ["y"]))
    g = helper.make_graph(
        b.nodes, "lipfit",
        [helper.make_tensor_value_info("x", TensorProto.DOUBLE, ["N", graph.n_in])],
        [helper.make_tensor_value_info("y", TensorProto.DOUBLE, ["N", graph.n_out])],
        b.inits)
    model = helper.make_model(g, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="lipfit",
                              producer_version=str(meta.get("lipfit_version", "")))
    model.ir_version = min(model.ir_version, 9)  # readable by onnxruntime releases of 2023 on
    onnx.helper.set_model_props(model, {f"lipfit.{k}": json.dumps(v, allow_nan=False) for k, v in meta.items()})
    onnx.checker.check_model(model)
    return model


def write(graph: Graph, meta: dict[str, Any], out: BinaryIO) -> None:
    """Serialise the ONNX model with the metadata into the binary stream ``out``."""
    out.write(build(graph, meta).SerializeToString())


def evaluate_graph(graph: Graph, meta: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """onnxruntime's outputs of the graph (serialised in memory, CPU kernels, default graph
    optimisations) at the rows of x, before anything is saved."""
    import onnxruntime as ort

    runtime = ort.InferenceSession(build(graph, meta).SerializeToString(), providers=["CPUExecutionProvider"])
    return runtime.run(["y"], {"x": np.ascontiguousarray(x, dtype=np.float64)})[0]


def read_metadata(path: str) -> dict[str, Any] | None:
    """The ``lipfit.*`` metadata of an ONNX file (parsed protobuf and JSON; nothing executed)."""
    model = onnx.load_model(path, load_external_data=False)
    props = {p.key[len("lipfit."):]: json.loads(p.value) for p in model.metadata_props if p.key.startswith("lipfit.")}
    return props or None
