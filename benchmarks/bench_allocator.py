"""The paper-like MLP fit (examples/presets/mlp-paper.yaml, ReLU) for a few thousand Adam steps,
with and without lipfit_lipnet.allocator.retain_freed_memory, run as `lipfit fit` runs it (main
thread, glibc's defaults) and as a worker of `lipfit sweep` runs it (a task thread of a process
started by Dask's nanny with MALLOC_TRIM_THRESHOLD_=65536, Dask's default, which turns off
glibc's adaptive mmap threshold): wall time, minor page faults and kernel time.  Each variant
runs in its own process with one torch thread; run it alone.

Usage: python bench_allocator.py [--steps 1500]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from _common import cpu_description

PRESET = Path(__file__).resolve().parents[1] / "examples/presets/mlp-paper.yaml"
CHILD = """
import json, resource, sys, threading, time
sys.path.insert(0, {here!r})
from _common import paper_data
import torch
import lipfit_lipnet.allocator as allocator
import lipfit
torch.set_num_threads(1)
if not {retain}:
    allocator._applied = False  # as if glibc were absent: mallopt is never called
ds = paper_data()
def work():
    t = time.perf_counter()
    lipfit.fit(ds, method="mse", config={preset!r}, activation="relu", inner={steps}, seed=0)
    use = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({{"wall_s": time.perf_counter() - t, "minflt": use.ru_minflt, "sys_s": use.ru_stime}}))
if {thread}:
    th = threading.Thread(target=work); th.start(); th.join()
else:
    work()
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1500)
    args = ap.parse_args()
    print(f"CPU: {cpu_description()}; {args.steps} Adam steps of the 6x128 ReLU MLP (float32, 527 points)")
    print("| run in | freed memory | wall | minor page faults | kernel time |\n|---|---|---|---|---|")
    for thread in (False, True):
        for retain in (False, True):
            code = CHILD.format(here=str(Path(__file__).parent), retain=retain, preset=str(PRESET),
                                steps=args.steps, thread=thread)
            env = {**os.environ, "OMP_NUM_THREADS": "1", **({"MALLOC_TRIM_THRESHOLD_": "65536"} if thread else {})}
            out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                 env=env).stdout
            r = json.loads(out.strip().splitlines()[-1])
            print(f"| {'a sweep worker (task thread, Dask env)' if thread else 'lipfit fit (main thread)'} | "
                  f"{'kept (retain_freed_memory)' if retain else 'glibc default'} | {r['wall_s']:.1f} s | "
                  f"{r['minflt']:,} | {r['sys_s']:.1f} s |", flush=True)


if __name__ == "__main__":
    main()
