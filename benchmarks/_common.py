"""Shared helpers for the benchmark scripts: fixed threads, timing, the paper's data."""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from pathlib import Path

THREADS = int(os.environ.get("LIPFIT_BENCH_THREADS", "2"))
ROOT = Path(__file__).resolve().parents[1]


def cpu_description() -> str:
    from lipfit.files.provenance import cpu_description as describe

    return describe()


def set_threads() -> None:
    """Fix torch's thread count (LIPFIT_BENCH_THREADS, default 2) and print the machine."""
    try:
        import torch

        torch.set_num_threads(THREADS)
    except ImportError:
        pass
    print(f"machine: {cpu_description()}; torch threads: {THREADS}", flush=True)


def target(what: str, value: float, goal: float, unit: str = "", higher_is_better: bool = False) -> bool:
    """Print a target beside its measured figure, met or missed (``make bench`` collects these
    lines, prefixed ``TARGET``, into a summary at the end); returns whether it is met."""
    met = value >= goal if higher_is_better else value <= goal
    sign = ">=" if higher_is_better else "<="
    print(f"TARGET {'met' if met else 'MISSED'}: {what}: {value:.4g}{unit} (target {sign} {goal:g}{unit}; "
          f"{cpu_description()})", flush=True)
    return met


@contextmanager
def timer(label: str, store: dict | None = None):
    t0 = time.perf_counter()
    yield
    dt = time.perf_counter() - t0
    if store is not None:
        store[label] = dt
    print(f"{label}: {dt:.3f} s", flush=True)


def time_step(net, x, y, reps: int = 30) -> float:
    """Seconds per training step (forward, MSE backward, Adam) of ``net`` on ``(x, y)``, after
    five warm-up steps."""
    import torch

    opt = torch.optim.Adam(net.parameters(), 1e-3)

    def step():
        opt.zero_grad()
        ((net(x) - y) ** 2).mean().backward()
        opt.step()

    for _ in range(5):
        step()
    t0 = time.perf_counter()
    for _ in range(reps):
        step()
    return (time.perf_counter() - t0) / reps


def paper_data(n_uniform: int = 500, grid: int | None = 3, seed: int = 0):
    from pathlib import Path

    from lipfit.data.sampling import plan_sample, sample
    from lipfit.domain import load_domain

    spec = load_domain(Path(__file__).resolve().parents[1] / "examples" / "box.yaml")
    return sample(plan_sample(spec, None, False, grid, n_uniform, "uniform", None, seed))
