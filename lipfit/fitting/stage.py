"""The `fit` stage: pick the backend that owns the method, check options, run it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lipfit.data.dataset import Dataset
from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.files.provenance import make_provenance, sha256_file
from lipfit.fitting import autotune
from lipfit.fitting.backend import Backend, Progress, backend_for_method, discover, load_backend
from lipfit.fitting.input_weights import search_weights
from lipfit.fitting.options import data_factor, parse_eps
from lipfit.fitting.record import ModelRecord
from lipfit.fitting.residual import add_residual_extension
from lipfit.metric import Metric, parse_input_weights, parse_metric, std_weights
from lipfit.runtime.interrupt import deferred_sigint

DEFAULT_METHOD = "p1"


def load_fit_config(path: str) -> dict[str, Any]:
    """Options from a YAML mapping (keys as the CLI's long options, '-' or '_')."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise LipfitError(f"cannot read config '{path}': {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise LipfitError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise LipfitError(f"{path}: expected a mapping of option: value")
    return {str(k).replace("-", "_"): v for k, v in data.items()}


def resolve(method: str | None, backend: str | None) -> tuple[str, str]:
    """(method, backend): method names are unique, so either one determines the pair."""
    if method is None:
        if backend is None:
            method = DEFAULT_METHOD
        else:
            infos = discover()
            if backend not in infos:
                raise unknown_choice("backend", backend, infos)
            if not infos[backend].methods:
                raise LipfitError(f"backend '{backend}' declares no methods")
            method = infos[backend].methods[0]
    owner = backend_for_method(method)
    if backend is not None and backend != owner:
        raise UsageError(f"method '{method}' belongs to backend '{owner}', not '{backend}'")
    return method, owner


def fit(
    dataset: Dataset,
    method: str | None = None,
    backend: str | None = None,
    options: dict[str, Any] | None = None,
    progress: Progress | None = None,
) -> ModelRecord:
    """Fit ``dataset`` with ``method``; ``options`` are the backend's (e.g. layer, rho, eps).

    Raises :class:`UsageError` for an option the backend does not take, naming those it does.
    With ``residual_extension`` the fitted model gets the extension of its residuals
    (:func:`~lipfit.fitting.residual.add_residual_extension`): it then interpolates the data.
    While the backend runs, Ctrl-C is deferred (:mod:`lipfit.runtime.interrupt`): a backend that polls
    :func:`~lipfit.runtime.interrupt.check_interrupt` stops at a step boundary and returns its model so
    far, marked ``interrupted``.
    """
    method, owner = resolve(method, backend)
    impl = load_backend(owner)
    opts = {k: v for k, v in (options or {}).items() if v is not None}
    residual = bool(opts.pop("residual_extension", False))
    metric_name = parse_metric(opts.pop("metric", None))
    weights = parse_input_weights(opts.pop("input_weights", None))
    check_metric(impl, method, metric_name, weights)
    if "eps" in opts:
        opts["eps"] = parse_eps(opts["eps"])
        if data_factor(opts["eps"]) is not None and not impl.per_sample_eps:
            raise UsageError(f"--eps data (per-sample tolerances) does not apply to method '{method}'; give a number "
                             "or 'auto'")
    if "lipschitz" in opts:
        opts["lipschitz"] = autotune.parse_auto("lipschitz", opts["lipschitz"])
        if opts["lipschitz"] == "auto" and data_factor(opts.get("eps")) is not None:
            raise UsageError("--lipschitz auto chooses the tolerance itself; it cannot be combined with --eps data")
    tuning = impl.tuning_for(method)
    auto_weights = weights == "auto"
    param, folds = autotune.check_request(
        method, {k: v for k, v in opts.items() if not (auto_weights and k == "cv")}, tuning)
    if auto_weights:
        folds = autotune.fold_count(opts.get("cv"))
    opts.pop("cv", None)
    search_seed = int(opts.get("seed", 0))
    if (param is not None or auto_weights) and "seed" not in impl.options:
        opts.pop("seed", None)  # the seed drew the folds; an extension itself takes none
    what = f"method '{method}' (backend {owner})"
    impl.Options.checked(opts, what)  # every name and type, before any work
    if "layer" in opts and opts["layer"] not in impl.layers:
        raise unknown_choice("layer", str(opts["layer"]), impl.layers)
    report = progress or (lambda info: None)
    with deferred_sigint():
        chosen = None
        if auto_weights:
            chosen = search_weights(dataset, metric_name, folds, search_seed, report)
            weights = chosen.chosen
        metric = Metric(metric_name, std_weights(dataset.x) if weights == "std" else
                        None if weights == "none" else tuple(weights))  # type: ignore[arg-type]
        dataset = dataset.in_metric(metric)
        if (chosen is not None and param is None and "eps" not in opts and "lipschitz" not in opts
                and tuning is not None and tuning.lipschitz and not tuning.lipschitz_through_eps):
            # the delivered fit is the one the weights were cross-validated with: constant 1
            opts["lipschitz"] = 1.0
            opts["eps"] = autotune.tolerance_for(dataset.x, dataset.y, 1.0, 0.0, metric)
        if param is None:
            rec = impl.fit(dataset, method, impl.Options.checked(opts, what), report)
        else:
            assert tuning is not None
            found = autotune.search(dataset, method, opts, param, folds, search_seed, _fit_fold, report, tuning)
            rec = impl.fit(dataset, method, impl.Options.checked(autotune.final_options(found, dataset, opts), what),
                           report)
            rec.config = {**rec.config, "auto": found.to_json()}
        if rec.dataset.metric != metric:
            raise LipfitError(f"backend '{owner}' returned a model in the {rec.dataset.metric.label} metric, "
                              f"not the {metric.label} one asked for")
        source = "auto" if auto_weights else "std" if weights == "std" else "none" if weights == "none" else "given"
        rec.config = {**rec.config, "metric": metric.to_json(), "input_weights_source": source,
                      **({"input_weights_auto": chosen.to_json()} if chosen is not None else {})}
        return add_residual_extension(rec) if residual else rec


def check_metric(impl: Backend, method: str, metric: str, weights: Any) -> None:
    """Refuse a metric the method cannot certify in (a backend declares per method the metrics
    it supports in ``metrics``; one that declares none fits in the plain Euclidean norm only)."""
    supported = impl.metrics.get(method, ())
    if metric == "l2" and weights == "none":
        return
    if not supported:
        raise UsageError(f"method '{method}' fits in the plain Euclidean norm only; --metric and --input-weights "
                         "do not apply to it")
    if metric not in supported:
        why = impl.metric_reasons.get(method, "")
        raise UsageError(f"method '{method}' does not support --metric {metric}{': ' + why if why else ''} "
                         f"(valid: {', '.join(supported)})")


def _fit_fold(ds: Dataset, method: str, options: dict[str, Any]):
    """Fit one cross-validation fold; returns its predict function."""
    impl = load_backend(backend_for_method(method))
    typed = impl.Options.checked(options, f"method '{method}'")
    return impl.load(impl.fit(ds, method, typed, lambda info: None)).predict


@dataclass(frozen=True)
class FitPlan:
    """A checked `fit` request: the method, the backend that owns it, the options (the YAML
    config's, overridden by the given ones) and the sha256 of the config file, if any."""

    method: str
    backend: str
    options: dict[str, Any]
    inputs: dict[str, str]


def plan_fit(method: str | None = None, backend: str | None = None, options: dict[str, Any] | None = None,
             config: str | None = None) -> FitPlan:
    """Merge the YAML ``config`` file's options with ``options`` (None values ignored; given
    ones win) and resolve the method and backend, before any data is read."""

    opts = load_fit_config(config) if config else {}
    method = method or opts.pop("method", None)
    backend = backend or opts.pop("backend", None)
    opts.update({k: v for k, v in (options or {}).items() if v is not None})
    method, owner = resolve(method, backend)
    return FitPlan(method, owner, opts, {config: sha256_file(config)} if config else {})


def extend_stage(rec: ModelRecord, inputs: dict[str, str]) -> tuple[ModelRecord, dict[str, Any]]:
    """``lipfit fit MODEL --residual-extension`` (no ``--method``): the model with the extension of
    its residuals added, no refit, and the provenance of the new file."""
    out = add_residual_extension(rec)
    return out, make_provenance("fit", {"residual_extension": True, "extended": f"{rec.backend}/{rec.method}"},
                                None, inputs)


def fit_stage(dataset: Dataset, plan: FitPlan, inputs: dict[str, str] | None = None,
              progress: Progress | None = None) -> tuple[ModelRecord, dict[str, Any]]:
    """The whole `fit` command as a function (the CLI and :func:`lipfit.fit` both call it):
    :func:`fit` with the plan, and the provenance its model file records (``inputs``: the
    dataset's file and sha256)."""

    rec = fit(dataset, plan.method, plan.backend, plan.options, progress)
    used = dict(rec.config)
    info = discover().get(plan.backend)
    prov = make_provenance("fit", {"method": plan.method, "backend": plan.backend, **plan.options, **used},
                           used.get("seed"), {**(inputs or {}), **plan.inputs},
                           {plan.backend: info.version if info else "?"})
    return rec, prov
