"""certify of the 6x128 LipNet (10,000 test points) and MLP (with LipSDP); simulation of 500
trajectories over 10 s (rk4 dt=0.01 and dopri5), without and with the integration error estimate
(model evaluations counted, wall time as the median of alternating runs).  Networks are briefly
trained P3/MSE fits:
the timings do not depend on how well they fit."""

import time

from _common import paper_data, set_threads, target

from lipfit.certify.stage import certify_record
from lipfit.dynamics.simulate import simulate
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.systems.library import paper_field

set_threads()
ds = paper_data()
test = paper_data(10_000, None, seed=1)
lipnet = fit(ds, "p3", options={"seed": 0, "steps": 300, "polish": 0})
mlp = fit(ds, "mse", options={"seed": 0, "steps": 300, "polish": 0})
for name, rec in (("LipNet 6x128 (sandwich)", lipnet), ("MLP 6x128 incl. LipSDP", mlp)):
    t = time.perf_counter()
    row = certify_record(rec, test)
    seconds = time.perf_counter() - t
    target(f"certify {name}, 10,000 test points", seconds, 10.0 if rec.method == "p3" else 60.0, " s")
    print(f"certify {name}, 10,000 test points: {seconds:.1f} s "
          f"(empirical {row['lipschitz']['empirical_lower']:.4f}, certified {row['lipschitz']['certified_upper']})")
    for b in row["certified_bounds"]:
        print(f"    {b['method']}: {b['value']:.4f}")
pred = load_predictor(lipnet)
x0 = test.x[:500]


def counted(f):
    """The field, counting the points it is evaluated at."""
    def g(p):
        g.points += p.shape[0]
        return f(p)
    g.points = 0
    return g


for method in ("rk4", "dopri5"):
    times: dict[bool, list[float]] = {False: [], True: []}
    for rep in range(3):  # alternating, so both see the same machine load
        for estimate in (False, True):
            field = counted(pred.predict)
            t = time.perf_counter()
            sim = simulate(field, paper_field, x0, ds.box, 10.0, 0.01, method, error_estimate=estimate)
            times[estimate].append(time.perf_counter() - t)
            if rep == 0:
                label = "with the error estimate" if estimate else "without the error estimate"
                print(f"simulate 500 trajectories x 10 s, LipNet 6x128, {method}, {label}: {times[estimate][0]:.1f} s, "
                      f"{field.points:,} model evaluations in all (estimate {sim.integration.get('error_estimate')})")
    med = {k: sorted(v)[1] for k, v in times.items()}
    if method == "rk4":
        target("simulate 500 trajectories x 10 s, LipNet 6x128, rk4 dt = 0.01 (median)", med[False], 10.0, " s")
        target("... with the error estimate, over without", med[True] / med[False], 1.5, "x")
    print(f"  {method}: median of 3 alternating runs {med[False]:.1f} s without, {med[True]:.1f} s with the "
          f"estimate: {med[True] / med[False]:.2f}x")
