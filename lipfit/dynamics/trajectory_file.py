"""The ``lipfit.trajectories`` file: trajectories, error curves and domain exits."""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from lipfit.dynamics.simulate import Simulation
from lipfit.files.hdf5 import TRAJECTORIES, label_dimensions, put_array, tag, write_output, write_provenance


def write_trajectories(target: str | None, sim: Simulation, meta: dict[str, Any], prov: dict[str, Any],
                       state_names: tuple[str, ...] = ()) -> str:
    """Write a trajectories file; its arrays carry named dimensions (time, trajectory, state),
    so xarray opens it with ``engine="h5netcdf"``."""

    def build(f: h5py.File) -> None:
        tag(f, TRAJECTORIES)
        f.attrs["method"] = sim.method
        f.attrs["dt"] = np.nan if sim.dt is None else sim.dt
        f.attrs["n_trajectories"] = int(sim.x0.shape[0])
        f.attrs["left_domain"] = sim.left_domain
        for k, v in meta.items():
            f.attrs[k] = v
        put_array(f, "t", sim.t)
        put_array(f, "x0", sim.x0)
        put_array(f, "model", sim.model)
        put_array(f, "truth", sim.truth)
        put_array(f, "exit_time", sim.exit_time)
        put_array(f, "stopped_at", sim.stopped)
        e = sim.errors()
        g = f.create_group("error")
        for k, v in e.items():
            put_array(g, k, v)
        write_provenance(f, prov)
        n_traj, n_state = sim.x0.shape
        dims = {"t": ("time",), "x0": ("trajectory", "state"), "model": ("time", "trajectory", "state"),
                "truth": ("time", "trajectory", "state"), "exit_time": ("trajectory",),
                "stopped_at": ("trajectory",)}
        dims.update({f"error/{k}": ("time",) for k in e})
        label_dimensions(f, {"time": sim.t, "trajectory": np.arange(n_traj),
                             "state": list(state_names) or [f"x{k + 1}" for k in range(n_state)]},
                         dims)

    return write_output(target, build)
