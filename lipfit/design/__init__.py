"""Experiment design: where to measure next, and sampling that stops at a certified target."""
