"""Boxes D = [a_1, b_1] x ... x [a_n, b_n] with named coordinates, and their YAML form.

A domain file looks like::

    bounds:            # ordered: one entry per input coordinate
      x1: [-2, 2]
      x2: [-10, 10]
    generator: paper   # optional default generator for `lipfit sample`
    noise: 0.0         # optional default noise bound (eps-bar)

Errors name the offending key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lipfit.errors import LipfitError, UsageError


@dataclass(frozen=True)
class Box:
    """An axis-aligned box with named coordinates; lower < upper on every axis."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if len(self.lower) != len(self.upper) or len(self.lower) == 0:
            raise LipfitError("domain: lower and upper bounds must have the same, non-zero length")
        names = self.names or tuple(f"x{k + 1}" for k in range(len(self.lower)))
        if len(names) != len(self.lower):
            raise LipfitError(f"domain: {len(names)} names for {len(self.lower)} coordinates")
        if len(set(names)) != len(names):
            raise LipfitError(f"domain: duplicate coordinate names in {list(names)}")
        object.__setattr__(self, "names", tuple(names))
        for name, lo, hi in zip(names, self.lower, self.upper):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise LipfitError(f"domain: bounds of '{name}' must be finite, got [{lo}, {hi}]")
            if not lo < hi:
                raise LipfitError(
                    f"domain: bounds of '{name}' must satisfy lower < upper, got [{lo}, {hi}]"
                )

    @property
    def dim(self) -> int:
        return len(self.lower)

    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self.lower, dtype=np.float64)

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.upper, dtype=np.float64)

    @property
    def widths(self) -> np.ndarray:
        return self.hi - self.lo

    def contains(self, x: np.ndarray, atol: float = 0.0) -> np.ndarray:
        """Boolean mask of the rows of ``x`` inside the box (closed, widened by ``atol``)."""
        x = np.atleast_2d(x)
        return np.all((x >= self.lo - atol) & (x <= self.hi + atol), axis=1)

    def vertices(self) -> np.ndarray:
        """The 2**n corners, as a (2**n, n) array."""
        grids = np.meshgrid(*[(lo, hi) for lo, hi in zip(self.lower, self.upper)], indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    @classmethod
    def from_arrays(cls, lower: Any, upper: Any, names: Any = ()) -> "Box":
        return cls(tuple(float(v) for v in lower), tuple(float(v) for v in upper), tuple(names))

    @classmethod
    def bounding(cls, x: np.ndarray, names: tuple[str, ...] = ()) -> "Box":
        """The smallest box holding ``x``, widened where a coordinate is constant."""
        lo, hi = x.min(axis=0), x.max(axis=0)
        flat = hi <= lo
        lo = np.where(flat, lo - 0.5, lo)
        hi = np.where(flat, hi + 0.5, hi)
        return cls.from_arrays(lo, hi, names)

    def to_dict(self) -> dict[str, Any]:
        return {"bounds": {n: [lo, hi] for n, lo, hi in zip(self.names, self.lower, self.upper)}}


@dataclass(frozen=True)
class DomainSpec:
    """What a domain YAML file holds: the box and optional sampling defaults."""

    box: Box
    generator: str | None = None
    noise: float | None = None


_KNOWN_KEYS = {"bounds", "generator", "noise"}


def parse_domain(data: Any, source: str = "domain") -> DomainSpec:
    """Validate a parsed YAML document; errors name the key that is wrong."""
    if not isinstance(data, dict):
        raise LipfitError(f"{source}: expected a mapping with key 'bounds', got {type(data).__name__}")
    unknown = set(data) - _KNOWN_KEYS
    if unknown:
        raise LipfitError(
            f"{source}: unknown key '{sorted(map(str, unknown))[0]}'; valid keys: "
            + ", ".join(sorted(_KNOWN_KEYS))
        )
    bounds = data.get("bounds")
    if not isinstance(bounds, dict) or not bounds:
        raise LipfitError(f"{source}: key 'bounds' must be a non-empty mapping name: [lower, upper]")
    names, lower, upper = [], [], []
    for name, pair in bounds.items():
        key = f"bounds.{name}"
        if (
            not isinstance(pair, (list, tuple))
            or len(pair) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)
        ):
            raise LipfitError(f"{source}: key '{key}' must be a list of two numbers [lower, upper]")
        lo, hi = float(pair[0]), float(pair[1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise LipfitError(f"{source}: key '{key}' must be finite, got [{lo}, {hi}]")
        if not lo < hi:
            raise LipfitError(f"{source}: key '{key}' must satisfy lower < upper, got [{lo}, {hi}]")
        names.append(str(name))
        lower.append(lo)
        upper.append(hi)
    generator = data.get("generator")
    if generator is not None and not isinstance(generator, str):
        raise LipfitError(f"{source}: key 'generator' must be a string")
    noise = data.get("noise")
    if noise is not None:
        if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not noise >= 0:
            raise LipfitError(f"{source}: key 'noise' must be a number >= 0")
        noise = float(noise)
    return DomainSpec(Box(tuple(lower), tuple(upper), tuple(names)), generator, noise)


def load_domain(path: str | Path) -> DomainSpec:
    """Read and validate a domain YAML file (safe loader: no code is executed)."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise LipfitError(f"cannot read domain file '{p}': {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "syntax error"
        raise LipfitError(f"{p}: not valid YAML ({first})") from exc
    return parse_domain(data, str(p))


def as_domain_spec(domain: Any) -> str | DomainSpec | None:
    """A domain argument of the Python API: None, a YAML path (kept as a path), a
    :class:`Box`, a :class:`DomainSpec` or a mapping like the YAML file (checked)."""
    if domain is None or isinstance(domain, (str, DomainSpec)):
        return domain
    if isinstance(domain, Path):
        return str(domain)
    if isinstance(domain, Box):
        return DomainSpec(domain)
    if isinstance(domain, dict):
        return parse_domain(domain, "domain")
    raise UsageError(f"domain must be a YAML file path, a lipfit.Box or a mapping, not {type(domain).__name__}")
