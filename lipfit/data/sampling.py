"""Sampling designs on a box and the `sample` stage.

Designs (a registry: name -> function(box, n, rng, existing) -> (n, dim) points):

* ``uniform`` — i.i.d. uniform (the paper's setting and Theorem 3's assumption);
* ``sobol``, ``halton`` — scrambled low-discrepancy sequences (scipy.stats.qmc);
* ``maximin`` — greedy farthest-point selection from a Sobol candidate pool, continuing from the
  points already chosen (e.g. the grid): each new point is the candidate farthest from all
  chosen ones, which shrinks the covering radius that the paper's error bound grows with.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lipfit.data.dataset import Dataset, make_dataset, validate_arrays, with_provenance
from lipfit.data.importing import import_measurements
from lipfit.domain import Box, DomainSpec, load_domain
from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.files.provenance import make_provenance, sha256_file
from lipfit.systems.registry import System, evaluate, resolve_generator

Design = Callable[[Box, int, np.random.Generator, np.ndarray], np.ndarray]

#: refuse requests whose arrays would need more than this many bytes
MAX_BYTES = 8 * 2**30


def _uniform(box: Box, n: int, rng: np.random.Generator, existing: np.ndarray) -> np.ndarray:
    return box.lo + rng.random((n, box.dim)) * box.widths


def _qmc(engine: str) -> Design:
    def design(box: Box, n: int, rng: np.random.Generator, existing: np.ndarray) -> np.ndarray:
        from scipy.stats import qmc

        cls = qmc.Sobol if engine == "sobol" else qmc.Halton
        sampler = cls(d=box.dim, scramble=True, rng=rng) if _has_rng_kw() else cls(d=box.dim, scramble=True, seed=rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Sobol balance warning for n != 2^k
            u = sampler.random(n)
        return box.lo + u * box.widths

    return design


def _has_rng_kw() -> bool:
    import inspect

    from scipy.stats import qmc

    return "rng" in inspect.signature(qmc.Sobol.__init__).parameters


def _maximin(box: Box, n: int, rng: np.random.Generator, existing: np.ndarray) -> np.ndarray:
    pool_size = int(min(max(30 * n, 4096), 400_000))
    pool = _qmc("sobol")(box, pool_size, rng, existing)
    chosen = np.empty((n, box.dim))
    start = 0
    if existing.size:
        from scipy.spatial import cKDTree

        dmin = cKDTree(existing).query(pool)[0]
    else:  # start from the candidate nearest the centre
        j0 = int(np.argmin(np.linalg.norm(pool - (box.lo + box.hi) / 2, axis=1)))
        chosen[0] = pool[j0]
        dmin = np.sqrt(((pool - pool[j0]) ** 2).sum(axis=1))
        start = 1
    for k in range(start, n):
        j = int(np.argmax(dmin))
        chosen[k] = pool[j]
        dmin = np.minimum(dmin, np.sqrt(((pool - pool[j]) ** 2).sum(axis=1)))
    return chosen


DESIGNS: dict[str, Design] = {
    "uniform": _uniform,
    "sobol": _qmc("sobol"),
    "halton": _qmc("halton"),
    "maximin": _maximin,
}


def grid_points(box: Box, k: int) -> np.ndarray:
    """K points per axis, endpoints included: K**n points."""
    if k < 2:
        raise UsageError(f"--grid must be at least 2 (points per axis, endpoints included), got {k}")
    axes = [np.linspace(lo, hi, k) for lo, hi in zip(box.lower, box.upper)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def ball_noise(rng: np.random.Generator, n: int, m: int, eps: float) -> np.ndarray:
    """Noise drawn uniformly from the Euclidean ball of radius eps, so ||noise|| <= eps always."""
    direction = rng.normal(size=(n, m))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = eps * rng.random(n) ** (1.0 / m)
    return direction * radius[:, None] * (1 - 1e-12)


@dataclass(frozen=True)
class SampleRequest:
    box: Box
    system: System
    grid: int | None = None
    n: int = 0
    scheme: str = "uniform"
    noise: float = 0.0
    seed: int = 0
    domain_source: str = "given"
    time_limit: float | None = None
    scheduler: str | None = None


def check_size(n_points: int, dim: int, out_dim: int = 1) -> None:
    need = n_points * (dim + out_dim) * 8 * 3
    if need > MAX_BYTES:
        raise LipfitError(
            f"a sample of {n_points:,} points would need about {need / 2**30:.1f} GiB; "
            f"the limit is {MAX_BYTES / 2**30:.0f} GiB"
        )


def sample_inputs(req: SampleRequest) -> np.ndarray:
    """The input points of a request: the grid (if any) then ``n`` points of the scheme."""
    if req.scheme not in DESIGNS:
        raise unknown_choice("scheme", req.scheme, DESIGNS)
    if req.n < 0:
        raise UsageError(f"--n must be >= 0, got {req.n}")
    if req.grid is None and req.n == 0:
        raise UsageError("nothing to sample: give --n N and/or --grid K")
    total = req.n + (req.grid ** req.box.dim if req.grid else 0)
    check_size(total, req.box.dim)
    rng = np.random.default_rng(req.seed)
    parts = [grid_points(req.box, req.grid)] if req.grid else []
    existing = parts[0] if parts else np.empty((0, req.box.dim))
    if req.n:
        parts.append(DESIGNS[req.scheme](req.box, req.n, rng, existing))
    return np.clip(np.concatenate(parts), req.box.lo, req.box.hi)


def sample(req: SampleRequest) -> Dataset:
    """Sample the generator on the box; noisy outputs satisfy ||y - g(x)|| <= noise exactly."""
    if not req.noise >= 0:
        raise UsageError(f"--noise must be >= 0, got {req.noise}")
    x = sample_inputs(req)
    y = evaluate(req.system, x)
    if req.noise > 0:
        noise_rng = np.random.default_rng([req.seed, 1])
        y = y + ball_noise(noise_rng, y.shape[0], y.shape[1], req.noise)
    names = tuple(f"y{k + 1}" for k in range(y.shape[1]))
    design = {"grid": req.grid, "n": req.n, "scheme": req.scheme, "seed": req.seed}
    return make_dataset(x, y, req.box, names, req.noise, req.system.name, req.domain_source, noise_source="sampled",
                        time_limit=req.time_limit, design=design, scheduler=req.scheduler)


def draw_seed(seed: int | None) -> int:
    """The seed to use: the given one, or a fresh one from the OS (recorded in provenance)."""
    if seed is not None:
        if seed < 0:
            raise UsageError(f"--seed must be >= 0, got {seed}")
        return seed
    import secrets

    return secrets.randbits(32)


def plan_sample(
    domain: DomainSpec | None,
    generator: str | None,
    allow_import: bool,
    grid: int | None,
    n: int,
    scheme: str,
    noise: float | None,
    seed: int,
) -> SampleRequest:
    """Combine a domain file, a generator and the options into a request.

    The generator defaults to the domain file's; the domain defaults to the generator's own
    default domain; the noise bound defaults to the domain file's, else 0.
    """

    gen_name = generator or (domain.generator if domain else None)
    if gen_name is None:
        raise UsageError("no generator: give --generator NAME (or set 'generator' in the domain file)")
    system = resolve_generator(gen_name, allow_import=allow_import and generator is not None)
    if domain is not None:
        box, source = domain.box, "domain file"
    elif system.domain is not None:
        box, source = system.domain, f"default domain of '{system.name}'"
    else:
        raise UsageError(f"generator '{gen_name}' has no default domain; give --domain box.yaml")
    if system.n_in is not None and system.n_in != box.dim:
        raise LipfitError(f"generator '{system.name}' takes {system.n_in} inputs but the domain has {box.dim}")
    if n > 50_000 and scheme == "maximin":
        raise UsageError("--scheme maximin is greedy (O(n x pool)); use sobol for more than 50,000 points")
    eps = noise if noise is not None else (domain.noise if domain and domain.noise is not None else 0.0)
    return SampleRequest(box, system, grid, n, scheme, eps, seed, source)


def import_dataset(
    path: str,
    inputs: str | None,
    outputs: str | None,
    domain_path: str | None,
    noise: float | None,
    time_limit: float | None = None,
    scheduler: str | None = None,
) -> tuple[Dataset, str]:
    """A dataset from a user's measurements; the domain is the given box or the data's bounding
    box (the note says which)."""

    imp = import_measurements(path, inputs, outputs)
    spec = load_domain(domain_path) if domain_path else None

    x, y = validate_arrays(imp.x, imp.y)
    if spec is not None:
        box, source = spec.box, "domain file"
        if box.dim != x.shape[1]:
            raise LipfitError(f"the domain has {box.dim} coordinates but the data has {x.shape[1]} inputs")
        if imp.input_names:
            box = Box(box.lower, box.upper, imp.input_names)
    else:
        box, source = Box.bounding(x, imp.input_names), "bounding box of the data"
    eps = noise if noise is not None else (spec.noise if spec and spec.noise is not None else None)
    ds = make_dataset(x, y, box, imp.output_names, eps, None, source, time_limit=time_limit,
                      design={"imported": path}, scheduler=scheduler)
    return ds, f"{imp.note}; domain: {source}"


@dataclass(frozen=True)
class Sampled:
    """What the `sample` stage produced: the dataset (its provenance attached) and a one-line
    note of what was done."""

    dataset: Dataset
    note: str


def sample_stage(
    domain: str | DomainSpec | None = None,
    generator: str | None = None,
    grid: int | None = None,
    n: int = 0,
    scheme: str = "uniform",
    noise: float | None = None,
    seed: int | None = None,
    from_file: str | None = None,
    inputs: str | None = None,
    outputs: str | None = None,
    time_limit: float | None = None,
    scheduler: str | None = None,
) -> Sampled:
    """The whole `sample` command as a function (the CLI and :func:`lipfit.sample` both call it):
    sample a generator on a box, or import measurements with ``from_file``; the options are
    checked as the command line checks them, with the same messages.  ``scheduler``: compute
    L_data on that Dask cluster."""
    from dataclasses import replace


    path = domain if isinstance(domain, str) else None
    options = {"domain": path, "generator": generator, "grid": grid, "n": n, "scheme": scheme,
               "noise": noise, "from": from_file, "inputs": inputs, "outputs": outputs, "time_limit": time_limit}
    if time_limit is not None and not time_limit > 0:
        raise UsageError(f"--time-limit must be > 0 seconds, got {time_limit}")
    if from_file is not None:
        if grid is not None or n:
            raise UsageError("--from imports measurements; it cannot be combined with --grid or --n")
        if domain is not None and path is None:
            raise UsageError("--from takes the domain as a YAML file path")
        ds, how = import_dataset(from_file, inputs, outputs, path, noise, time_limit, scheduler)
        hashes, used_seed = {from_file: sha256_file(from_file)}, None
        note = f"imported {ds.n_points} points from {from_file} ({how})"
    else:
        if inputs or outputs:
            raise UsageError("--inputs/--outputs apply only with --from")
        spec = load_domain(path) if path else domain
        used_seed = draw_seed(seed)
        req = plan_sample(spec, generator, True, grid, n, scheme, noise, used_seed)
        ds = sample(replace(req, time_limit=time_limit, scheduler=scheduler))
        hashes = {path: sha256_file(path)} if path else {}
        parts = ([f"{grid ** req.box.dim} grid"] if grid else []) + ([f"{n} {scheme}"] if n else [])
        note = (f"sampled {ds.n_points} points ({' + '.join(parts)}) of '{req.system.name}' "
                f"on the {req.domain_source}, seed {used_seed}")
    options["seed"] = used_seed
    return Sampled(with_provenance(ds, make_provenance("sample", options, used_seed, hashes)), note)
