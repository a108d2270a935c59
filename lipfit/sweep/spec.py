"""The `lipfit sweep` specification: a YAML grid of fits, checked in full and expanded to tasks.

    datasets:                      # name -> a dataset file, or a `sample` that makes one
      paper: {sample: {domain: ../box.yaml, grid: 3, n: 500, seed: 0}}
      mine: measurements.h5
    grid:                          # every combination of the lists (a scalar is one value)
      method: [p1, p2]
      layer: [sandwich, orthogonal]
      rho: 0.1
      seed: [0, 1]
    runs:                          # explicit fits besides the grid (optional), each crossed with
      - {name: kirszbraun, method: kirszbraun}   # the datasets; a name is kept as given
      - {name: p1_mine, method: p1, dataset: mine}   # dataset: on that dataset only
                                                 # (config: opts.yaml, as fit --config, in either)
    certify: {test: test.h5, effort: quick}      # per model (optional); test: a file or {sample: ...}
    bound: {check: true}                         # per model (optional)
    simulate: {n: 100, t_final: 10}              # per model (optional)

A grid option a method does not take (``layer`` for ``kirszbraun``) is left out of that
method's tasks, and tasks that then coincide are run once; an option no method takes is an
error, as is any unknown key, method, layer, dataset or empty grid: every check runs before
anything is written.  Paths are relative to the spec file.
"""

from __future__ import annotations

import inspect
import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.fitted import Model
from lipfit.fitting.backend import backend_for_method, load_backend
from lipfit.fitting.options import STAGE_OPTIONS
from lipfit.fitting.stage import load_fit_config

TOP_KEYS = ("datasets", "grid", "runs", "certify", "bound", "simulate")
SAMPLE_KEYS = ("domain", "generator", "grid", "n", "scheme", "noise", "seed", "from_file", "inputs", "outputs",
               "time_limit")
CERTIFY_KEYS = ("test", "effort", "seed", "generator")
_NAME = re.compile(r"^[A-Za-z0-9_.=-]+$")


@dataclass(frozen=True)
class DatasetSource:
    """A dataset of the sweep: an existing file (``path``) or the keywords of :func:`lipfit.sample`."""

    name: str
    path: str | None = None
    sample: dict[str, Any] | None = None


@dataclass(frozen=True)
class Task:
    name: str
    dataset: str
    method: str
    options: dict[str, Any]


@dataclass(frozen=True)
class SweepPlan:
    datasets: dict[str, DatasetSource]
    tasks: list[Task]
    certify: dict[str, Any] = field(default_factory=dict)
    bound: dict[str, Any] | None = None
    simulate: dict[str, Any] | None = None
    source: str = ""
    test: DatasetSource | None = None


