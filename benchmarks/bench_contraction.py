"""The verified contraction metric of each built-in system with an affine Jacobian (what every
`lipfit bound` on such a system computes once): SLSQP with the constraints' exact eigenvalue
gradients against the same search with finite-difference gradients, in one run.

    python benchmarks/bench_contraction.py
"""

from __future__ import annotations

import time
from unittest import mock

from _common import cpu_description

from lipfit.bounds import contraction
from lipfit.bounds.contraction import contraction_metric
from lipfit.systems.registry import registered_systems

exact = contraction._eigen_constraint


def _without_gradients(*args, **kwargs):
    con = exact(*args, **kwargs)
    del con["jac"]  # SLSQP then differentiates the eigenvalue constraints by finite differences
    return con


def main() -> None:
    print(f"machine: {cpu_description()} (scipy, one thread)", flush=True)
    print("| system | gradients | time | rate | kappa | gain |\n|---|---|---|---|---|---|")
    for name, system in registered_systems().items():
        if not system.affine_jacobian or system.jacobian is None:
            continue
        for how, patch in [("exact", exact), ("finite differences", _without_gradients)]:
            with mock.patch.object(contraction, "_eigen_constraint", patch):
                t0 = time.perf_counter()
                c = contraction_metric(system.jacobian, system.domain)
                dt = time.perf_counter() - t0
            row = "none verified | | " if c is None else f"{c.rate:.6g} | {c.kappa:.6g} | {c.gain:.6g}"
            print(f"| {name} | {how} | {dt:.2f} s | {row} |", flush=True)


if __name__ == "__main__":
    main()
