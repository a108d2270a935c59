"""`simulate` against torchdiffeq on the same model: 500 trajectories x 10 s, rk4 at dt = 0.01.

The model is a 6x128 Sandwich LipNet (a brief P3 fit on the paper's data: the timing does not
depend on how well it fits).  lipfit's `simulate` (no integration error estimate, the true
field integrated beside it as the command does) against ``torchdiffeq.odeint(method="rk4",
step_size=0.01)`` on the network itself (float64, no autograd), both with 1,001 output times,
wall time as the median of five alternating runs.  torchdiffeq is not a lipfit dependency
(``pip install torchdiffeq`` beside it for the run); without it only lipfit's figure is printed.

    python benchmarks/bench_simulate_peer.py
"""

from __future__ import annotations

import time

import numpy as np
import torch
from _common import cpu_description, paper_data, set_threads, target

from lipfit.dynamics.simulate import simulate
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.systems.library import paper_field

try:
    import torchdiffeq
except ImportError:  # not a dependency
    torchdiffeq = None

#: alternating runs of each, the median reported
RUNS = 5


def main() -> None:
    set_threads()
    ds = paper_data()
    pred = load_predictor(fit(ds, "p3", options={"seed": 0, "steps": 50, "polish": 0}))
    x0 = paper_data(500, None, seed=1).x
    t_out = 0.01 * np.arange(1001)
    net = pred.net
    field = pred.field()  # what `simulate` integrates: predict's values, formed once

    def lipfit_run() -> np.ndarray:
        return simulate(field, paper_field, x0, ds.box, 10.0, 0.01, "rk4", error_estimate=False).model

    def peer_run() -> np.ndarray:
        with torch.no_grad():
            y = torchdiffeq.odeint(lambda t, x: net(x), torch.as_tensor(x0), torch.as_tensor(t_out),
                                   method="rk4", options={"step_size": 0.01})
        return y.numpy()

    runs = {"lipfit simulate": lipfit_run, **({"torchdiffeq odeint": peer_run} if torchdiffeq else {})}
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(RUNS):  # alternating, so both see the same machine load
        for name, run in runs.items():
            t = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t)
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"500 trajectories x 10 s, rk4 dt = 0.01, 6x128 LipNet, {cpu_description()}, {torch.get_num_threads()} threads")
    for name, m in med.items():
        print(f"  {name}: median {m:.1f} s (runs {', '.join(f'{v:.1f}' for v in times[name])})")
    if torchdiffeq is None:
        print("  torchdiffeq not installed: no comparison")
        return
    print(f"  torchdiffeq {torchdiffeq.__version__}; max |lipfit - torchdiffeq| over the grid: "
          f"{float(np.abs(lipfit_run() - peer_run()).max()):.2e}")
    target("simulate (rk4, 500 x 10 s, 6x128 LipNet) over torchdiffeq on the same model",
           med["lipfit simulate"] / med["torchdiffeq odeint"], 1.0, "x")


if __name__ == "__main__":
    main()