def load_spec(path: str) -> SweepPlan:
    import yaml

    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise LipfitError(f"cannot read sweep spec '{path}': {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise LipfitError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    return parse_spec(data, Path(path).resolve().parent, path)


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise UsageError(f"{where}: expected a mapping of key: value")
    return {str(k).replace("-", "_"): v for k, v in value.items()}


def _keys(d: dict[str, Any], allowed, where: str) -> None:
    for k in d:
        if k not in allowed:
            raise unknown_choice(f"key in {where}", k, allowed)


def _rel(base: Path, p: Any, where: str) -> str:
    if not isinstance(p, str) or not p:
        raise UsageError(f"{where}: expected a file path")
    q = Path(p)
    return str(q if q.is_absolute() else base / q)


def _name(value: Any, where: str) -> str:
    name = str(value)
    if not _NAME.match(name):
        raise UsageError(f"{where}: name '{name}' may hold only letters, digits and _ . = -")
    return name


def parse_spec(data: Any, base: Path, source: str = "sweep spec") -> SweepPlan:
    """Check a parsed spec completely and expand it to tasks (no file is written)."""

    top = _mapping(data, source)
    _keys(top, TOP_KEYS, source)
    datasets = _datasets(top.get("datasets"), base, source)
    combos = _grid(_mapping(top.get("grid"), f"{source}: grid"), source)
    runs = top.get("runs") or []
    if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
        raise UsageError(f"{source}: runs must be a list of mappings (method: ..., options)")
    if not combos and not runs:
        raise UsageError(f"{source}: the sweep is empty: give a grid (with a method) or runs")
    takes: dict[str, frozenset[str]] = {}
    layers: dict[str, tuple[str, ...]] = {}

    def options_of(method: Any, where: str) -> frozenset[str]:
        if not isinstance(method, str):
            raise UsageError(f"{where}: every fit needs a method (a name such as p1 or kirszbraun)")
        if method not in takes:
            impl = load_backend(backend_for_method(method))
            takes[method] = frozenset(impl.options) | STAGE_OPTIONS
            layers[method] = impl.layers
        return takes[method]

    tasks: dict[str, Task] = {}
    grid_keys = set().union(*(c.keys() for c in combos)) - {"method"} if combos else set()
    for combo in combos:
        method = combo.get("method")
        allowed = options_of(method, f"{source}: grid")
        combo = _with_config(combo, base, f"{source}: grid")
        opts = {k: v for k, v in combo.items() if k != "method" and k in allowed}
        for ds in datasets:
            _add(tasks, Task(_task_name(ds, method, opts), ds, method, opts), source)
    used = set().union(*takes.values()) if takes else set()
    unused = sorted(grid_keys - used - {"config"})
    if unused:
        raise UsageError(f"{source}: grid option '{unused[0]}' is taken by none of the methods "
                         f"({', '.join(sorted(takes))})")
    for k, run in enumerate(runs):
        where = f"{source}: runs[{k}]"
        run = _with_config({str(a).replace("-", "_"): b for a, b in run.items()}, base, where)
        method = run.pop("method", None)
        name = run.pop("name", None)
        only = run.pop("dataset", None)
        if only is not None and only not in datasets:
            raise UsageError(f"{where}: unknown dataset '{only}'; valid choices: {', '.join(sorted(datasets))}")
        allowed = options_of(method, where)
        for opt in run:
            if opt not in allowed:
                raise UsageError(f"{where}: option '{opt}' does not apply to method '{method}'; it takes "
                                 + (", ".join(sorted(allowed)) or "no options"))
        for ds in [only] if only is not None else datasets:
            label = _name(name, where) if name else _task_name(ds, method, run)
            if name and only is None and len(datasets) > 1:
                label = f"{ds}-{label}"
            _add(tasks, Task(label, ds, method, dict(run)), source)
    for t in tasks.values():
        layer = t.options.get("layer")
        if layer is not None and layer not in layers.get(t.method, ()):
            raise unknown_choice("layer", str(layer), layers.get(t.method, ()))
    certify = _mapping(top.get("certify"), f"{source}: certify")
    _keys(certify, CERTIFY_KEYS, f"{source}: certify")
    test = None
    if "test" in certify:
        test = _dataset("test", certify.pop("test"), base, f"{source}: certify.test")
    bound = _stage(top, "bound", source)
    simulate = _stage(top, "simulate", source)
    return SweepPlan(datasets, list(tasks.values()), certify, bound, simulate, source, test)


def _with_config(options: dict[str, Any], base: Path, where: str) -> dict[str, Any]:
    """``config: file.yaml`` (the options file of ``lipfit fit --config``) merged under the
    given options, which win."""
    if "config" not in options:
        return options

    rest = {k: v for k, v in options.items() if k != "config"}
    return {**load_fit_config(_rel(base, options["config"], f"{where}.config")), **rest}


def _add(tasks: dict[str, Task], task: Task, source: str) -> None:
    old = tasks.get(task.name)
    if old is not None and old != task:
        raise UsageError(f"{source}: two different fits are both named '{task.name}'")
    tasks[task.name] = task


def _datasets(value: Any, base: Path, source: str) -> dict[str, DatasetSource]:
    items = _mapping(value, f"{source}: datasets")
    if not items:
        raise UsageError(f"{source}: datasets is missing or empty (name: file.h5, or name: {{sample: {{...}}}})")
    return {_name(name, f"{source}: datasets.{name}"): _dataset(str(name), v, base, f"{source}: datasets.{name}")
            for name, v in items.items()}


def _dataset(name: str, v: Any, base: Path, where: str) -> DatasetSource:
    """A file path, {path: ...} or {sample: {lipfit.sample keywords}}."""
    if isinstance(v, str):
        v = {"path": v}
    v = _mapping(v, where)
    _keys(v, ("path", "sample"), where)
    if ("path" in v) == ("sample" in v):
        raise UsageError(f"{where}: give exactly one of path and sample")
    if "path" in v:
        path = _rel(base, v["path"], where)
        if not Path(path).is_file():
            raise LipfitError(f"{where}: no such file '{path}'")
        return DatasetSource(name, path=path)
    kw = _mapping(v["sample"], f"{where}.sample")
    _keys(kw, SAMPLE_KEYS, f"{where}.sample")
    for key in ("domain", "from_file"):
        if key in kw:
            kw[key] = _rel(base, kw[key], f"{where}.sample.{key}")
    if kw.get("seed") is None:
        kw["seed"] = 0  # a sweep is reproducible: its datasets do not draw fresh seeds
    return DatasetSource(name, sample=kw)


def _grid(grid: dict[str, Any], source: str) -> list[dict[str, Any]]:
    if not grid:
        return []
    if "method" not in grid:
        raise UsageError(f"{source}: grid needs a method (a name or a list of names)")
    keys = list(grid)
    values = []
    for k in keys:
        v = grid[k]
        v = v if isinstance(v, list) else [v]
        if not v:
            raise UsageError(f"{source}: grid.{k} is an empty list, so the grid is empty")
        values.append(v)
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def _task_name(dataset: str, method: str, options: dict[str, Any]) -> str:
    parts = [dataset, method] + [f"{k}={options[k]}" for k in sorted(options)]
    return re.sub(r"[^A-Za-z0-9_.=-]", "_", "-".join(str(p) for p in parts))


def _stage(top: dict[str, Any], key: str, source: str) -> dict[str, Any] | None:
    if key not in top:
        return None

    opts = _mapping(top[key], f"{source}: {key}")
    if key == "simulate" and "n" not in opts:
        opts["n"] = 100
    allowed = [p for p in inspect.signature(getattr(Model, key)).parameters if p != "self"]
    _keys(opts, allowed, f"{source}: {key}")
    return opts
