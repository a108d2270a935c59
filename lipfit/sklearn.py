"""scikit-learn estimators (the optional extra ``lipfit[sklearn]``).

:class:`LipschitzRegressor` fits any lipfit method — the exact extensions (``mcshane``,
``whitney``, ``midpoint``, ``kirszbraun``), the LipNets (``p1``, ``p2``, ``p3``) and the plain MLP
(``mse``) — through :func:`lipfit.fit`, with the CLI's options as constructor parameters.  It
passes scikit-learn's estimator checks (``tests/test_sklearn.py`` lists any it skips, with the
reason) and works in ``Pipeline`` and ``GridSearchCV``.

After ``fit``: ``model_`` (a :class:`lipfit.Model`), ``certified_lipschitz_`` (a proven global
Lipschitz bound of the fitted function in the inputs it was given — after a scaler in a
pipeline, the scaled ones), ``lipschitz_data_`` (the training data's exact L_data) and
``domain_`` (the box D: ``domain`` if given, else the training inputs' bounding box).
``predict(X, return_bound=True)`` returns ``(y, bound, certified)``, the certified pointwise error
bars of ``lipfit predict --with-bound``; it needs ``lg``, the true function's Lipschitz constant.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

#: constructor parameters passed to lipfit.fit as options (None: the method's default)
_FIT_OPTIONS = ("lipschitz", "eps", "output_norm", "layer", "rho", "width", "depth", "activation", "steps",
                "weight_decay", "seed", "device", "cv")


def _takes_seed(method: str) -> bool:
    from .backend import backend_for_method, load_backend

    return "seed" in load_backend(backend_for_method(method)).options


class LipschitzRegressor(RegressorMixin, BaseEstimator):
    """A Lipschitz-minimal interpolant (or, with ``eps``, a fit within that tolerance) with a
    certified Lipschitz constant.  Multi-output targets are native (vector fields).

    ``method``: mcshane, whitney, midpoint, kirszbraun (exact extensions: no training, the
    certificate is the constant itself), p1, p2, p3 (LipNets, torch) or mse (plain MLP, for
    comparison).  The other parameters are ``lipfit fit``'s options; a parameter the method does
    not take raises the CLI's error naming those it does.  ``noise_bound`` is eps-bar of the
    targets, ``lg`` the true function's Lipschitz constant (for ``return_bound``), ``domain`` the
    box D (a YAML path, a mapping like the YAML file, or a :class:`lipfit.Box`)."""

    def __init__(self, method: str = "midpoint", *, lipschitz: float | str | None = None,
                 eps: float | str | None = None, output_norm: str | None = None, layer: str | None = None,
                 rho: float | None = None, width: int | None = None, depth: int | None = None,
                 activation: str | None = None, steps: int | None = None, weight_decay: float | None = None,
                 seed: int | None = 0, device: str | None = None, cv: int | None = None,
                 domain: Any = None, noise_bound: float | None = None, lg: float | None = None):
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
        self.domain = domain
        self.noise_bound = noise_bound
        self.lg = lg

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    def fit(self, X: Any, y: Any) -> "LipschitzRegressor":
        """Fit on (X, y); y may be (N,) or (N, m)."""
        from .api import fit as lipfit_fit
        from .api import from_arrays

        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        self._y_1d = np.ndim(y) == 1
        ds = from_arrays(X, y, self.domain, self.noise_bound)
        options = {k: getattr(self, k) for k in _FIT_OPTIONS if getattr(self, k) is not None}
        if "auto" not in (options.get("eps"), options.get("lipschitz")) and not _takes_seed(self.method):
            options.pop("seed", None)  # the exact extensions draw nothing at random
        self.model_ = lipfit_fit(ds, self.method, **options)
        self.certified_lipschitz_ = self.model_.certified_lipschitz
        self.lipschitz_data_ = float(ds.lipschitz_data)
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
            y, bound, certified = self.model_.predict(X, return_bound=True, lg=self.lg)
            return self._shape(y), bound, certified
        return self._shape(self.model_.predict(X))

    def _shape(self, y: np.ndarray) -> np.ndarray:
        return y[:, 0] if self._y_1d else y
