"""The LipNet y = sqrt(eta) f_K(... f_1(sqrt(eta) x)) + b and the plain MLP baseline.

With 1-Lipschitz layers f_k, Lip(LipNet) <= eta.  Inputs are centred at the domain's centre and
outputs at the training mean; shifts change no Lipschitz constant.  :func:`certify_lipnet`
returns eta times each layer's verified factor (each >= the layer's true constant as computed
in float64), so the certificate holds in the arithmetic actually used.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from torch import nn

from .activations import make_activation
from .layers import LAYERS, SLLBlock


#: activations whose in-place form gives the same values (exact: a max with 0), for
#: :meth:`LipNet.frozen`, where no intermediate is reused
_IN_PLACE: dict[type, Callable[[torch.Tensor], torch.Tensor]] = {nn.ReLU: torch.relu_}


def _without_grad(fn: Callable[[torch.Tensor], torch.Tensor]) -> Callable[[torch.Tensor], torch.Tensor]:
    def run(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return fn(x)
    return run


@dataclass(frozen=True)
class NetConfig:
    n_in: int
    n_out: int
    layer: str = "sandwich"
    width: int = 128
    depth: int = 6
    activation: str = "relu"
    learn_eta: bool = True

    def to_dict(self) -> dict:
        return asdict(self)


class LipNet(nn.Module):
    def __init__(self, cfg: NetConfig, eta: float, x_shift, y_shift):
        super().__init__()
        self.cfg = cfg
        cls = LAYERS[cfg.layer]
        w = cfg.width
        if cfg.layer == "sll":
            if w < max(cfg.n_in, cfg.n_out):
                raise ValueError(f"sll needs width >= max(inputs, outputs) = {max(cfg.n_in, cfg.n_out)}")
            self.hidden = nn.ModuleList(SLLBlock(w, w, cfg.activation) for _ in range(cfg.depth))
            self.out = None
        else:
            dims = [cfg.n_in] + [w] * cfg.depth
            self.hidden = nn.ModuleList(cls(a, b, cfg.activation) for a, b in zip(dims[:-1], dims[1:]))
            self.out = cls(w, cfg.n_out, cfg.activation, last=True)
        log_eta = torch.tensor(math.log(eta), dtype=torch.float64)
        if cfg.learn_eta:
            self.log_eta = nn.Parameter(log_eta)
        else:
            self.register_buffer("log_eta", log_eta)
        self.out_bias = nn.Parameter(torch.zeros(cfg.n_out))
        self.register_buffer("x_shift", torch.as_tensor(x_shift, dtype=torch.float64))
        self.register_buffer("y_shift", torch.as_tensor(y_shift, dtype=torch.float64))

    @property
    def eta(self) -> torch.Tensor:
        return torch.exp(self.log_eta)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = torch.exp(0.5 * self.log_eta)
        h = s * (x - self.x_shift)
        if self.out is None:  # SLL: zero-pad to the width, keep the first outputs
            h = torch.nn.functional.pad(h, (0, self.cfg.width - self.cfg.n_in))
        if self.cfg.layer == "sandwich":
            # adjacent layers' matrices multiplied once (half the large products): the same map
            # as the layers one by one to rounding; the certificate is about the layers' weights
            # in exact arithmetic, which neither float64 evaluation is exactly (docs/algorithms.md)
            h = self._sandwich_chain(h)
        else:
            for layer in self.hidden:
                h = layer(h)
            h = h[:, : self.cfg.n_out] if self.out is None else self.out(h)
        return s * h + self.out_bias + self.y_shift

    def data_dependent_biases(self, x: torch.Tensor, generator: torch.Generator) -> None:
        """Place every hidden unit's kink at a training point: layer by layer, unit j's bias
        becomes minus its pre-activation at a training input drawn at random (``generator``),
        with the layers below already set.  Biases enter no certificate, so every Lipschitz
        bound is unchanged.  With zero biases every kink of the first layer passes through the
        domain's centre, and first-order steps take thousands of iterations to spread them over
        a domain of radius ~10 (docs/algorithms.md has the measured effect)."""
        with torch.no_grad():
            h = torch.exp(0.5 * self.log_eta) * (x - self.x_shift)
            if self.out is None:
                h = torch.nn.functional.pad(h, (0, self.cfg.width - self.cfg.n_in))
            for layer in self.hidden:
                z = layer.preactivation(h)
                pick = torch.randint(0, z.shape[0], (z.shape[1],), generator=generator).to(z.device)
                layer.bias.copy_(-z[pick, torch.arange(z.shape[1], device=z.device)])
                h = layer(h)

    def _sandwich_chain(self, h: torch.Tensor) -> torch.Tensor:
        """The same map as applying the Sandwich layers one by one, with each layer's output
        matrix multiplied into the next layer's input matrix (128 x 128 products instead of
        N-row ones): about half the large matrix products per step."""
        mats = self._chain_matrices()
        z = torch.addmm(self.hidden[0].bias, h, mats[0])  # fused product and bias
        for k in range(1, len(self.hidden)):
            z = torch.addmm(self.hidden[k].bias, self.hidden[k - 1].act(z), mats[k])
        return torch.addmm(self.out.bias, self.hidden[-1].act(z), mats[-1])

    def inference(self, x: torch.Tensor) -> torch.Tensor:
        """``forward(x)`` for evaluation (eval mode, no grad): the same operations in the same
        order, so the same numbers bit for bit, with a Sandwich network run as a flat list of
        its chain's cached matrices and biases, in place where an intermediate is not reused.
        That skips the module dispatch of every layer (~0.1 ms of a 4 ms 500-point forward of a
        6x128 network).  Any other layer, training mode or grad: ``forward`` itself."""
        if self.cfg.layer != "sandwich" or self.training or torch.is_grad_enabled():
            return self(x)
        mats = self._chain_matrices()
        biases, activations = self._chain_parts()
        s = torch.exp(0.5 * self.log_eta)
        h = s * (x - self.x_shift)
        z = torch.addmm(biases[0], h, mats[0])
        for bias, act, mat in zip(biases[1:], activations, mats[1:]):
            z = torch.addmm(bias, act(z), mat)
        return z.mul_(s).add_(self.out_bias).add_(self.y_shift)

    def frozen(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """:meth:`inference` with everything that does not depend on x formed once: the same
        operations in the same order, so the same numbers bit for bit, for repeated evaluation
        of an unchanged network (an ODE solver's field).  The callable must not outlive a change
        of the weights (it keeps the matrices of the moment)."""
        if self.cfg.layer != "sandwich" or self.training:
            return _without_grad(self.inference)
        with torch.no_grad():
            mats = self._chain_matrices()
            biases, activations = self._chain_parts()
            s = torch.exp(0.5 * self.log_eta)
        acts = [_IN_PLACE.get(type(a), a) for a in activations]
        first, rest = (biases[0], mats[0]), list(zip(biases[1:], acts, mats[1:]))
        shift, out_bias, y_shift = self.x_shift, self.out_bias.detach(), self.y_shift

        def run(x: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                z = torch.addmm(first[0], s * (x - shift), first[1])
                for bias, act, mat in rest:
                    z = torch.addmm(bias, act(z), mat)
                return z.mul_(s).add_(out_bias).add_(y_shift)
        return run

    def _chain_parts(self) -> tuple[list[torch.Tensor], list[nn.Module]]:
        """The chain's biases (the hidden layers', then the output layer's) and the hidden
        layers' activations, listed once (the modules are fixed once the network is built)."""
        if getattr(self, "_parts_once", None) is None:
            self._parts_once = ([layer.bias for layer in self.hidden] + [self.out.bias],
                                [layer.act for layer in self.hidden])
        return self._parts_once

    def _parameter_list(self) -> list[torch.Tensor]:
        """The parameters (a module's parameters are fixed once it is built; their data may
        change, which the cache key sees)."""
        if getattr(self, "_parameters_once", None) is None:
            self._parameters_once = list(self.parameters())
        return self._parameters_once

    def _chain_matrices(self) -> list[torch.Tensor]:
        """[W1_1, W2_1 W1_2, ..., W2_K B_out]; cached in eval mode without grad (keyed on the
        parameters' versions, so optimiser steps and loads invalidate it)."""
        use_cache = not (self.training or torch.is_grad_enabled())
        # the key is formed only when caching: functorch's transforms (the Gauss-Newton finish)
        # pass tensors without storage, whose data_ptr() raises
        # (over a list of the parameters made once: walking the module tree on every call costs
        # ~0.3 ms, a tenth of a 500-point forward of a 6x128 network)
        key = tuple((p._version, p.data_ptr(), p.dtype) for p in self._parameter_list()) if use_cache else None
        if use_cache and getattr(self, "_chain_cache", None) is not None and self._chain_cache[0] == key:
            return self._chain_cache[1]
        weights = [layer.weights() for layer in self.hidden]
        (w_out,) = self.out.weights()
        mats = [weights[0][0]] + [weights[k - 1][1] @ weights[k][0] for k in range(1, len(weights))]
        mats.append(weights[-1][1] @ w_out)
        self._chain_cache = (key, [m.detach() for m in mats]) if use_cache else None
        return mats


class MLPNet(nn.Module):
    """x -> W_{K+1} phi(... phi(W_1 x + b_1)) + b_{K+1}: no Lipschitz constraint."""

    def __init__(self, cfg: NetConfig, x_shift, y_shift):
        super().__init__()
        self.cfg = cfg
        dims = [cfg.n_in] + [cfg.width] * cfg.depth
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.act = make_activation(cfg.activation)
        self.out = nn.Linear(cfg.width, cfg.n_out)
        self.register_buffer("x_shift", torch.as_tensor(x_shift, dtype=torch.float64))
        self.register_buffer("y_shift", torch.as_tensor(y_shift, dtype=torch.float64))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = x - self.x_shift
        for lin in self.hidden:
            h = self.act(lin(h))
        return self.out(h) + self.y_shift

    def inference(self, x: torch.Tensor) -> torch.Tensor:
        """``forward(x)`` (the evaluation path :class:`LipNet` has; nothing to skip here)."""
        return self(x)

    def frozen(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """:meth:`inference` without grad (nothing to form once here)."""
        return _without_grad(self.inference)

    def weights(self) -> list[torch.Tensor]:
        """W_1 ... W_{K+1} (for the certification methods of plain networks)."""
        return [lin.weight.detach() for lin in self.hidden] + [self.out.weight.detach()]


def certify_lipnet(net: LipNet) -> tuple[float, list[float]]:
    """A proven global Lipschitz bound: eta times the layers' verified factors."""
    factors = [layer.certified_factor() for layer in net.hidden]
    if net.out is not None:
        factors.append(net.out.certified_factor())
    bound = float(torch.exp(net.log_eta.detach().double()))
    for f in factors:
        bound *= f
    return bound * (1 + 1e-12), factors
