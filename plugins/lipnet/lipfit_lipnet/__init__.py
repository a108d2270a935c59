"""Lipschitz-bounded networks for lipfit (backends ``lipnet`` and ``mlp``)."""

__version__ = "0.4.0"
