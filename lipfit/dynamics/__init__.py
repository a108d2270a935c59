"""Dynamics: integrators, the simulation of a learned and a true vector field, and trajectory files."""
