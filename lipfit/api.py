"""The keyword Python API: one function a CLI stage, with the CLI's options as keywords.

    import lipfit
    ds = lipfit.sample("examples/box.yaml", n=500, grid=3, seed=0)
    model = lipfit.fit(ds, method="p1", layer="sandwich")
    y, bar, certified = model.predict(x, return_bound=True, lg=2.0)

Each function calls the same plain function as its command (:func:`lipfit.sampling.sample_stage`,
:func:`lipfit.fitting.plan_fit` / :func:`~lipfit.fitting.fit_stage`), so checks, messages and
numbers are the command line's; errors are :class:`lipfit.errors.LipfitError` (usage errors
:class:`~lipfit.errors.UsageError`) with the one-line message the CLI prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .dataset import Dataset
from .domain import Box, DomainSpec
from .errors import LipfitError, UsageError
from .fitted import Model
from .sampling import SampleRequest


def _domain(domain: Any) -> str | DomainSpec | None:
    if domain is None or isinstance(domain, (str, DomainSpec)):
        return domain
    if isinstance(domain, Path):
        return str(domain)
    if isinstance(domain, Box):
        return DomainSpec(domain)
    if isinstance(domain, dict):
        from .domain import parse_domain

        return parse_domain(domain, "domain")
    raise UsageError(f"domain must be a YAML file path, a lipfit.Box or a mapping, not {type(domain).__name__}")


def sample(domain: Any = None, *, n: int = 0, grid: int | None = None, generator: str | None = None,
           scheme: str = "uniform", noise: float | None = None, seed: int | None = None,
           time_limit: float | None = None, from_file: str | None = None, inputs: str | None = None,
           outputs: str | None = None, scheduler: str | None = None) -> Dataset:
    """``lipfit sample`` as a function: a grid of ``grid`` points per axis and/or ``n`` points of
    ``scheme`` on the domain (a YAML path, a :class:`Box` or a mapping like the YAML file; by
    default the generator's own domain), or measurements imported with ``from_file``.

    A :class:`~lipfit.sampling.SampleRequest` (from :func:`lipfit.plan_sample`) is also accepted
    as the only argument.  The seed used (drawn when None) is in ``ds.provenance["seed"]``."""
    if isinstance(domain, SampleRequest):
        from .sampling import sample as sample_request

        return sample_request(domain)
    from .sampling import sample_stage

    return sample_stage(_domain(domain), generator, grid, n, scheme, noise, seed, from_file, inputs, outputs,
                        time_limit, scheduler).dataset


def from_arrays(x: Any, y: Any, domain: Any = None, noise_bound: float | None = None,
            input_names: tuple[str, ...] | list[str] = (), output_names: tuple[str, ...] | list[str] = (),
            generator: str | None = None) -> Dataset:
    """A dataset from arrays (``x`` (N, n), ``y`` (N, m) or (N,)): checked as an imported one,
    identical duplicates merged, L_data computed exactly.  ``domain`` is the box D (a YAML path,
    a :class:`Box` or a mapping); by default the data's bounding box.  ``noise_bound`` is eps-bar
    (None: 0, recorded as assumed, and bounds that rest on it are not certified)."""
    from .dataset import make_dataset, validate_arrays, with_provenance
    from .provenance import make_provenance

    xa, ya = validate_arrays(x, y)
    spec = _domain(domain)
    if isinstance(spec, str):
        from .domain import load_domain

        spec = load_domain(spec)
    names = tuple(input_names)
    if spec is not None:
        box, source = spec.box, "given"
        if names:
            box = Box(box.lower, box.upper, names)
        if noise_bound is None and spec.noise is not None:
            noise_bound = spec.noise
    else:
        box, source = Box.bounding(xa, names), "bounding box of the data"
    ds = make_dataset(xa, ya, box, tuple(output_names), noise_bound, generator, source,
                      design={"arrays": int(xa.shape[0])})
    prov = make_provenance("dataset", {"domain": domain if isinstance(domain, str) else None,
                                       "noise_bound": noise_bound, "generator": generator})
    return with_provenance(ds, prov)


def fit(data: Dataset | str, method: str | None = None, backend: str | None = None,
        options: dict[str, Any] | None = None, progress=None, *, config: str | None = None,
        **kwargs: Any) -> Model:
    """``lipfit fit`` as a function: fit ``data`` (a :class:`Dataset` or a dataset file) with
    ``method`` (default p1); options as keywords, named as the CLI's long options
    (``layer="sandwich"``, ``rho=0.1``, ``eps="auto"``, ``steps=2000``, ``lipschitz=3.0``...),
    or from a YAML ``config`` file (keywords win).  An option the method does not take is a
    :class:`~lipfit.errors.UsageError` naming those it does."""
    from .fitting import fit_stage, plan_fit

    inputs: dict[str, str] = {}
    if isinstance(data, (str, Path)):
        from .artifacts import read_dataset

        ds, digest = read_dataset(str(data))
        inputs[str(data)] = digest
    elif isinstance(data, Dataset):
        ds = data
    else:
        raise UsageError(f"fit needs a lipfit.Dataset or a dataset file, not {type(data).__name__}")
    plan = plan_fit(method, backend, {**(options or {}), **kwargs}, config)
    rec, prov = fit_stage(ds, plan, inputs, progress)
    return Model(rec, prov)


def load(path: str | Path) -> Model | Dataset:
    """Read a lipfit file: a model file gives a :class:`Model`, a dataset file a
    :class:`Dataset`.  Nothing in the file is executed (HDF5 arrays and JSON attributes only)."""
    from .artifacts import DATASET, MODEL, check_format, open_input, read_dataset_group
    from .dataset import with_provenance
    from .model import model_from_file

    if not isinstance(path, (str, Path)):
        raise UsageError(f"load needs a file path, not {type(path).__name__}")
    with open_input(str(path)) as inp:
        fmt = check_format(inp.file, (MODEL, DATASET), inp.name)
        if fmt == MODEL:
            return Model(model_from_file(inp.file, inp.name))
        from .artifacts import read_provenance

        return with_provenance(read_dataset_group(inp.file, inp.name), read_provenance(inp.file))


__all__ = ["sample", "from_arrays", "fit", "load", "Model", "LipfitError", "UsageError"]
