"""The keyword Python API: one function a CLI stage, with the CLI's options as keywords.

    import lipfit
    ds = lipfit.sample("examples/box.yaml", n=500, grid=3, seed=0)
    model = lipfit.fit(ds, method="p1", layer="sandwich")
    y, bar, certified = model.predict(x, return_bound=True, lg=2.0)

Each function calls the same plain function as its command (:func:`lipfit.data.sampling.sample_stage`,
:func:`lipfit.fitting.stage.plan_fit` / :func:`~lipfit.fitting.stage.fit_stage`), so checks, messages and
numbers are the command line's; errors are :class:`lipfit.errors.LipfitError` (usage errors
:class:`~lipfit.errors.UsageError`) with the one-line message the CLI prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lipfit.data.dataset import Dataset, from_arrays, read_dataset, read_dataset_group, with_provenance
from lipfit.data.sampling import SampleRequest, sample_stage
from lipfit.data.sampling import sample as sample_request
from lipfit.design.adaptive import DEFAULT_METHOD as DEFAULT_ADAPTIVE_METHOD
from lipfit.design.adaptive import AdaptivePlan, adaptive_stage
from lipfit.design.next import NextPoints, read_source
from lipfit.design.next import next_points as choose_next
from lipfit.domain import as_domain_spec
from lipfit.dynamics.measured import trajectories_stage
from lipfit.errors import LipfitError, UsageError
from lipfit.files.hdf5 import DATASET, MODEL, check_format, open_input, read_provenance
from lipfit.fitted import Model
from lipfit.fitting.record import model_from_file
from lipfit.fitting.stage import fit_stage, plan_fit


def sample(domain: Any = None, *, n: int = 0, grid: int | None = None, generator: str | None = None,
           scheme: str = "uniform", noise: float | None = None, seed: int | None = None,
           time_limit: float | None = None, from_file: str | None = None, inputs: str | None = None,
           outputs: str | None = None, scheduler: str | None = None, adaptive: bool = False,
           target: float | None = None, lg: float | str | None = None, batch: int = 16,
           method: str = DEFAULT_ADAPTIVE_METHOD, max_n: int = 10_000, progress=None,
           from_trajectories: str | None = None, time: str | None = None, states: str | None = None,
           trajectory: str | None = None, stride: int | str = "auto", time_error: float = 0.0) -> Dataset:
    """``lipfit sample`` as a function: a grid of ``grid`` points per axis and/or ``n`` points of
    ``scheme`` on the domain (a YAML path, a :class:`Box` or a mapping like the YAML file; by
    default the generator's own domain), or measurements imported with ``from_file``.

    With ``adaptive=True`` (``sample --adaptive``): from that design (by default 2^(n_in + 1)
    Sobol points), measure ``batch`` points at a time where the certified bound is largest,
    refitting ``method``, until the certified sup error bound is at most ``target`` or
    ``max_n`` points are used (:mod:`lipfit.design.adaptive`; ``ds.design["adaptive"]`` holds
    the history); ``scheduler`` then evaluates the generator on that Dask cluster.

    With ``from_trajectories`` (``sample --from-trajectories``): measured trajectories (columns
    ``time``, ``states``, ``trajectory``) into states and chords with proven per-sample derivative
    bounds (:mod:`lipfit.data.chords`) for sensor noise ``noise``, time stamps within
    ``time_error`` of the true times, and ``lg`` (a number, or ``"estimate"``: not certified);
    ``domain`` a YAML path or None (the states' bounding box).

    A :class:`~lipfit.data.sampling.SampleRequest` (from :func:`lipfit.stages.plan_sample`) is also accepted
    as the only argument.  The seed used (drawn when None) is in ``ds.provenance["seed"]``."""
    if isinstance(domain, SampleRequest):
        return sample_request(domain)
    if from_trajectories is not None:
        return trajectories_stage(from_trajectories, time, states, trajectory, noise, lg, stride,
                                  as_domain_spec(domain), time_limit, 0 if seed is None else seed,
                                  time_error).dataset
    if adaptive or target is not None:
        if not adaptive or target is None:
            raise UsageError("adaptive sampling needs adaptive=True and target=E (the certified sup error bound)")
        if from_file is not None or time_limit is not None:
            raise UsageError("adaptive sampling samples a generator; it cannot be combined with from_file or time_limit")
        spec = as_domain_spec(domain)
        return adaptive_stage(spec, generator, AdaptivePlan(target, lg, batch, method, max_n, scheduler=scheduler),
                              grid, n, scheme, noise, seed, progress)

    return sample_stage(as_domain_spec(domain), generator, grid, n, scheme, noise, seed, from_file, inputs, outputs,
                        time_limit, scheduler).dataset


def fit(data: Dataset | str, method: str | None = None, backend: str | None = None,
        options: dict[str, Any] | None = None, progress=None, *, config: str | None = None,
        **kwargs: Any) -> Model:
    """``lipfit fit`` as a function: fit ``data`` (a :class:`Dataset` or a dataset file) with
    ``method`` (default p1); options as keywords, named as the CLI's long options
    (``layer="sandwich"``, ``rho=0.1``, ``eps="auto"``, ``steps=2000``, ``lipschitz=3.0``...),
    or from a YAML ``config`` file (keywords win).  An option the method does not take is a
    :class:`~lipfit.errors.UsageError` naming those it does."""

    inputs: dict[str, str] = {}
    if isinstance(data, (str, Path)):
        ds, digest = read_dataset(str(data))
        inputs[str(data)] = digest
    elif isinstance(data, Dataset):
        ds = data
    else:
        raise UsageError(f"fit needs a lipfit.Dataset or a dataset file, not {type(data).__name__}")
    plan = plan_fit(method, backend, {**(options or {}), **kwargs}, config)
    rec, prov = fit_stage(ds, plan, inputs, progress)
    return Model(rec, prov)


def next_points(source: Model | Dataset | str | Path, k: int = 10, lg: float | str | None = None,
                seed: int = 0) -> NextPoints:
    """``lipfit next`` as a function: ``k`` new inputs in D where the certified bound is largest
    (a model's data-driven bound b, or a dataset's covering radius), with the certified sup
    bound before and the predicted one after (:mod:`lipfit.design.next`)."""
    if isinstance(source, (str, Path)):
        return read_source(str(source), k, lg, seed).next
    if isinstance(source, Model):
        return choose_next(source.record, k, lg, seed)
    if isinstance(source, Dataset):
        return choose_next(source, k, lg, seed)
    raise UsageError(f"next_points needs a lipfit.Model, a lipfit.Dataset or a file path, not {type(source).__name__}")


def load(path: str | Path) -> Model | Dataset:
    """Read a lipfit file: a model file gives a :class:`Model`, a dataset file a
    :class:`Dataset`.  Nothing in the file is executed (HDF5 arrays and JSON attributes only)."""

    if not isinstance(path, (str, Path)):
        raise UsageError(f"load needs a file path, not {type(path).__name__}")
    with open_input(str(path)) as inp:
        fmt = check_format(inp.file, (MODEL, DATASET), inp.name)
        if fmt == MODEL:
            return Model(model_from_file(inp.file, inp.name))

        return with_provenance(read_dataset_group(inp.file, inp.name), read_provenance(inp.file))


__all__ = ["sample", "from_arrays", "fit", "load", "next_points", "Model", "LipfitError", "UsageError"]
