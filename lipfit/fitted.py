"""A fitted model as a Python object: what :func:`lipfit.fit` and :func:`lipfit.load` return.

:class:`Model` wraps a :class:`~lipfit.fitting.record.ModelRecord` (exactly what a model file holds) and
calls the same functions as the CLI's stages, so its numbers, checks and messages are theirs:
``predict`` is ``lipfit predict``, ``certify`` is one row of ``lipfit certify --json``, ``bound``
is ``lipfit bound --json``, ``simulate`` is ``lipfit simulate``, ``save`` writes the model file
``lipfit fit -o`` writes, and ``export`` is ``lipfit export``.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from lipfit.bounds.stage import BoundRequest, bound_model
from lipfit.certify.stage import certify_record
from lipfit.data.dataset import Dataset
from lipfit.dynamics.simulate import simulate_model
from lipfit.errors import UsageError
from lipfit.export.stage import export_model
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.certificates import best_certificate
from lipfit.fitting.record import ModelRecord, write_model
from lipfit.fitting.stage import extend_stage
from lipfit.predict.stage import check_points, predict_with_bound


class Model:
    """A fitted model.  ``certified_lipschitz`` is a proven global Lipschitz upper bound of the
    function the stored weights define (None when nothing is proven, e.g. a plain MLP whose
    bounds all failed); ``lipschitz_data`` is the training data's exact L_data."""

    def __init__(self, record: ModelRecord, provenance: dict[str, Any] | None = None):
        self.record = record
        self.provenance = dict(provenance if provenance is not None else record.provenance)

    def __repr__(self) -> str:
        layer = f", layer={self.record.layer!r}" if self.record.layer else ""
        cert = self.certified_lipschitz
        return (f"Model(backend={self.record.backend!r}, method={self.record.method!r}{layer}, "
                f"{self.dataset.n_in} -> {self.dataset.n_out}, certified_lipschitz="
                f"{'None' if cert is None else f'{cert:.6g}'}, status={self.record.status!r})")

    # --- what it is -----------------------------------------------------------------------
    @property
    def backend(self) -> str:
        return self.record.backend

    @property
    def method(self) -> str:
        return self.record.method

    @property
    def dataset(self) -> Dataset:
        return self.record.dataset

    @property
    def status(self) -> str:
        return self.record.status

    @cached_property
    def predictor(self):
        """The backend's predictor (loaded once; its certificate is re-derived from the weights)."""

        return load_predictor(self.record)

    @cached_property
    def certified_lipschitz(self) -> float | None:
        """The least proven global Lipschitz bound (the one ``certify`` reports)."""

        best = best_certificate(self.predictor)
        return None if best is None else float(best["value"])

    @property
    def lipschitz_data(self) -> float:
        return float(self.dataset.lipschitz_data)

    def with_residual_extension(self) -> Model:
        """This model plus the least-Lipschitz extension of its training residuals
        (``lipfit fit MODEL --residual-extension``): it interpolates every training datum and is
        certified the sum of the parts' bounds (:mod:`lipfit.fitting.residual`)."""

        return Model(*extend_stage(self.record, {}))

    # --- the stages -------------------------------------------------------------------------
    def predict(self, x: Any, return_bound: bool = False, lg: float | None = None,
                lg_global: bool = False, hessian_bound: float | str | None = None, hessian_global: bool = False):
        """Outputs at the rows of ``x`` ((N, n) or, for one point, (n,)), as an (N, m) array.

        With ``return_bound=True``: ``(y, bound, certified)``, the pointwise error bar of
        ``lipfit predict --with-bound`` and whether each row's bar is certified (it needs l_g:
        ``lg``, or a generator with a known constant; outside D only with ``lg_global``).
        ``hessian_bound`` (M, the Lipschitz constant of the truth's derivative, or
        ``"estimate"``) adds the second-order bar where it is tighter, inside D (everywhere with
        ``hessian_global``, which declares M valid outside D too)."""

        pts = check_points(x, self.dataset.n_in)
        if not return_bound:
            if lg is not None or lg_global or hessian_bound is not None or hessian_global:
                raise UsageError("lg, lg_global and hessian_bound apply to the error bars: pass return_bound=True")
            return self.predictor.predict(pts)
        res = predict_with_bound(self.record, pts, True, lg, lg_global=lg_global,
                                 hessian_bound=hessian_bound, hessian_global=hessian_global)
        return res.y, res.bound, res.certified_rows

    def certify(self, test: Dataset | None = None, seed: int = 0, effort: str = "normal",
                generator: str | None = None) -> dict[str, Any]:
        """The model's row of ``lipfit certify --json``: certified and empirical Lipschitz bounds,
        train (and ``test``) errors, and with ``generator`` the error against that truth."""

        return certify_record(self.record, test, seed=seed, effort=effort, generator=generator).to_json()

    def bound(self, lg: float | str | None = None, delta: float = 0.05, tolerance: float = 1e-3,
              check: bool = False, gain: float | None = None, t_final: float = 10.0, seed: int = 0,
              generator: str | None = None, target: float | None = None,
              hessian_bound: float | str | None = None) -> dict[str, Any]:
        """The document of ``lipfit bound --json`` (``target``: also plan the uniform sample size
        that guarantees that sup error, as ``--plan --target``; ``hessian_bound``: M, or
        ``"estimate"``, for the ``second_order`` section)."""

        return bound_model(self.record, BoundRequest(lg=lg, delta=delta, tolerance=tolerance, check=check, gain=gain,
                                                     t_final=t_final, seed=seed, generator=generator, target=target,
                                                     hessian_bound=hessian_bound)).to_json()

    def simulate(self, initial: Any = None, n: int | None = None, generator: str | None = None,
                 t_final: float = 10.0, dt: float = 0.01, method: str = "rk4", rtol: float = 1e-6,
                 atol: float = 1e-8, stop_at_boundary: bool = False, seed: int = 0, error_estimate: bool = True):
        """Integrate the learned and the true field (``lipfit simulate``) from ``initial``
        ((B, n) points or a :class:`Dataset`, whose inputs are used), or from ``n`` uniform points
        of D; returns the :class:`~lipfit.dynamics.simulate.Simulation` (``summary()`` is the JSON; its
        ``integration`` has the integration error estimate unless ``error_estimate=False``)."""

        if isinstance(initial, Dataset):
            initial = initial.x
        elif initial is not None:
            initial = check_points(initial, self.dataset.n_in, "initial conditions")
        sim, _ = simulate_model(self.record, generator, initial, n, seed, t_final, dt, method, rtol, atol,
                                stop_at_boundary, error_estimate)
        return sim

    def save(self, path: str) -> str:
        """Write the model file (atomically; the same file ``lipfit fit -o`` writes)."""

        return write_model(path, self.record, self.provenance)

    def export(self, path: str, format: str | None = None) -> dict[str, Any]:
        """``lipfit export``: a plain torch module or an ONNX graph with the certificate
        recomputed from the exported weights; returns the metadata stored with it."""

        return export_model(self.record, path, format).to_json()

    def __call__(self, x: Any) -> np.ndarray:
        return self.predict(x)
