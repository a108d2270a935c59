"""The base classes a backend plugin implements: :class:`Backend` and :class:`Predictor`.

A backend subclasses :class:`Backend`, sets the class attributes ``name``, ``version`` and
``methods`` and implements ``fit`` and ``load``; its ``load`` returns a subclass of
:class:`Predictor` implementing ``predict`` and ``certified_lipschitz``.  Everything else is an
optional hook with a default here, which the core calls as a method: a backend overrides what it
offers and inherits "not offered" for the rest.  A backend missing a required method or attribute
is refused when it is loaded, with the missing name (:func:`check_backend`).

Guarantees the core relies on (and a backend must keep):

* ``certified_lipschitz`` is a proven global upper bound on the Lipschitz constant of the
  exact-arithmetic function the model describes, in the model's input metric (``metric``) and the
  Euclidean norm on outputs, or None;
* ``evaluation_error(lo, hi)`` is a proven bound on the float evaluation error of ``predict`` over
  the box, or None (then no sup error bound is certified for the model);
* every number in ``certificates()`` and ``band_bound`` is proven, never estimated.
"""

from __future__ import annotations

import inspect
import types
import typing
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from lipfit.errors import LipfitError, UsageError
from lipfit.fitting.options import flag
from lipfit.metric import EUCLIDEAN, Metric

if TYPE_CHECKING:
    from lipfit.data.dataset import Dataset
    from lipfit.exact.graph import Graph
    from lipfit.fitting.record import ModelRecord

Progress = Callable[[dict[str, Any]], None]
"""Called by a backend during a fit with a dict of figures (e.g. {"step": 10, "eta": 4.9})."""


@dataclass(frozen=True)
class Tuning:
    """How ``fit --eps auto`` and ``fit --lipschitz auto`` search one method (a backend declares
    one per method that takes either, in its ``tuning`` mapping; a method without one takes
    neither).

    A candidate value is scored by the K-fold CV MSE of fits of ``eps_scored_by``: the method
    itself, or a fast method of any backend standing in for it (a LipNet's eps is scored by the
    midpoint extension: one fit per candidate and fold would take minutes each).  The search is
    a log grid of ``grid`` values, widened while the best is at its top, then ``rounds``
    refinements of ``per_round`` values between the best one's neighbours (the scoring method's
    own declaration gives the shape); ``fold_options`` are added to every fold fit."""

    eps_scored_by: str | None = None
    """The method whose fits score a tolerance (None: ``--eps auto`` does not apply)."""
    lipschitz: bool = False
    """``--lipschitz auto`` applies (the method takes a Lipschitz constant)."""
    lipschitz_through_eps: bool = False
    """The least tolerance for a given constant has no closed form (Euclidean Kirszbraun):
    ``--lipschitz auto`` searches the same trade-off by eps and reports the constant reached."""
    grid: int = 13
    rounds: int = 2
    per_round: int = 5
    fold_options: dict[str, Any] = field(default_factory=dict)
    fold_keeps: tuple[str, ...] = ()
    """The user's options that every fold fit keeps (the others are the final fit's only)."""


def option(help: str, default: Any = None) -> Any:
    """One field of a backend's :class:`FitOptions`: its help, and None (the default) for "not
    given: the backend's own default applies"."""
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class FitOptions(Mapping[str, Any]):
    """The base of a backend's options: a frozen dataclass whose fields are the fit options it
    takes, each typed, None when not given, with its help in the field's metadata
    (:func:`option`).  The core checks every given option's name and type against it before any
    work and passes ``fit`` an instance.  Read it by attribute (``options.eps``) or as the mapping
    of the options given (``options.get("eps", 0.0)``, ``"rho" in options``, ``dict(options)``)."""

    @classmethod
    def names(cls) -> frozenset[str]:
        return frozenset(f.name for f in fields(cls))

    @classmethod
    def help(cls) -> dict[str, str]:
        return {f.name: f.metadata.get("help", "") for f in fields(cls)}

    @classmethod
    def checked(cls, given: Mapping[str, Any], what: str) -> FitOptions:
        """An instance from ``given`` (name -> value), every name a field and every value of the
        field's type (an int is a float too; a bool is neither); else one :class:`UsageError`
        naming the option, what it must be and, for an unknown name, the valid ones.  ``what``
        names the method for the message."""
        hints = typing.get_type_hints(cls)
        names = sorted(cls.names())
        for key, value in given.items():
            if key not in hints:
                takes = ", ".join(flag(n) for n in names) or "no options"
                raise UsageError(f"option {flag(key)} does not apply to {what}; it takes {takes}")
            if value is not None and not _conforms(value, hints[key]):
                raise UsageError(f"option {flag(key)} of {what} must be {_type_text(hints[key])}, "
                                 f"got {value!r}")
        return cls(**{k: v for k, v in given.items() if v is not None})

    def _given(self) -> dict[str, Any]:
        return {f.name: v for f in fields(self) if (v := getattr(self, f.name)) is not None}

    def __getitem__(self, key: str) -> Any:
        given = self._given()
        if key not in given:
            raise KeyError(key)
        return given[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._given())

    def __len__(self) -> int:
        return len(self._given())


