"""Exact L_data: branch-and-bound against the all-pairs reference (3-D inputs)."""

import numpy as np
from _common import timer

from lipfit.data.lipdata import lipschitz_data, lipschitz_data_reference
from lipfit.systems.library import paper_field

rng = np.random.default_rng(0)
lo, hi = np.array([-2, -10, -2]), np.array([2, 10, 2])
for n in (10_000, 100_000):
    x = lo + rng.random((n, 3)) * (hi - lo)
    y = paper_field(x)
    with timer(f"L_data branch-and-bound, paper field, N={n:,}"):
        fast = lipschitz_data(x, y)
    print(f"  L_data = {fast.value:.12g} ({fast.method})")
    if n <= 20_000:
        with timer(f"L_data all-pairs reference, N={n:,}"):
            ref = lipschitz_data_reference(x, y)
        print(f"  equal to the reference: {fast.value == ref.value}")
x = rng.uniform(-1, 1, (30_000, 3))
y = x @ rng.normal(size=(3, 2))
with timer("L_data branch-and-bound, linear map (worst case), N=30,000"):
    fast = lipschitz_data(x, y)
with timer("L_data all-pairs reference, linear map, N=30,000"):
    ref = lipschitz_data_reference(x, y)
print(f"  equal to the reference: {fast.value == ref.value}")
