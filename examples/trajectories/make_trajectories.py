"""Write lab.csv and held_out.csv for the trajectories example (run once; the files are committed).

The "experiment": lipfit's built-in damped pendulum (x1' = x2, x2' = -sin x1 - 0.5 x2), started
from random states with |x1| <= 1.8 and |x2| <= 1 (energy below the separatrix, so every path
stays in |x1| < 2.4, |x2| < 1.9) and "measured" at irregular times (gaps uniform in
[0.02, 0.06] s) for 10 s.  Each measured state carries sensor noise uniform in the Euclidean
ball of radius 0.002 - 1e-6, and the CSV keeps 6 decimals (a rounding of at most 5e-7 a
coordinate, so at most 7.1e-7 in norm): every ||measured - true state|| <= 0.002.
The true field's Lipschitz constant is at most 1.2808 everywhere (lipfit's proven constant).
"""

import csv
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

NOISE, T_FINAL = 0.002, 10.0
here = Path(__file__).resolve().parent
rng = np.random.default_rng(2026)


def field(_t, x):
    return [x[1], -np.sin(x[0]) - 0.5 * x[1]]


def run(n: int, first_id: int) -> list[list[str]]:
    rows = []
    for j in range(n):
        x0 = [rng.uniform(-1.8, 1.8), rng.uniform(-1.0, 1.0)]
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.06, 400))])
        t = t[t <= T_FINAL]
        x = solve_ivp(field, (0.0, t[-1]), x0, t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12).y.T
        direction = rng.normal(size=x.shape)
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = (NOISE - 1e-6) * np.sqrt(rng.random((x.shape[0], 1)))  # uniform in the disc
        x = x + direction * radius
        rows += [[str(first_id + j), f"{tk:.6f}", f"{a:.6f}", f"{b:.6f}"] for tk, (a, b) in zip(t, x)]
    return rows


for name, n, first in (("lab.csv", 12, 0), ("held_out.csv", 4, 100)):
    with open(here / name, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "time", "angle", "rate"])
        w.writerows(run(n, first))
print("wrote lab.csv (12 trajectories) and held_out.csv (4 trajectories)")
