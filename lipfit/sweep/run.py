"""`lipfit sweep`: a grid of fits (:mod:`lipfit.sweep.spec`) run as Dask tasks.

Each task fits one model and certifies it (and bounds and simulates it, if the spec asks), in a
Dask worker; it writes ``models/<task>.h5`` and then ``records/<task>.json`` in the output
directory, each atomically.  A task whose record says ``done`` and whose model exists is skipped,
so a sweep killed and run again finishes only what is missing; a task that fails records its
one-line error and the others go on (failed tasks run again next time); a worker that dies
mid-task has its task rescheduled by the scheduler.  Without a scheduler address a LocalCluster
runs on this machine: one worker process per core, one thread each (Dask also sets
``OMP_NUM_THREADS=1`` in the workers, so torch uses one thread).

Layout of the output directory: ``sweep.yaml`` (the spec as run), ``data/<name>.h5`` (datasets
the spec samples), ``models/``, ``records/``.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lipfit import api
from lipfit.api import sample
from lipfit.errors import LipfitError, UsageError
from lipfit.files.atomic import atomic_path
from lipfit.files.hdf5 import json_safe
from lipfit.runtime.cluster import connect
from lipfit.sweep.spec import SweepPlan, Task, load_spec

Progress = Callable[[int, int, int, int], None]  # (done, failed, pending, total)


def _payload(plan: SweepPlan, task: Task, out: Path, data: dict[str, str]) -> dict[str, Any]:
    certify = dict(plan.certify)
    if plan.test is not None:
        certify["test"] = data["_test"]
    return {"name": task.name, "dataset": task.dataset, "data": data[task.dataset], "method": task.method,
            "options": task.options, "model": str(out / "models" / f"{task.name}.h5"),
            "record": str(out / "records" / f"{task.name}.json"), "certify": certify,
            "bound": plan.bound, "simulate": plan.simulate}


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, LipfitError):
        return str(exc)
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"internal error: {type(exc).__name__}: {text}"


def write_json(path: str, obj: Any) -> None:

    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(json_safe(obj), indent=1, allow_nan=False) + "\n")


def execute_task(p: dict[str, Any]) -> dict[str, Any]:
    """Run one task (in a worker): fit, save the model, certify (bound, simulate), write the
    record.  Never raises for a failed fit: the record says ``failed`` with the error line."""
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"task": p["name"], "dataset": p["dataset"], "method": p["method"],
                           "options": p["options"], "model": p["model"]}
    try:
        model = api.fit(p["data"], p["method"], **p["options"])
        rec["fit_seconds"] = time.perf_counter() - t0
        model.save(p["model"])
        certify = dict(p["certify"])
        if "test" in certify:
            certify["test"] = api.load(certify["test"])
        row = model.certify(**certify)
        row["model"] = p["name"]
        rec["certify"] = row
        if p["bound"] is not None:
            rec["bound"] = model.bound(**p["bound"])
        if p["simulate"] is not None:
            rec["simulate"] = model.simulate(**p["simulate"]).summary()
        rec["status"] = "done"
    except Exception as exc:  # recorded, so the sweep goes on
        rec.update(status="failed", error=_one_line(exc))
    rec["seconds"] = time.perf_counter() - t0
    rec["worker_pid"] = os.getpid()
    write_json(p["record"], rec)
    return rec


def finished(p: dict[str, Any]) -> dict[str, Any] | None:
    """The task's record if it is done and its model exists (then it is skipped)."""
    try:
        rec = json.loads(Path(p["record"]).read_text())
    except (OSError, ValueError):
        return None
    return rec if rec.get("status") == "done" and Path(p["model"]).is_file() else None


