"""Exact extension evaluation speed: McShane queries/s, Kirszbraun ms/query (3-D -> 3-D)."""

import time

import numpy as np

from _common import target

from lipfit.data.lipdata import lipschitz_data
from lipfit.exact.cones import ConeEnvelope
from lipfit.systems.library import paper_field
from lipfit_extension.kirszbraun import Kirszbraun

rng = np.random.default_rng(0)
lo, hi = np.array([-2, -10, -2]), np.array([2, 10, 2])
x = lo + rng.random((10_000, 3)) * (hi - lo)
y = paper_field(x)[:, 1]
L = lipschitz_data(x, y[:, None]).value
env = ConeEnvelope(x, y, L)
q = lo + rng.random((100_000, 3)) * (hi - lo)
t = time.perf_counter()
env.upper(q)
dt = time.perf_counter() - t
print(f"McShane, N=10,000 data, 100,000 queries, 3-D: {1e5 / dt:,.0f} queries/s ({dt:.2f} s)")
target("McShane, N = 10,000, 3-D", 1e5 / dt, 100_000, " queries/s", higher_is_better=True)

for (n, n_q), goal in zip(((527, 2000), (100_000, 200)), (0.3, 5.0)):
    x = lo + rng.random((n, 3)) * (hi - lo)
    yv = paper_field(x)
    L = lipschitz_data(x, yv).value
    t = time.perf_counter()
    k = Kirszbraun(x, yv, L)
    setup = time.perf_counter() - t
    q = lo + rng.random((n_q, 3)) * (hi - lo)
    t = time.perf_counter()
    k(q)
    dt = time.perf_counter() - t
    print(f"Kirszbraun, N={n:,} (3-D -> 3-D): {1e3 * dt / n_q:.2f} ms/query over {n_q} queries "
          f"(setup {setup:.2f} s)")
    target(f"Kirszbraun, N = {n:,}, 3-D -> 3-D", 1e3 * dt / n_q, goal, " ms/query")
