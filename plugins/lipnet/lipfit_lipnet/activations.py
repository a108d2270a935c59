"""Activations allowed in Lipschitz-bounded layers: monotone, slope in [0, 1] (a registry)."""

from __future__ import annotations

from torch import nn

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,   # slope <= 1/4
    "softplus": nn.Softplus,  # slope in (0, 1)
    "elu": nn.ELU,           # slope in (0, 1] with alpha = 1
    "leaky_relu": nn.LeakyReLU,
}


def make_activation(name: str) -> nn.Module:
    from lipfit.errors import unknown_choice

    if name not in ACTIVATIONS:
        raise unknown_choice("activation", name, ACTIVATIONS)
    return ACTIVATIONS[name]()