def _conforms(value: Any, hint: Any) -> bool:
    """``value`` is of the annotated type: a class, a union of them (``float | str | None``) or
    ``Any``; an int (not a bool) counts as a float."""
    if hint is Any:
        return True
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return any(_conforms(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if isinstance(value, bool):
        return hint is bool
    if hint is float:
        return isinstance(value, (int, float, np.integer, np.floating))
    if hint is int:
        return isinstance(value, (int, np.integer))
    origin = typing.get_origin(hint)
    return isinstance(value, origin or hint)


def _type_text(hint: Any) -> str:
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return " or ".join(_type_text(h) for h in typing.get_args(hint) if h is not type(None))
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        hint, getattr(hint, "__name__", str(hint)))


class Predictor(ABC):
    """A loaded model: batched evaluation, and what it can prove about itself.

    Required: ``n_in``, ``n_out`` (set them in ``__init__``), :meth:`predict` and
    :attr:`certified_lipschitz`.  The other methods are optional hooks; their defaults say "not
    offered"."""

    n_in: int
    n_out: int
    metric: Metric = EUCLIDEAN
    """The input norm every constant of the model is in (set it for a non-Euclidean fit)."""

    @abstractmethod
    def predict(self, x: np.ndarray) -> np.ndarray:
        """(N, n) float64 -> (N, m) float64."""

    def field(self) -> Callable[[np.ndarray], np.ndarray]:
        """A callable giving :meth:`predict`'s values bit for bit, for many evaluations of the
        unchanged model (an ODE solver's right-hand side); it may form once what every call would
        (the default: ``predict`` itself)."""
        return self.predict

    @property
    @abstractmethod
    def certified_lipschitz(self) -> float | None:
        """A proven global Lipschitz upper bound (in ``metric``; Euclidean on outputs), or None."""

    @property
    def certified_gradient_lipschitz(self) -> float | None:
        """A proven global bound of the Jacobian's Lipschitz constant, ||DF(x) - DF(x')||_op <=
        M ||x - x'|| (a C^{1,1} model's; in ``metric``), or None (the default)."""
        return None

    def jacobian(self, x: np.ndarray) -> np.ndarray | None:
        """(N, m, n) Jacobians at the rows of x, or None (the default: ``certify`` then uses
        finite differences for its estimates)."""
        return None

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """A proven bound on sup over [lo, hi] of ||predict(x) - f(x)||_2, f the exact-arithmetic
        function the certificate describes, or None (the default: no certified sup error bound
        for this model, since its delivered values are not known to be close to f)."""
        return None

    def certificates(self) -> list[dict[str, Any]]:
        """Extra proven global Lipschitz bounds ({"value", "method"}), beside
        :attr:`certified_lipschitz` (default: none)."""
        return []

    def band_bound(self, x: np.ndarray, l_g: float) -> np.ndarray | None:
        """A certified bound on ||predict(x) - g(x)|| per row for every l_g-Lipschitz g fitting the
        data, tighter than the core's data bound, or None (the default)."""
        return None

    def export_graph(self) -> Graph | None:
        """The model as a :class:`~lipfit.exact.graph.Graph` for ``lipfit export``, or None (the
        default: not exportable).  Raise :class:`LipfitError` to say why a model cannot be."""
        return None

    def certify_graph(self, graph: Graph) -> dict[str, Any] | None:
        """A proven Lipschitz bound ({"value", "method"}) of an exported graph, re-derived from the
        graph's own arrays; None when there is none (the default)."""
        return None


class Backend(ABC):
    """A fitting backend.

    Required: the class attributes ``name``, ``version`` and ``methods`` (the first is the default
    when only ``--backend`` is given), and :meth:`fit` and :meth:`load`.  Optional class attributes
    (defaults: none): ``layers``; ``Options``, a :class:`FitOptions` dataclass of the fit options
    it takes besides the method (names from :data:`~lipfit.fitting.options.FIT_OPTIONS` or
    settings of its own; ``options`` is the set of their names); ``tuning``,
    {method: :class:`Tuning`} for ``--eps auto`` / ``--lipschitz auto``; ``metrics``, {method:
    the input metrics it certifies in, of ``l2``, ``l1``, ``linf``} (a method without an entry fits
    in the plain Euclidean norm only) and ``metric_reasons``, {method: why not the others};
    ``per_sample_eps``, whether it takes ``--eps data[:F]``.  Optional method:
    :meth:`setup_label`."""

    name: ClassVar[str]
    version: ClassVar[str]
    methods: ClassVar[tuple[str, ...]]
    layers: ClassVar[tuple[str, ...]] = ()
    Options: ClassVar[type[FitOptions]] = FitOptions
    options: ClassVar[frozenset[str]] = frozenset()
    """The names of ``Options``' fields (set from it)."""
    tuning: ClassVar[Mapping[str, Tuning]] = {}
    metrics: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    metric_reasons: ClassVar[Mapping[str, str]] = {}
    per_sample_eps: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "options" in cls.__dict__:
            raise TypeError(f"{cls.__qualname__}: declare the fit options as an Options dataclass "
                            "(a lipfit.plugin.FitOptions), not as a set of names")
        cls.options = cls.Options.names()

    @abstractmethod
    def fit(self, dataset: Dataset, method: str, options: FitOptions, progress: Progress) -> ModelRecord:
        """Fit ``dataset`` with ``method`` (one of ``methods``; ``options`` an ``Options``
        instance, every given value already checked for its name and type) and return the
        model's record, its certificate proven."""

    @abstractmethod
    def load(self, record: ModelRecord) -> Predictor:
        """Rebuild the model from a record read from a file, re-deriving its certificate from the
        stored parameters (never trusting a stored constant)."""

    def setup_label(self, record: ModelRecord) -> str:
        """The "setup" column of ``certify`` (default: the method, and its tolerance if any)."""
        eps, factor = record.config.get("eps"), record.config.get("eps_data")
        if factor is not None:  # per-sample tolerances (fit --eps data:F)
            return record.method + (" eps=data" if factor == 1 else f" eps=data:{factor:g}")
        return record.method + (f" eps={eps:g}" if eps else "")

    def tuning_for(self, method: str) -> Tuning | None:
        """The :class:`Tuning` declared for ``method``, or None."""
        return self.tuning.get(method)


_REQUIRED: dict[str, Callable[[Any], bool]] = {
    "name": lambda v: isinstance(v, str) and bool(v),
    "version": lambda v: isinstance(v, str),
    "methods": lambda v: isinstance(v, tuple) and bool(v) and all(isinstance(m, str) for m in v),
    "layers": lambda v: isinstance(v, tuple) and all(isinstance(m, str) for m in v),
    "Options": lambda v: isinstance(v, type) and issubclass(v, FitOptions),
}
_SHAPES = {"name": "a non-empty str", "version": "a str", "methods": "a non-empty tuple of str",
           "layers": "a tuple of str", "Options": "a lipfit.plugin.FitOptions dataclass"}


def check_backend(obj: Any, registered_as: str) -> Backend:
    """The backend object registered as ``registered_as`` (a :class:`Backend` subclass or
    instance), instantiated and checked: it subclasses :class:`Backend`, implements ``fit`` and
    ``load``, and its required attributes have the documented types; else one
    :class:`LipfitError` naming what is missing."""
    where = f"backend '{registered_as}'"
    cls = obj if isinstance(obj, type) else type(obj)
    if not issubclass(cls, Backend):
        raise LipfitError(f"{where} ({cls.__module__}.{cls.__qualname__}) does not subclass lipfit.plugin.Backend "
                          "(see docs/plugins.md)")
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise LipfitError(f"{where} lacks required method(s): {missing}")
    for key, ok in _REQUIRED.items():
        if not hasattr(cls, key):
            raise LipfitError(f"{where} lacks required attribute '{key}' ({_SHAPES[key]})")
        if not ok(getattr(cls, key) if isinstance(obj, type) else getattr(obj, key)):
            raise LipfitError(f"{where}: attribute '{key}' should be {_SHAPES[key]}")
    backend = obj() if isinstance(obj, type) else obj
    if backend.name != registered_as:
        raise LipfitError(f"{where} calls itself '{backend.name}'; the two names must agree")
    return backend


def check_predictor(pred: Any, backend: str) -> Predictor:
    """``pred`` if it is a :class:`Predictor`; else a :class:`LipfitError` naming the backend."""
    if not isinstance(pred, Predictor):
        raise LipfitError(f"backend '{backend}' loaded a {type(pred).__qualname__}, which does not subclass "
                          "lipfit.plugin.Predictor (see docs/plugins.md)")
    return pred
