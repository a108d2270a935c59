"""The `simulate` command as a function: files in, trajectories file out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lipfit.data.dataset import read_dataset
from lipfit.dynamics.simulate import Simulation, simulate_model
from lipfit.dynamics.trajectory_file import write_trajectories
from lipfit.files.provenance import make_provenance
from lipfit.fitting.record import ModelRecord, read_model
from lipfit.systems.system import System


@dataclass(frozen=True)
class SimulationRun:
    record: ModelRecord
    simulation: Simulation
    system: System
    summary: dict[str, Any]
    """:meth:`Simulation.summary`: what ``simulate --json`` prints."""


def simulate_files(model: str | None, generator: str | None = None, initial: str | None = None,
                   n: int | None = None, seed: int = 0, t_final: float = 10.0, dt: float = 0.01,
                   method: str = "rk4", rtol: float = 1e-6, atol: float = 1e-8, stop_at_boundary: bool = False,
                   error_estimate: bool = True, output: str | None = None, write: bool = True) -> SimulationRun:
    """Read the model file (None: stdin) and the optional ``initial`` dataset file (its inputs
    are the initial conditions), simulate (:func:`~lipfit.dynamics.simulate.simulate_model`) and,
    if ``write``, write the trajectories file to ``output`` (None: stdout) with its provenance."""
    rec, digest = read_model(model)
    inputs = {model or "-": digest}
    init = None
    if initial:
        test_ds, inputs[initial] = read_dataset(initial)
        init = test_ds.x
    sim, system = simulate_model(rec, generator, init, n, seed, t_final, dt, method, rtol, atol, stop_at_boundary,
                                 error_estimate)
    if write:
        prov = make_provenance("simulate", {"generator": system.name, "n": int(sim.x0.shape[0]), "t_final": t_final,
                                            "dt": dt, "method": method, "rtol": rtol, "atol": atol,
                                            "stop_at_boundary": stop_at_boundary, "error_estimate": error_estimate},
                               seed, inputs)
        write_trajectories(output, sim, {"generator": system.name, "model_backend": rec.backend,
                                         "model_method": rec.method}, prov, rec.dataset.input_names)
    return SimulationRun(rec, sim, system, sim.summary())
