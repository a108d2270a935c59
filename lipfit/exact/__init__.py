"""Exact geometry and proofs in floating point. Rounding bounds, kd-partitions, envelopes, branch
and bound, and model graphs with their proven evaluation error.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

__all__: list[str] = []
