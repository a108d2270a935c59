"""Write measurements.csv and query.csv for the own-data example (run once; the files are committed).

The "experiment": a damped pendulum, theta'' = -(g/l) sin(theta) - c theta', with g/l = 9.81 and
c = 0.5, "measured" at 300 random states (theta, omega) in [-1.5, 1.5] x [-3, 3].  Each
measured acceleration carries sensor noise drawn uniformly from [-0.02, 0.02], so the noise
bound is 0.02.  The true field's Lipschitz constant on that box is at most
sqrt(9.81^2 + 0.5^2) = 9.823 (its gradient is (-9.81 cos(theta), -0.5)).
"""

import csv
from pathlib import Path

import numpy as np

G_OVER_L, DAMPING, NOISE = 9.81, 0.5, 0.02
here = Path(__file__).resolve().parent
rng = np.random.default_rng(2026)
theta = rng.uniform(-1.5, 1.5, 300)
omega = rng.uniform(-3.0, 3.0, 300)
accel = -G_OVER_L * np.sin(theta) - DAMPING * omega + rng.uniform(-NOISE, NOISE, 300)
with open(here / "measurements.csv", "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["theta", "omega", "accel"])
    w.writerows([f"{a:.6f}", f"{b:.6f}", f"{c:.6f}"] for a, b, c in zip(theta, omega, accel))
with open(here / "query.csv", "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["theta", "omega"])
    w.writerows([[f"{a:.3f}", f"{b:.3f}"] for a, b in [(0.0, 0.0), (0.5, -1.0), (-1.2, 2.5), (1.4, 2.9)]])
print("wrote measurements.csv (300 rows) and query.csv (4 rows)")
