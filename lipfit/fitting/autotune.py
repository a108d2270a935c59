"""``fit --eps auto`` and ``fit --lipschitz auto``: the tolerance or the constant by k-fold
cross-validation.

A noisy sample is best fitted within a tolerance eps near its noise level, or, equivalently, with
a constant L below its L_data.  The two are one trade-off: for each eps the least L of an eps-fit
is the pair bound max (|y_i - y_j| - 2 eps)_+ / ||x_i - x_j|| (componentwise, exact), and for each
L the least tolerance is max_ij (|y_ik - y_jk| - L ||x_i - x_j||)_+ / 2 over pairs and outputs.

* ``--eps auto`` searches eps (L the least it allows, or a given ``--lipschitz``);
* ``--lipschitz auto`` searches L (eps the least it allows, at least a given ``--eps``); for the
  Euclidean Kirszbraun fit, whose least tolerance for a given L has no closed form, the same
  trade-off is searched by eps and the L reached is reported.

The score of a value is the mean over K folds (``--cv K``, default 5; the folds are a permutation
drawn from ``--seed``, so the choice is deterministic) of the held-out MSE.  The search brackets
the optimum: a log-spaced grid (with eps = 0, the interpolant, as a candidate), widened while the
best value sits at its upper edge, then refined twice on a finer grid between the best value's
neighbours.

Which methods take either search, the method that scores a candidate and the shape of the search
are each backend's declaration (:class:`~lipfit.fitting.backend.Tuning`).  LipNets (p1, p2, p3)
take ``--eps auto`` too, but a LipNet fit per candidate and fold would cost about 5 x 30 fits of
minutes each; the lipnet backend declares their eps scored by the midpoint extension with the
same tolerance (milliseconds a fit), and the LipNet is then fitted once at that eps.  A Kirszbraun
tolerance fit smooths its targets iteratively (about 1 s for 240 points in 3-D at 150 steps,
within 1e-4 of the final fit's constant at 600), so the extension declares it a coarser search.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipfit.data.dataset import Dataset, make_dataset
from lipfit.errors import LipfitError, UsageError, number_or_keyword
from lipfit.fitting.backend import Progress, Tuning, backend_for_method, discover, load_backend
from lipfit.metric import EUCLIDEAN, Metric

DEFAULT_FOLDS = 5


@dataclass
class Search:
    """A finished search: every value tried, its CV MSE and the spread over folds."""

    parameter: str
    folds: int
    seed: int
    proxy: str
    requested: str = ""
    """The parameter the user asked to choose (``lipschitz`` for Kirszbraun is searched by eps)."""
    values: list[float] = field(default_factory=list)
    cv_mse: list[float] = field(default_factory=list)
    fold_std: list[float] = field(default_factory=list)

    @property
    def best(self) -> int:
        return int(np.argmin(self.cv_mse))

    @property
    def chosen(self) -> float:
        return self.values[self.best]

    def to_json(self) -> dict[str, Any]:
        order = np.argsort(self.values)
        return {"parameter": self.parameter, "requested": self.requested or self.parameter, "chosen": self.chosen, "folds": self.folds, "seed": self.seed,
                "scored_by": self.proxy, "cv_mse": self.cv_mse[self.best], "fold_std": self.fold_std[self.best],
                "curve": {"values": [self.values[i] for i in order], "cv_mse": [self.cv_mse[i] for i in order],
                          "fold_std": [self.fold_std[i] for i in order]}}


def parse_auto(name: str, value: Any) -> float | str | None:
    """A number >= 0, ``"auto"``, or None; anything else is a usage error."""
    return number_or_keyword(name, value, "auto")


def check_request(method: str, options: dict[str, Any], tuning: Tuning | None) -> tuple[str | None, int]:
    """Which parameter is searched (or None) and K; refuses what cannot be searched (``tuning``:
    what the method's backend declares for it)."""
    eps, lip, cv = options.get("eps"), options.get("lipschitz"), options.get("cv")
    param = "eps" if eps == "auto" else "lipschitz" if lip == "auto" else None
    if eps == "auto" and lip == "auto":
        raise UsageError("--eps auto and --lipschitz auto search the same trade-off; give one of them")
    if param is None:
        if cv is not None:
            raise UsageError("--cv applies only with --eps auto, --lipschitz auto or --input-weights auto")
        return None, DEFAULT_FOLDS
    if not _searchable(tuning, param):
        valid = [m for info in discover().values() for m in info.methods
                 if _searchable(_declared(info.name, m), param)]
        raise UsageError(f"--{param} auto needs a method with a {'tolerance' if param == 'eps' else 'Lipschitz constant'} "
                         f"to search; method '{method}' has none (valid: {', '.join(valid)})")
    return param, fold_count(cv)


def fold_count(cv: Any) -> int:
    """K of ``--cv`` (default 5): an integer >= 2."""
    k = DEFAULT_FOLDS if cv is None else cv
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 2:
        raise UsageError(f"--cv must be an integer >= 2 (folds), got {k}")
    return int(k)


def _searchable(tuning: Tuning | None, param: str) -> bool:
    """Whether the method's declaration lets ``--param auto`` search it."""
    return tuning is not None and (tuning.eps_scored_by is not None if param == "eps" else tuning.lipschitz)


def _declared(backend: str, method: str) -> Tuning | None:
    """A method's tuning, for the list of valid choices; a backend that fails to load offers none."""
    try:
        return load_backend(backend).tuning_for(method)
    except LipfitError:
        return None


def fold_indices(n: int, k: int, seed: int) -> list[np.ndarray]:
    """K disjoint held-out index sets covering 0..n-1 (a seeded permutation)."""
    if n < 2 * k:
        raise UsageError(f"--cv {k} needs at least {2 * k} points; the dataset has {n}")
    perm = np.random.default_rng([seed, 7]).permutation(n)
    return [np.sort(p) for p in np.array_split(perm, k)]


def least_tolerance(x: np.ndarray, y: np.ndarray, lipschitz: float, chunk: int = 2048,
                    metric: Metric = EUCLIDEAN) -> float:
    """max over pairs and outputs of (|y_ik - y_jk| - L ||x_i - x_j||)_+ / 2: the least eps for
    which a componentwise eps-fit with constant L (in ``metric``) exists (exact, O(N^2))."""
    best = 0.0
    for s in range(0, x.shape[0], chunk):
        d = metric.dist(x[s : s + chunk, None, :], x[None, :, :])
        gap = np.abs(y[s : s + chunk, None, :] - y[None, :, :]).max(axis=2) - lipschitz * d
        best = max(best, float(gap.max(initial=0.0)) / 2)
    return best


def tolerance_for(x: np.ndarray, y: np.ndarray, lipschitz: float, given: float,
                   metric: Metric = EUCLIDEAN) -> float:
    """The tolerance of a fit with constant L: the least one L allows (raised a hair, so the
    backend's own check of it passes), and at least a ``given`` one."""
    need = least_tolerance(x, y, lipschitz, metric=metric)
    return max(need * (1 + 1e-9), given) if need > 0 else given


def _subset(ds: Dataset, idx: np.ndarray) -> Dataset:
    return make_dataset(ds.x[idx], ds.y[idx], ds.box, ds.output_names, ds.noise_bound, ds.generator,
                        ds.domain_source, noise_source=ds.noise_source,
                        noise_bounds=None if ds.noise_bounds is None else ds.noise_bounds[idx], metric=ds.metric)


def _candidates(param: str, ds: Dataset, size: int) -> list[float]:
    if param == "eps":
        scale = float(np.sqrt(((ds.y - ds.y.mean(axis=0)) ** 2).sum(axis=1).mean())) or 1.0
        return [0.0] + list(np.geomspace(1e-3 * scale, scale, size))
    top = float(ds.lipschitz_data_upper) or 1.0
    return list(np.geomspace(1e-3 * top, top, size))


def search(ds: Dataset, method: str, options: dict[str, Any], param: str, k: int, seed: int,
           fit_fn, progress: Progress, tuning: Tuning) -> Search:
    """Cross-validate ``param`` for ``method`` on ``ds`` (see the module docstring) as its
    backend's ``tuning`` says.  ``fit_fn(dataset, method, options)`` fits one fold."""
    proxy = tuning.eps_scored_by if param == "eps" else method
    assert proxy is not None
    searched = "eps" if (param == "lipschitz" and tuning.lipschitz_through_eps) else param
    folds = fold_indices(ds.n_points, k, seed)
    train = [np.setdiff1d(np.arange(ds.n_points), f) for f in folds]
    subsets = [(_subset(ds, tr), ds.x[f], ds.y[f]) for tr, f in zip(train, folds)]
    shape = tuning if proxy == method else _proxy_tuning(proxy)
    size, rounds, per_round = shape.grid, shape.rounds, shape.per_round
    fixed = {**{key: v for key, v in options.items() if key in shape.fold_keeps}, **shape.fold_options}
    given_l = options.get("lipschitz") if param == "eps" else None
    given_eps = options.get("eps") if param == "lipschitz" and isinstance(options.get("eps"), float) else 0.0
    done: dict[float, tuple[float, float]] = {}  # value -> (mean CV MSE, spread over folds)

    def score(v: float) -> float:
        if v in done:
            return done[v][0]
        errs = []
        for sub, xh, yh in subsets:
            opts = dict(fixed)
            if searched == "eps":
                opts["eps"] = v
                if isinstance(given_l, float):
                    opts["lipschitz"] = given_l
            else:
                opts["lipschitz"] = v
                opts["eps"] = tolerance_for(sub.x, sub.y, v, given_eps, sub.metric)
            try:
                pred = fit_fn(sub, proxy, opts)
            except UsageError:  # e.g. a given --lipschitz below what this eps needs
                errs.append(np.inf)
                continue
            errs.append(float(((pred(xh) - yh) ** 2).sum(axis=1).mean()))
        done[v] = (float(np.mean(errs)), float(np.std(errs)))
        progress({"stage": f"cross-validating {searched}", "value": float(v), "cv_mse": done[v][0],
                  "step": len(done)})
        return done[v][0]

    grid = _candidates(searched, ds, size)
    for _ in range(4):  # widen while the best value is the largest tried
        scores = [score(v) for v in grid]
        if int(np.argmin(scores)) < len(grid) - 1 or searched == "lipschitz":
            break
        grid = list(np.geomspace(grid[-1], grid[-1] * 16, 5))
    for _ in range(rounds):  # refine between the best value's neighbours
        vals = sorted(done)
        i = vals.index(min(done, key=lambda v: done[v][0]))
        lo = vals[max(i - 1, 0)] or vals[min(1, len(vals) - 1)] / 30
        hi = vals[min(i + 1, len(vals) - 1)]
        if hi > lo > 0:
            for v in np.geomspace(lo, hi, per_round + 2)[1:-1]:
                score(float(v))
    if not np.isfinite(min(m for m, _ in done.values())):
        raise UsageError(f"no value of --{param} could be cross-validated with the options given")
    label = proxy if proxy == method else f"{proxy} {backend_for_method(proxy)} (proxy for {method})"
    return Search(searched, k, seed, label, param,
                  [float(v) for v in done], [m for m, _ in done.values()], [s for _, s in done.values()])


def _proxy_tuning(proxy: str) -> Tuning:
    """The search shape of the method that scores another one's candidates (its own backend's)."""

    return load_backend(backend_for_method(proxy)).tuning_for(proxy) or Tuning()


def final_options(s: Search, ds: Dataset, options: dict[str, Any]) -> dict[str, Any]:
    """The options of the one fit at the chosen value."""
    out = dict(options)
    if s.parameter == "eps":
        out["eps"] = s.chosen
        if out.get("lipschitz") == "auto":
            del out["lipschitz"]
    else:
        out["lipschitz"] = s.chosen
        out["eps"] = tolerance_for(ds.x, ds.y, s.chosen, out["eps"] if isinstance(out.get("eps"), float) else 0.0,
                                    ds.metric)
    return out
