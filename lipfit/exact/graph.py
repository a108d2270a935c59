"""A model as a plain graph: the form `lipfit export` writes to torch and ONNX.

A :class:`Graph` is a chain of operations on a batch ``h`` of shape (N, k), each with explicit
float64 arrays (a layer's parametrisation — Cayley maps, rescalings, the Sandwich multipliers —
already folded into dense weights).  The operations, a registry of names (:data:`OPERATIONS`):

``affine``      ``h W^T + b``  (``weight`` (k', k), ``bias`` (k',))
``activation``  elementwise ``name`` (relu, tanh, sigmoid, softplus, elu, leaky_relu)
``sandwich``    ``act(h W1^T + b) W2^T`` (``weight_in``, ``bias``, ``weight_out``,
                ``activation``; ``multiplier`` is the Sandwich layer's Psi, kept as the witness
                of its LMI certificate)
``sll``         ``h - 2 (t * act(h W^T + b)) W`` (``weight``, ``bias``, ``t``, ``activation``)
``envelope``    McShane/Whitney cone envelopes over stored data: per output k,
                ``u_k = min_i (U_ik + L_k ||h - x_i||)``, ``l_k = max_i (V_ik - L_k ||h - x_i||)``;
                ``kind`` mcshane (u), whitney (l) or midpoint ((u + l) / 2); arrays ``points``,
                ``upper``, ``lower``, ``constants``

The graph's certificate is recomputed from these arrays by the backend that made it
(``certify_graph``), never copied from the model file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipfit.errors import LipfitError

#: operation name -> the array fields it needs (its other fields are strings)
OPERATIONS: dict[str, tuple[str, ...]] = {
    "affine": ("weight", "bias"),
    "activation": (),
    "sandwich": ("weight_in", "bias", "weight_out", "multiplier"),
    "sll": ("weight", "bias", "t"),
    "envelope": ("points", "upper", "lower", "constants"),
}

ACTIVATIONS = ("relu", "tanh", "sigmoid", "softplus", "elu", "leaky_relu")
ENVELOPE_KINDS = ("mcshane", "whitney", "midpoint")


@dataclass(frozen=True)
class Op:
    kind: str
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Any:
        return self.arrays[key] if key in self.arrays else self.attrs[key]


@dataclass(frozen=True)
class Graph:
    """A chain of :class:`Op` from ``n_in`` inputs to ``n_out`` outputs; ``certify`` names how
    its backend proves its Lipschitz bound (e.g. ``layers`` or ``mlp``)."""

    n_in: int
    n_out: int
    ops: tuple[Op, ...]
    certify: str

    def __post_init__(self) -> None:
        width = self.n_in
        for k, op in enumerate(self.ops):
            if op.kind not in OPERATIONS:
                raise LipfitError(f"graph op {k}: unknown operation '{op.kind}'")
            missing = [a for a in OPERATIONS[op.kind] if a not in op.arrays]
            if missing:
                raise LipfitError(f"graph op {k} ({op.kind}): missing {', '.join(missing)}")
            if op.kind in ("activation", "sandwich", "sll") and op.attrs.get("activation", op.attrs.get("name")) \
                    not in ACTIVATIONS:
                raise LipfitError(f"graph op {k}: activation must be one of {', '.join(ACTIVATIONS)}")
            width = _out_width(op, width, k)
        if width != self.n_out:
            raise LipfitError(f"graph ends with width {width}, expected {self.n_out} outputs")


def _out_width(op: Op, width: int, k: int) -> int:
    shape = {"affine": "weight", "sandwich": "weight_in", "sll": "weight", "envelope": "points"}.get(op.kind)
    if shape is None:
        return width
    a = op.arrays[shape]
    if a.ndim != 2 or a.shape[1] != width:
        raise LipfitError(f"graph op {k} ({op.kind}): takes width {a.shape[-1]}, gets {width}")
    if op.kind == "affine":
        return int(a.shape[0])
    if op.kind == "sandwich":
        return int(op.arrays["weight_out"].shape[0])
    if op.kind == "sll":
        return width
    if op.attrs.get("kind") not in ENVELOPE_KINDS:
        raise LipfitError(f"graph op {k}: envelope kind must be one of {', '.join(ENVELOPE_KINDS)}")
    return int(op.arrays["upper"].shape[1])


def affine(weight: np.ndarray, bias: np.ndarray) -> Op:
    return Op("affine", {"weight": _f64(weight), "bias": _f64(bias)})


def activation(name: str) -> Op:
    return Op("activation", {}, {"name": name})


def _f64(a: Any) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))
