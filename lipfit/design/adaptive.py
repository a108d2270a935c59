"""`lipfit sample --adaptive`: measure where the certified bound is largest until it is small enough.

From a small design (``n`` points of ``scheme``, default 2^(n_in + 1) Sobol points), repeat: fit
(default the midpoint extension, any method allowed), compute the least certified bound on
sup_D ||f - g|| (:func:`lipfit.bounds.stage.certified_sup_bound`), stop once it is certified and
at most the ``target`` E (``target_reached``), or it is at most E but not certified, or the data
refute l_g, or ``max_n`` points are used (then ``not_reached_because`` says which, see
:func:`stop_reason`), else choose ``batch`` new inputs (:func:`lipfit.design.next.next_points`), evaluate the generator there (with bounded noise if
asked; on a Dask cluster with ``scheduler``) and go on.  The result is an ordinary dataset whose
``design`` records the history (N and the certified bound after each fit) and whether the
target was reached.  A generator that fails or returns NaN stops the loop with
:class:`AdaptiveStopped`, which carries the complete dataset of what was measured.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from lipfit.bounds.stage import certified_sup_bound
from lipfit.data.dataset import Dataset, make_dataset, with_provenance
from lipfit.data.sampling import SampleRequest, ball_noise, draw_seed, plan_sample, sample
from lipfit.design.next import next_points
from lipfit.domain import DomainSpec, load_domain
from lipfit.errors import LipfitError, UsageError
from lipfit.files.provenance import make_provenance
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.stage import fit
from lipfit.runtime.cluster import connect
from lipfit.systems.system import evaluate

DEFAULT_METHOD = "midpoint"
#: within LAST_MILE x the target, a batch stops early once the bound predicted over the candidates
#: is at most ENOUGH x the target (the certified sup lies above the candidates' maximum): fewer
#: points overshoot the target, for a few more fits
LAST_MILE, ENOUGH = 1.1, 0.97


class AdaptiveStopped(LipfitError):
    """The generator failed mid-loop; ``dataset`` holds every point measured before."""

    def __init__(self, message: str, dataset: Dataset):
        super().__init__(message)
        self.dataset = dataset


@dataclass(frozen=True)
class AdaptivePlan:
    target: float
    lg: float | str | None = None
    batch: int = 16
    method: str = DEFAULT_METHOD
    max_n: int = 10_000
    options: dict[str, Any] = field(default_factory=dict)
    scheduler: str | None = None

    def check(self) -> None:
        if not (self.target > 0 and np.isfinite(self.target)):
            raise UsageError(f"--target must be a finite number > 0, got {self.target}")
        if self.batch < 1:
            raise UsageError(f"--batch must be >= 1, got {self.batch}")
        if self.max_n < 2:
            raise UsageError(f"--max-n must be >= 2, got {self.max_n}")


def initial_request(req: SampleRequest) -> SampleRequest:
    """The starting design: the request's own points, or 2^(n_in + 1) Sobol points when none."""
    if req.n or req.grid:
        return req
    return replace(req, n=2 ** (req.box.dim + 1), scheme="sobol")


def _measure(req: SampleRequest, x: np.ndarray, rng: np.random.Generator, client) -> np.ndarray:
    if client is None:
        y = evaluate(req.system, x)
    else:
        parts = np.array_split(x, max(1, min(len(client.scheduler_info().get("workers", {})) or 1, x.shape[0])))
        y = np.vstack(client.gather(client.map(evaluate, [req.system] * len(parts), parts, pure=False)))
    if req.noise > 0:
        y = y + ball_noise(rng, y.shape[0], y.shape[1], req.noise)
    return y


def stop_reason(b: dict[str, Any], target: float, n: int, max_n: int) -> str | None:
    """Whether the loop stops after a fit whose certified sup bound document is ``b``: None to go
    on, ``""`` when the target is reached (a *certified* bound at most ``target``), else why it
    stops without reaching it: a bound at most the target that is not certified (more points
    cannot certify it), an l_g the data refute (more data only raise their lower bound), or
    ``max_n``."""
    bound = b["sup_error_bound_best"]
    if bound <= target and b["certified"]:
        return ""
    if bound <= target:
        return f"the bound {bound:.6g} is at most the target but NOT certified: {b['not_certified_because']}"
    if b.get("l_g_refuted"):
        return f"l_g is refuted by the data, so no bound is certified: {b['l_g_refuted']}"
    if n >= max_n:
        return f"--max-n {max_n} points reached with the bound at {bound:.6g}"
    return None


