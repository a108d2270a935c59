"""Exact minimal-Lipschitz extensions for lipfit (backend ``extension``)."""

__version__ = "0.4.0"
