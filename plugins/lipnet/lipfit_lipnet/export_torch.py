"""A :class:`~lipfit.exact.graph.Graph` as a plain float64 torch module, saved with ``torch.export``.

The file (``.pt2``) loads without lipfit: ``torch.export.load(path).module()`` is a module from
(N, n) float64 inputs (any N) to (N, m) outputs.  Its metadata (certificate, L_data, domain,
provenance) is the archive's extra file ``lipfit.json``, which :func:`lipfit.export.stage.read_metadata`
reads with ``zipfile`` alone (nothing is unpickled or executed).
"""

from __future__ import annotations

import json
from typing import Any, BinaryIO

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from lipfit.plugin import EXPORT_METADATA as METADATA
from lipfit.plugin import Graph


def continuous_softplus(x: torch.Tensor) -> torch.Tensor:
    """log(1 + e^x) as relu(x) + log1p(e^-|x|): one formula for every x, so the function it
    evaluates is exactly softplus (continuous, increasing, slope in (0, 1)).  torch's own
    ``F.softplus`` returns x itself above its ``threshold`` (20), a step down of log1p(e^-20)
    = 2.1e-9 there that no Lipschitz certificate covers."""
    return F.relu(x) + torch.log1p(torch.exp(-x.abs()))


_ACT = {
    "relu": F.relu,
    "tanh": torch.tanh,
    "sigmoid": torch.sigmoid,
    "softplus": continuous_softplus,
    "elu": F.elu,
    "leaky_relu": F.leaky_relu,
}


class GraphModule(nn.Module):
    """The graph's operations in order, each array a float64 buffer named ``op<k>_<field>``."""

    def __init__(self, graph: Graph):
        super().__init__()
        self.steps: list[tuple[str, int, str]] = []
        for k, op in enumerate(graph.ops):
            for name, arr in op.arrays.items():
                self.register_buffer(f"op{k}_{name}", torch.tensor(np.asarray(arr, dtype=np.float64)))
            self.steps.append((op.kind, k, op.attrs.get("activation", op.attrs.get("name", op.attrs.get("kind", "")))))

    def _b(self, k: int, name: str) -> torch.Tensor:
        return getattr(self, f"op{k}_{name}")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x
        for kind, k, what in self.steps:
            if kind == "affine":
                h = F.linear(h, self._b(k, "weight"), self._b(k, "bias"))
            elif kind == "activation":
                h = _ACT[what](h)
            elif kind == "sandwich":
                z = _ACT[what](F.linear(h, self._b(k, "weight_in"), self._b(k, "bias")))
                h = z @ self._b(k, "weight_out").T
            elif kind == "sll":
                w = self._b(k, "weight")
                h = h - 2 * (_ACT[what](h @ w.T + self._b(k, "bias")) * self._b(k, "t")) @ w
            else:  # envelope
                diff = h[:, None, :] - self._b(k, "points")[None, :, :]
                d = torch.sqrt((diff * diff).sum(dim=-1))[:, :, None]
                c = self._b(k, "constants")[None, None, :]
                u = (self._b(k, "upper")[None] + c * d).amin(dim=1)
                lo = (self._b(k, "lower")[None] - c * d).amax(dim=1)
                h = u if what == "mcshane" else lo if what == "whitney" else 0.5 * (u + lo)
        return h


def module(graph: Graph) -> GraphModule:
    return GraphModule(graph).double().eval()


def write(graph: Graph, meta: dict[str, Any], out: BinaryIO) -> None:
    """Export the module (dynamic batch size) and save it with the metadata into the binary
    stream ``out``."""
    mod = module(graph)
    example = torch.zeros(2, graph.n_in, dtype=torch.float64)
    batch = torch.export.Dim("batch", min=1)
    program = torch.export.export(mod, (example,), dynamic_shapes=({0: batch},))
    torch.export.save(program, out, extra_files={METADATA: json.dumps(meta, allow_nan=False)})


def evaluate_graph(graph: Graph, meta: dict[str, Any], x: np.ndarray) -> np.ndarray:
    """The module's outputs at the rows of x, before anything is saved."""
    with torch.no_grad():
        return module(graph)(torch.as_tensor(np.array(x, dtype=np.float64))).numpy()

