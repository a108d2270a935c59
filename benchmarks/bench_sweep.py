"""lipfit sweep: 8 short LipNet fits on a LocalCluster of 2 workers against the same 8 tasks run one
after another in this process (one torch thread each way), in one run; the sweep runs twice under
lipfit's cluster settings (`lipfit.runtime.cluster.LOCAL_CLUSTER_CONFIG`) and twice under Dask's
defaults, alternately.

    python benchmarks/bench_sweep.py
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402
from _common import cpu_description  # noqa: E402

from lipfit.runtime import cluster  # noqa: E402
from lipfit.sweep.run import _data_paths, _make_datasets, _payload, execute_task, run_sweep  # noqa: E402
from lipfit.sweep.spec import load_spec  # noqa: E402

BOX = Path(__file__).resolve().parents[1] / "examples" / "box.yaml"
SPEC = f"""
datasets:
  paper: {{sample: {{domain: {BOX}, grid: 3, n: 200, seed: 0}}}}
grid:
  method: p1
  layer: sandwich
  width: 32
  depth: 2
  steps: 600
  seed: [0, 1, 2, 3, 4, 5, 6, 7]
"""


def main() -> None:
    torch.set_num_threads(1)
    print(f"machine: {cpu_description()}; one torch thread per fit", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.yaml"
        spec.write_text(SPEC)
        plan = load_spec(str(spec))
        serial = Path(tmp) / "serial"
        for sub in ("data", "models", "records"):
            (serial / sub).mkdir(parents=True)
        _make_datasets(plan, serial)
        t0 = time.perf_counter()
        for task in plan.tasks:
            execute_task(_payload(plan, task, serial, _data_paths(plan, serial)))
        t_serial = time.perf_counter() - t0
        print(f"8 fits one after another: {t_serial:.1f} s", flush=True)
        lean = dict(cluster.LOCAL_CLUSTER_CONFIG)
        times: dict[str, list[float]] = {"Dask's defaults": [], "lipfit's settings": []}
        for i, (how, config) in enumerate([("Dask's defaults", {}), ("lipfit's settings", lean)] * 2):
            cluster.LOCAL_CLUSTER_CONFIG = config
            t0, c0 = time.perf_counter(), time.process_time()
            records = run_sweep(plan, str(Path(tmp) / f"sweep{i}"), workers=2)
            times[how].append(time.perf_counter() - t0)
            busy = (time.process_time() - c0) / times[how][-1]
            assert all(r["status"] == "done" for r in records)
            print(f"8 fits by lipfit sweep on 2 workers, {how} (LocalCluster start included): "
                  f"{times[how][-1]:.1f} s; the client and scheduler's process used {busy:.0%} of a core", flush=True)
        for how, ts in times.items():
            print(f"speed-up, {how}: {t_serial / min(ts):.2f}x (best of {len(ts)})", flush=True)


if __name__ == "__main__":
    main()
