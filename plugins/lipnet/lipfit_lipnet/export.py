"""LipNets and MLPs as plain graphs (:mod:`lipfit.exact.graph`), and their certificates recomputed from
the graph's own arrays.

A LipNet becomes ``affine(sqrt(eta) I, -sqrt(eta) x_shift)`` (zero-padded to the width for SLL),
its layers with explicit weights (dense: ``affine`` + ``activation``; Sandwich: ``sandwich``
with its Psi as the LMI witness; SLL: ``sll``), then ``affine(sqrt(eta) I, out_bias + y_shift)``
(keeping the first outputs for SLL).  The graph's certificate is the product of each operation's
proven factor, computed by the same functions as the layers' own certificates, so it equals the
model's to rounding.  An MLP becomes its affine layers and activations (the shifts folded into
the biases); its certificate is the best of the plain-network bounds on the same weights.
"""

from __future__ import annotations

import numpy as np
import torch

from lipfit.plugin import Graph, Op, activation, affine, gamma, spectral_norm_upper

from .layers import SandwichLayer, SLLBlock, sandwich_lmi_factor, sll_factor
from .network import LipNet, MLPNet


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().double().cpu().numpy()


def lipnet_graph(net: LipNet) -> Graph:
    cfg = net.cfg
    with torch.no_grad():
        s = float(torch.exp(0.5 * net.log_eta.detach().double()))
        x_shift, y_shift = _np(net.x_shift), _np(net.y_shift)
        width_in = cfg.width if net.out is None else cfg.n_in
        w_in = np.zeros((width_in, cfg.n_in))
        w_in[: cfg.n_in, : cfg.n_in] = s * np.eye(cfg.n_in)
        b_in = np.zeros(width_in)
        b_in[: cfg.n_in] = -s * x_shift
        ops = [affine(w_in, b_in)]
        for layer in net.hidden:
            ops += _layer_ops(layer, cfg.activation)
        if net.out is not None:
            ops += _layer_ops(net.out, cfg.activation)
        width_out = cfg.width if net.out is None else cfg.n_out
        w_out = np.zeros((cfg.n_out, width_out))
        w_out[:, : cfg.n_out] = s * np.eye(cfg.n_out)
        ops.append(affine(w_out, _np(net.out_bias) + y_shift))
    return Graph(cfg.n_in, cfg.n_out, tuple(ops), "layers")


def _layer_ops(layer, act: str) -> list[Op]:
    w = [_np(t) for t in layer.weights()]
    bias = _np(layer.bias)
    if isinstance(layer, SLLBlock):
        return [Op("sll", {"weight": w[0], "bias": bias, "t": w[1]}, {"activation": act})]
    if isinstance(layer, SandwichLayer):
        if layer.last:
            return [affine(w[0].T, bias)]
        psi = _np(torch.exp(layer.d.detach().double().clamp(-20, 20)))
        return [Op("sandwich", {"weight_in": np.ascontiguousarray(w[0].T), "bias": bias,
                                "weight_out": np.ascontiguousarray(w[1].T), "multiplier": psi},
                   {"activation": act})]
    ops = [affine(w[0], bias)]
    return ops if layer.act is None else ops + [activation(act)]


def mlp_graph(net: MLPNet) -> Graph:
    cfg = net.cfg
    with torch.no_grad():
        lins = list(net.hidden) + [net.out]
        ops: list[Op] = []
        for k, lin in enumerate(lins):
            w, b = _np(lin.weight), _np(lin.bias)
            if k == 0:
                b = b - w @ _np(net.x_shift)
            if k == len(lins) - 1:
                ops.append(affine(w, b + _np(net.y_shift)))
            else:
                ops += [affine(w, b), activation(cfg.activation)]
    return Graph(cfg.n_in, cfg.n_out, tuple(ops), "mlp")


def shift_charges(net, graph: Graph) -> dict[int, float]:
    """Absolute errors that the torch forward adds beyond the graph's own evaluation, by op index:
    the output shift (``out_bias + y_shift`` added one after the other, where the graph stores
    their rounded sum: gamma_4 (||out_bias|| + ||y_shift||)) and, for an MLP, the input shift
    (``W (x - x_shift) + b``, where the graph stores ``b - W x_shift``: gamma_{n+4} times
    2 (||W||_F ||x_shift|| + ||b||)).  A LipNet's input scaling s (x - x_shift) is within the
    graph's own charge for ``affine(s I, -s x_shift)``."""
    with torch.no_grad():
        last = len(graph.ops) - 1
        y_shift = float(np.linalg.norm(_np(net.y_shift)))
        if isinstance(net, MLPNet):
            w0, b0, xs = _np(net.hidden[0].weight), _np(net.hidden[0].bias), _np(net.x_shift)
            first = gamma(w0.shape[1] + 4) * 2 * (np.linalg.norm(w0) * np.linalg.norm(xs) + np.linalg.norm(b0))
            return {0: float(first), last: gamma(4) * (float(np.linalg.norm(_np(net.out.bias))) + y_shift)}
        return {last: gamma(4) * (float(np.linalg.norm(_np(net.out_bias))) + y_shift)}


def certify_graph(graph: Graph) -> dict | None:
    """A proven global Lipschitz bound of the graph's function, from its arrays alone."""
    if graph.certify == "mlp":
        from .mlp_bounds import mlp_certificates

        weights = [torch.tensor(op["weight"]) for op in graph.ops if op.kind == "affine"]
        return min(mlp_certificates(weights), key=lambda b: b["value"], default=None)
    bound = 1.0
    for op in graph.ops:
        bound *= _factor(op)
    return {"value": bound * (1 + 1e-12), "method": "product of the operations' proven factors "
                                                    "(LipNet layers recomputed from the exported weights)"}


def _factor(op: Op) -> float:
    if op.kind == "affine":
        return spectral_norm_upper(op["weight"])
    if op.kind == "activation":
        return 1.0  # every registered activation is monotone with slope in [0, 1]
    if op.kind == "sandwich":
        return sandwich_lmi_factor(torch.tensor(op["weight_in"]), torch.tensor(op["weight_out"]),
                                   torch.tensor(op["multiplier"]))
    if op.kind == "sll":
        return sll_factor(op["weight"], op["t"])
    raise ValueError(f"no certificate for operation '{op.kind}'")
