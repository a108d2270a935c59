"""The typed results of ``lipfit bound``: the model's bound report and the sample-size plans.

Each is a :class:`~lipfit.document.Document`: typed fields for what a caller reads, and
``to_json()`` for the design contract's keys (the instance also reads as that mapping).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lipfit.document import Document


@dataclass(frozen=True)
class CoveringPlan(Document):
    """A covering radius that holds with probability >= 1 - ``delta`` over the draw of ``n``
    i.i.d. uniform points of the box (the grid union bound; ``grid``: cells per axis)."""

    delta: float
    n: int
    covering_radius: float
    grid: list[int]

    def to_json(self) -> dict[str, Any]:
        return {"delta": self.delta, "n_uniform": self.n, "covering_radius": self.covering_radius,
                "grid": list(self.grid)}


@dataclass(frozen=True)
class SamplePlan(Document):
    """The least uniform sample size ``n`` whose probable covering radius keeps
    ``c * covering_radius`` within the budget asked (with probability >= 1 - ``delta``)."""

    n: int
    covering_radius: float
    grid: list[int]
    delta: float

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "covering_radius": self.covering_radius, "grid": list(self.grid), "delta": self.delta}


@dataclass(frozen=True)
class BoundReport(Document):
    """The ``bound --json`` document of a model.

    ``sup_error_bound`` is Corollary 1's bound on sup_D ||g - f|| and ``sup_error_bound_best``
    the least of the certified sup bounds computed (both None when the model has no certified
    l_f); ``certified`` is true only when every assumption the bounds list holds, and
    ``reason`` says why not otherwise.  ``sections`` holds the rest of the document under its
    contract keys (covering radius, the tight and data-driven bounds, assumptions,
    ``probability``, ``simulation``, ``check``, and ``plan``/``second_order``/``l_g_lower``
    when asked)."""

    l_f: float | None
    l_f_method: str | None
    generator: dict[str, Any]
    metric: dict[str, Any]
    noise: float
    noise_source: str
    train_residual: float
    certified: bool
    sup_error_bound: float | None
    sup_error_bound_best: float | None = None
    reason: str | None = None
    sections: dict[str, Any] = field(default_factory=dict)

    @property
    def l_g(self) -> float:
        """The truth's Lipschitz constant the bounds use (in the model's metric)."""
        return self.generator["l_g"]

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"l_f": self.l_f, "l_f_method": self.l_f_method, **self.generator,
                               "metric": self.metric, "noise": self.noise, "noise_source": self.noise_source,
                               "train_residual": self.train_residual, "certified": self.certified,
                               "sup_error_bound": self.sup_error_bound}
        if self.sup_error_bound_best is not None:
            out["sup_error_bound_best"] = self.sup_error_bound_best
        if self.reason is not None:
            out["reason"] = self.reason
        return {**out, **self.sections}