def _dataset(req: SampleRequest, x: np.ndarray, y: np.ndarray, history: list[dict[str, Any]], plan: AdaptivePlan,
             reached: bool | None, names: tuple[str, ...], why_not: str | None = None) -> Dataset:
    design = {"adaptive": {"target": plan.target, "method": plan.method, "batch": plan.batch, "max_n": plan.max_n,
                           "lg": plan.lg, "history": history, "target_reached": reached,
                           "not_reached_because": why_not}, "seed": req.seed}
    return make_dataset(x, y, req.box, names, req.noise, req.system.name, req.domain_source, design=design,
                        noise_source="sampled")


def adaptive_sample(req: SampleRequest, plan: AdaptivePlan,
                    progress: Callable[[dict[str, Any]], None] | None = None) -> Dataset:
    """Sample ``req``'s generator adaptively until the certified sup bound is at most
    ``plan.target`` (see the module docstring)."""
    plan.check()
    report = progress or (lambda info: None)
    req = initial_request(replace(req, seed=draw_seed(req.seed)))
    first = sample(req)
    x, y, names = first.x, first.y, first.output_names
    rng = np.random.default_rng([req.seed, 23])
    history: list[dict[str, Any]] = []
    client = None
    try:
        if plan.scheduler is not None:
            client, _ = connect(plan.scheduler, None)
        while True:
            ds = _dataset(req, x, y, history, plan, None, names)
            rec = fit(ds, plan.method, None, plan.options)
            pred = load_predictor(rec)
            b = certified_sup_bound(rec, plan.lg, req.seed, pred=pred)
            history.append({"n": ds.n_points, "bound": b["sup_error_bound_best"], "certified": b["certified"],
                            **({} if b["certified"] else {"not_certified_because": b["not_certified_because"]})})
            report({"step": ds.n_points, "total": plan.max_n, "n": ds.n_points, "bound": b["sup_error_bound_best"]})
            why = stop_reason(b, plan.target, ds.n_points, plan.max_n)
            if why is not None:
                done = _dataset(req, ds.x, ds.y, history, plan, why == "", names, why or None)
                return with_provenance(done, make_provenance("sample", _options(req, plan), req.seed, {}))
            k = min(plan.batch, plan.max_n - ds.n_points)
            argmax = b["sup_error_bound_data"].get("argmax")
            enough = ENOUGH * plan.target if b["sup_error_bound_best"] <= LAST_MILE * plan.target else None
            new = next_points(rec, k, plan.lg, req.seed + len(history), sups=False, include=argmax, pred=pred,
                              enough=enough).points
            try:
                y_new = _measure(req, new, rng, client)
            except LipfitError as exc:
                partial = _dataset(req, ds.x, ds.y, history, plan, False, names, f"the generator failed: {exc}")
                raise AdaptiveStopped(f"{exc} (after {ds.n_points} measured points)",
                                      with_provenance(partial, make_provenance("sample", _options(req, plan),
                                                                               req.seed, {}))) from None
            x, y = np.vstack([ds.x, new]), np.vstack([ds.y, y_new])
    finally:
        if client is not None:
            client.close()


def _options(req: SampleRequest, plan: AdaptivePlan) -> dict[str, Any]:
    return {"adaptive": True, "generator": req.system.name, "target": plan.target, "lg": plan.lg,
            "batch": plan.batch, "method": plan.method, "max_n": plan.max_n, "noise": req.noise,
            "initial": {"n": req.n, "grid": req.grid, "scheme": req.scheme}}


def adaptive_stage(domain: str | DomainSpec | None, generator: str | None, plan: AdaptivePlan,
                   grid: int | None = None, n: int = 0, scheme: str = "sobol", noise: float | None = None,
                   seed: int | None = None, progress: Callable[[dict[str, Any]], None] | None = None) -> Dataset:
    """``lipfit sample --adaptive`` as a function (the CLI and ``lipfit.sample(adaptive=True)``
    call it): the domain and generator resolved as ``sample`` resolves them, then
    :func:`adaptive_sample`."""
    spec = load_domain(domain) if isinstance(domain, str) else domain
    return adaptive_sample(plan_sample(spec, generator, True, grid, n, scheme, noise, draw_seed(seed)), plan, progress)
