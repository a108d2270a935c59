"""scikit-learn estimators (the optional extra ``lipfit-certified[sklearn]``).

:class:`LipschitzRegressor` fits any lipfit method — the exact extensions (``mcshane``,
``whitney``, ``midpoint``, ``kirszbraun``), the LipNets (``p1``, ``p2``, ``p3``) and the plain MLP
(``mse``) — through :func:`lipfit.fit`, with the CLI's options as constructor parameters.  It
passes scikit-learn's estimator checks (``tests/core/test_sklearn.py`` lists any it skips, with the
reason) and works in ``Pipeline`` and ``GridSearchCV``.

**Units.** ``lg`` (the true function's Lipschitz constant, for ``return_bound``) and
``certified_lipschitz_`` are in the units of the ``X`` this estimator receives.  To standardise
inputs and still state ``lg`` in your own units, let the estimator scale them
(``input_scaling="standard"`` or ``"minmax"``): it fits in scaled coordinates and converts
exactly (``lg`` x max_j s_j inwards, the certificate / min_j s_j outwards, every rounding
charged).  Behind a ``StandardScaler`` in a pipeline the estimator sees only scaled inputs and
cannot know your units: with ``lg_units="auto"`` (the default) training inputs that look
standardised (every column mean 0 and standard deviation 1) make the bars *not certified*, with
a warning; ``lg_units="inputs"`` declares that ``lg`` is already in the scaled units.

**Metrics.** ``metric`` (``"l2"``, ``"l1"``, ``"linf"``) and ``input_weights`` (``"none"``,
``"std"``, ``"auto"`` or one weight per input) choose the norm ||diag(w) x||_p that every constant
is in, as ``lipfit fit --metric --input-weights``; ``GridSearchCV`` can search them.  ``lg`` is
a constant in the Euclidean norm of X (as ``--lg`` everywhere), or a vector of per-input
constants l_j (|g(x) - g(x')| <= sum_j l_j |x_j - x'_j| in the units of X); either is converted
to the metric, rounded up.

After ``fit``: ``model_`` (a :class:`lipfit.Model`, in the scaled coordinates when the estimator
scales), ``certified_lipschitz_`` (a proven global Lipschitz bound of the fitted function of
``X``), ``metric_`` (the :class:`~lipfit.metric.Metric` every constant is in),
``lipschitz_data_`` (the training data's exact L_data, in the fit's coordinates and metric) and
``domain_`` (the box D in the fit's coordinates: ``domain`` if given, else the training inputs'
bounding box).  ``predict(X, return_bound=True)`` returns ``(y, bound, certified)``, the
certified pointwise error bars of ``lipfit predict --with-bound``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from lipfit.api import fit as lipfit_fit
from lipfit.api import from_arrays
from lipfit.domain import Box, as_domain_spec, load_domain
from lipfit.errors import LipfitWarning, unknown_choice
from lipfit.exact.rigor import gamma, inflate
from lipfit.fitting.backend import backend_for_method, load_backend
from lipfit.fitting.options import ESTIMATOR_OPTIONS

#: constructor parameters passed to lipfit.fit as options (None: the method's default)
_FIT_OPTIONS = ESTIMATOR_OPTIONS


#: input_scaling -> (centre, scale) of each column of the training inputs
_SCALINGS = {
    "standard": lambda x: (x.mean(axis=0), x.std(axis=0)),
    "minmax": lambda x: (x.min(axis=0), x.max(axis=0) - x.min(axis=0)),
}
LG_UNITS = ("auto", "inputs")

__all__ = ["LipschitzRegressor", "LG_UNITS"]


def _looks_standardised(x: np.ndarray) -> bool:
    """Every column has mean 0 and standard deviation 1 (to rounding): a StandardScaler's output."""
    if x.shape[0] < 2:
        return False
    mean, std = x.mean(axis=0), x.std(axis=0)
    return bool(np.all(np.abs(mean) <= 1e-8) and np.all(np.abs(std - 1) <= 1e-8))


def _takes_seed(method: str) -> bool:
    return "seed" in load_backend(backend_for_method(method)).options


