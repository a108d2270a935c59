"""Activations allowed in Lipschitz-bounded layers: monotone, slope in [0, 1] (a registry)."""

from __future__ import annotations

import torch
from torch import nn

from lipfit_lipnet.export_torch import continuous_softplus


class Softplus(nn.Module):
    """softplus without torch's switch to the identity above 20 (see
    :func:`lipfit_lipnet.export_torch.continuous_softplus`): the same formula in training, predict and
    both exports, so the certificate's slope-in-[0, 1] assumption holds for what is evaluated."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return continuous_softplus(x)


ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,   # slope <= 1/4
    "softplus": Softplus,     # slope in (0, 1)
    "elu": nn.ELU,           # slope in (0, 1] with alpha = 1
    "leaky_relu": nn.LeakyReLU,
}


def make_activation(name: str) -> nn.Module:
    from lipfit.plugin import unknown_choice

    if name not in ACTIVATIONS:
        raise unknown_choice("activation", name, ACTIVATIONS)
    return ACTIVATIONS[name]()
