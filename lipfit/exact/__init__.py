"""Exact geometry and proofs in floating point. Rounding bounds, kd-partitions, envelopes, branch
and bound, and model graphs with their proven evaluation error."""