class LipschitzRegressor(RegressorMixin, BaseEstimator):
    """A Lipschitz-minimal interpolant (or, with ``eps``, a fit within that tolerance) with a
    certified Lipschitz constant.  Multi-output targets are native (vector fields).

    ``method``: mcshane, whitney, midpoint, kirszbraun (exact extensions: no training, the
    certificate is the constant itself), p1, p2, p3 (LipNets, torch) or mse (plain MLP, for
    comparison).  The other parameters are ``lipfit fit``'s options; a parameter the method does
    not take raises the CLI's error naming those it does.  ``noise_bound`` is eps-bar of the
    targets, ``lg`` the true function's Lipschitz constant (for ``return_bound``), ``domain`` the
    box D (a YAML path, a mapping like the YAML file, or a :class:`lipfit.Box`).
    ``hessian_bound`` (M, the Lipschitz constant of the true function's derivative, or
    ``"estimate"``) adds second-order bars where they are tighter (in the units of the inputs
    the estimator receives; not with ``input_scaling``)."""

    def __init__(self, method: str = "midpoint", *, lipschitz: float | str | None = None,
                 eps: float | str | None = None, output_norm: str | None = None, layer: str | None = None,
                 rho: float | None = None, width: int | None = None, depth: int | None = None,
                 activation: str | None = None, steps: int | None = None, weight_decay: float | None = None,
                 seed: int | None = 0, device: str | None = None, cv: int | None = None,
                 metric: str | None = None, input_weights: Any = None,
                 domain: Any = None, noise_bound: float | None = None, lg: Any = None,
                 input_scaling: str | None = None, lg_units: str = "auto",
                 hessian_bound: float | str | None = None):
        self.method = method
        self.lipschitz = lipschitz
        self.eps = eps
        self.output_norm = output_norm
        self.layer = layer
        self.rho = rho
        self.width = width
        self.depth = depth
        self.activation = activation
        self.steps = steps
        self.weight_decay = weight_decay
        self.seed = seed
        self.device = device
        self.cv = cv
        self.metric = metric
        self.input_weights = input_weights
        self.domain = domain
        self.noise_bound = noise_bound
        self.lg = lg
        self.input_scaling = input_scaling
        self.lg_units = lg_units
        self.hessian_bound = hessian_bound

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    def fit(self, X: Any, y: Any) -> "LipschitzRegressor":
        """Fit on (X, y); y may be (N,) or (N, m)."""

        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        self._y_1d = np.ndim(y) == 1
        if self.lg_units not in LG_UNITS:
            raise unknown_choice("lg_units", str(self.lg_units), LG_UNITS)
        if self.input_scaling is None:
            self.scaling_ = None
            ds = from_arrays(X, y, self.domain, self.noise_bound)
        else:
            if self.input_scaling not in _SCALINGS:
                raise unknown_choice("input_scaling", str(self.input_scaling), tuple(_SCALINGS))
            centre, scale = _SCALINGS[self.input_scaling](X)
            self.scaling_ = (centre, np.where(scale > 0, scale, 1.0))
            self._train_x = X
            ds = from_arrays(self._scaled(X), y, self._scaled_domain(), self.noise_bound)
        self._x_looks_scaled = self.input_scaling is None and _looks_standardised(X)
        options = {k: getattr(self, k) for k in _FIT_OPTIONS if getattr(self, k) is not None}
        if isinstance(options.get("input_weights"), (list, tuple, np.ndarray)):
            options["input_weights"] = ",".join(repr(float(v)) for v in np.ravel(options["input_weights"]))
        if ("auto" not in (options.get("eps"), options.get("lipschitz"), options.get("input_weights"))
                and not _takes_seed(self.method)):
            options.pop("seed", None)  # the exact extensions draw nothing at random
        self.model_ = lipfit_fit(ds, self.method, **options)
        self.certified_lipschitz_ = self._lipschitz_in_inputs(self.model_.certified_lipschitz)
        self.lipschitz_data_ = float(self.model_.record.dataset.lipschitz_data)  # in the fit's metric
        self.metric_ = self.model_.record.dataset.metric
        self.domain_ = ds.box
        self.n_outputs_ = ds.n_out
        return self

    def predict(self, X: Any, return_bound: bool = False):
        """Predictions at the rows of X; with ``return_bound=True``, ``(y, bound, certified)``:
        certified error bars of the prediction (given ``lg``; rows outside the domain are not
        certified)."""
        check_is_fitted(self, "model_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        if return_bound:
            if self.lg is None:
                raise ValueError("return_bound=True needs lg, the true function's Lipschitz constant "
                                 "(LipschitzRegressor(..., lg=L))")
            return self._predict_with_bound(X)
        return self._shape(self.model_.predict(self._scaled(X)))

    def _predict_with_bound(self, X: np.ndarray):
        import warnings


        z = self._scaled(X)
        if self.scaling_ is None:
            y, bound, certified = self.model_.predict(z, return_bound=True, lg=self.lg,
                                                      hessian_bound=self.hessian_bound)
        elif self.hessian_bound is not None:
            # the rounding of the scaling moves every datum by up to delta, which the second-order
            # bar would charge once per weight, not once: not offered
            raise ValueError("hessian_bound works on unscaled inputs: leave input_scaling=None (M is then in "
                             "the units of the inputs)")
        else:
            centre, scale = self.scaling_
            per_input = np.ndim(self.lg) > 0
            if per_input:  # sum_j l_j |x_j - x'_j| = sum_j (l_j s_j) |z_j - z'_j|
                lg_z: Any = tuple(np.nextafter(np.asarray(self.lg, dtype=float) * scale * (1 + gamma(1)), np.inf))
                lg_euclid = inflate(float(np.linalg.norm(np.asarray(self.lg, dtype=float))), len(scale) + 2)
            else:
                if not self.model_.record.dataset.metric.euclidean:
                    raise ValueError("with input_scaling and a metric other than plain l2, give lg per input "
                                     "(a vector in the units of X)")
                lg_z = inflate(float(self.lg) * float(scale.max()), 1)  # ||s (z - z')|| <= max s ||z - z'||
                lg_euclid = float(self.lg)
            y, bound, certified = self.model_.predict(z, return_bound=True, lg=lg_z)
            # z = fl((x - c) / s) maps back to c + s z within delta of x (and likewise at the data):
            # g there differs from g(x) by at most lg * delta at the query and at a datum (a per-input
            # l bounds it by ||l||_2 ||delta||_2)
            reach = lambda a: gamma(4) * np.sqrt(((np.abs(a) + np.abs(centre)) ** 2).sum(axis=1))  # noqa: E731
            slack = lg_euclid * (reach(X) + float(reach(self._train_x).max()))
            bound = (bound + slack) * (1 + gamma(2))
        if self._x_looks_scaled and self.lg_units == "auto":
            warnings.warn("the training inputs look standardised (a scaler before this estimator?): lg would be "
                          "taken in those units, not yours, so the bars are not certified; use "
                          "input_scaling='standard' instead of the scaler, or lg_units='inputs' if lg is "
                          "already in the scaled units", LipfitWarning, stacklevel=3)
            certified = np.zeros_like(certified)
        return self._shape(y), bound, certified

    def _scaled(self, X: np.ndarray) -> np.ndarray:
        if getattr(self, "scaling_", None) is None:
            return X
        centre, scale = self.scaling_
        return (X - centre) / scale

    def _scaled_domain(self):
        """The box D in scaled coordinates, rounded outwards so it holds every scaled point of D
        (None: the scaled data's bounding box)."""

        spec = as_domain_spec(self.domain)
        if spec is None:
            return None
        box = (load_domain(spec) if isinstance(spec, str) else spec).box
        centre, scale = self.scaling_
        lo = np.nextafter((np.asarray(box.lower) - centre) / scale, -np.inf)
        hi = np.nextafter((np.asarray(box.upper) - centre) / scale, np.inf)
        return Box(tuple(lo), tuple(hi), tuple(box.names))

    def _lipschitz_in_inputs(self, value: float | None) -> float | None:
        """The fitted function's certificate in the units of X: f(x) = F((x - c) / s) has
        constant at most L_F / min_j s_j."""

        if value is None or getattr(self, "scaling_", None) is None:
            return value
        return inflate(float(value) / float(self.scaling_[1].min()), 1)

    def _shape(self, y: np.ndarray) -> np.ndarray:
        return y[:, 0] if self._y_1d else y
