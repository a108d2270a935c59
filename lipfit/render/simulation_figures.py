"""`simulate --plot`: the error over time, one trajectory and slices of both vector fields."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lipfit.dynamics.against import Comparison
from lipfit.dynamics.simulate import Simulation
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.record import ModelRecord
from lipfit.render import plots
from lipfit.systems.registry import evaluate
from lipfit.systems.system import System


def setup_label(rec: ModelRecord) -> str:
    """backend/method (layer) and what sets this fit apart from others of its method: the
    activation, a float32 Adam phase, weight decay, the input metric (so the figures of different
    setups of one method carry different titles)."""
    config = rec.config or {}
    net, settings = config.get("net") or {}, config.get("settings") or {}
    parts = [net.get("activation")] if net.get("activation") else []
    if settings.get("precision") == "float32":
        parts.append("float32 Adam")
    if config.get("weight_decay"):
        parts.append(f"wd {config['weight_decay']:g}")
    if not rec.dataset.metric.euclidean:
        parts.append(rec.dataset.metric.label)
    return (f"{rec.backend}/{rec.method}" + (f" ({rec.layer})" if rec.layer else "")
            + (f" [{', '.join(parts)}]" if parts else ""))


def simulation_figures(rec: ModelRecord, sim: Simulation, system: System, prefix: str) -> list[str]:
    """Write the PNG figures of a simulation (each atomically) to ``prefix``_*.png; returns
    their paths."""
    pred = load_predictor(rec)

    def g(x: np.ndarray) -> np.ndarray:
        return evaluate(system, x)

    label = setup_label(rec)
    base = Path(prefix)
    x0, e = sim.x0, sim.errors()
    files = [plots.error_over_time([(label + ", all", sim.t, e["mse"]), (label + ", inside D", sim.t, e["mse_inside"])],
                                   base.with_name(base.name + "_error.png"),
                                   f"simulation error over {x0.shape[0]} initial conditions")]
    files.append(plots.trajectory(sim.t, sim.model[:, 0], sim.truth[:, 0], rec.dataset.input_names,
                                  base.with_name(base.name + "_trajectory.png"),
                                  f"trajectory from x0 = {np.array2string(x0[0], precision=2)}"))
    box = rec.dataset.box
    a, b = 0, box.dim - 1
    others = [k for k in range(box.dim) if k not in (a, b)]
    for tag, pick in (("mid", lambda k: (box.lo[k] + box.hi[k]) / 2), ("high", lambda k: box.hi[k])):
        fixed = {k: float(pick(k)) for k in others}
        files.append(plots.field_slices(pred.predict, g, box.lo, box.hi, (a, b), fixed, box.names,
                                        rec.dataset.output_names, base.with_name(f"{base.name}_field_{tag}.png"),
                                        f"{label}: vector field"))
        if not others:
            break
    return files


def against_figure(cmp: Comparison, label: str, prefix: str) -> str:
    """``simulate --against --plot``: ``prefix``_against.png (:func:`lipfit.render.plots.measured_errors`)."""
    base = Path(prefix)
    return plots.measured_errors(cmp.t, cmp.errors(), cmp.bound, cmp.delta, bool(cmp.labels["certified"]),
                                 base.with_name(base.name + "_against.png"),
                                 f"{label}: {len(cmp.ids)} measured trajectories")