def run_sweep(plan: SweepPlan, out_dir: str, scheduler: str | None = None, workers: int | None = None,
              progress: Progress | None = None, client=None) -> list[dict[str, Any]]:
    """Run every task of the plan not already done; returns all records, in task order.

    Nothing is started when every task is done.  The output directory is created only once the
    cluster answers; if it was created now and the sweep fails before any task ran (a dataset
    cannot be sampled), it is removed again."""
    out = Path(out_dir)
    data = _data_paths(plan, out)
    payloads = [_payload(plan, t, out, data) for t in plan.tasks]
    records = {p["name"]: {**done, "skipped": True} for p in payloads if (done := finished(p)) is not None}
    todo = [p for p in payloads if p["name"] not in records]
    report = progress or (lambda *a: None)
    if todo:
        own = client is None
        cluster = None
        if own:
            client, cluster = connect(scheduler, workers)
        report(len(records), 0, len(todo), len(payloads))
        created = not out.exists()
        try:
            for sub in ("data", "models", "records"):
                (out / sub).mkdir(parents=True, exist_ok=True)
            if plan.source and Path(plan.source).is_file():
                shutil.copyfile(plan.source, out / "sweep.yaml")
            try:
                _make_datasets(plan, out)
            except BaseException:
                if created:
                    shutil.rmtree(out, ignore_errors=True)
                raise
            _run(client, todo, records, len(payloads), report)
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    else:
        report(len(records), 0, 0, len(payloads))
    return [records[p["name"]] for p in payloads]


def _sources(plan: SweepPlan) -> dict:
    sources = dict(plan.datasets)
    if plan.test is not None:
        sources["_test"] = plan.test
    return sources


def _data_paths(plan: SweepPlan, out: Path) -> dict[str, str]:
    """Each dataset's file: the given one, or data/<name>.h5 for those the sweep samples."""
    return {name: src.path if src.path is not None else str(out / "data" / f"{name}.h5")
            for name, src in _sources(plan).items()}


def _make_datasets(plan: SweepPlan, out: Path) -> None:
    for name, src in _sources(plan).items():
        path = out / "data" / f"{name}.h5"
        if src.sample is not None and not path.is_file():
            sample(**src.sample).save(str(path))


def _run(client, todo: list[dict], records: dict[str, dict], total: int, report: Progress) -> None:
    from dask.distributed import as_completed

    n_done, n_failed = len(records), 0
    futures = {client.submit(execute_task, p, pure=False, key=f"lipfit-sweep-{p['name']}-{os.urandom(4).hex()}"): p
               for p in todo}
    pending = len(futures)
    for fut in as_completed(futures):
        p = futures[fut]
        pending -= 1
        try:
            rec = fut.result()
        except Exception as exc:  # the worker died every time the scheduler retried it
            rec = {"task": p["name"], "dataset": p["dataset"], "method": p["method"], "options": p["options"],
                   "model": p["model"], "status": "failed", "error": _one_line(exc)}
            write_json(p["record"], rec)
        records[p["name"]] = rec
        if rec.get("status") == "done":
            n_done += 1
        else:
            n_failed += 1
        report(n_done, n_failed, pending, total)


def read_records(out_dir: str) -> list[dict[str, Any]]:
    """Every task record of a sweep directory (for ``lipfit sweep --report``), by task name."""
    rdir = Path(out_dir) / "records"
    if not rdir.is_dir():
        raise LipfitError(f"'{out_dir}' is not a sweep directory (no records/ in it)")
    out = []
    for f in sorted(rdir.glob("*.json")):
        try:
            out.append(json.loads(f.read_text()))
        except ValueError:
            raise LipfitError(f"{f}: not a JSON record") from None
    return out


def sweep_stage(spec: str | None, output: str | None, scheduler: str | None = None, workers: int | None = None,
                report: str | None = None, progress: Progress | None = None) -> tuple[list[dict[str, Any]], list[str]]:
    """The `sweep` command as a function: run the ``spec`` into ``output`` (or, with ``report``,
    read a sweep directory's records and run nothing).  Returns the records and the summary
    lines a person reads (tasks done and failed)."""
    if report is not None:
        if spec is not None or output is not None:
            raise UsageError("--report DIR reads a sweep directory; give no spec or -o with it")
        return read_records(report), []
    if spec is None or output is None:
        raise UsageError("give a sweep spec and -o DIR (or --report DIR)")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be >= 1, got {workers}")
    if workers is not None and scheduler is not None:
        raise UsageError("--workers sizes the LocalCluster; a --scheduler's cluster has its own workers")
    records = run_sweep(load_spec(spec), output, scheduler, workers, progress)
    failed = [r for r in records if r.get("status") != "done"]
    skipped = sum(bool(r.get("skipped")) for r in records)
    lines = [f"{len(records) - len(failed)} of {len(records)} tasks done ({skipped} already done before), "
             f"{len(failed)} failed; records in {output}/records"]
    return records, lines + [f"failed: {r['task']}: {r.get('error', '')}" for r in failed]
