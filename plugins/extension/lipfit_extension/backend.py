"""The ``extension`` backend: exact minimal-Lipschitz interpolants, no training.

Methods, one class each (:data:`METHODS`): ``mcshane``, ``whitney`` and ``midpoint``
(:mod:`.envelopes`: scalar outputs, or componentwise for vectors) and ``kirszbraun``
(:mod:`.kirszbraun_model`: one Euclidean L-Lipschitz map for vector outputs).  Certificates are
exact: L for scalar outputs and for Kirszbraun; sqrt(sum_k L_k^2) for componentwise vectors in
the Euclidean norm (max_k L_k in the l-inf norm).

Every constant is in the fit's metric on the inputs (the dataset's :class:`Metric`): the cone
envelopes are exact in any weighted l1, l2 or l-inf norm; Kirszbraun's theorem needs a Hilbert
norm, so ``kirszbraun`` takes weighted l2 only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.plugin import (
    Backend,
    Dataset,
    FitOptions,
    LipfitError,
    ModelRecord,
    Progress,
    Tuning,
    UsageError,
    data_factor,
    option,
    option_help,
    unknown_choice,
)

from . import __version__
from .envelopes import McShane, Midpoint, Whitney
from .kirszbraun_model import METRIC_REASON, KirszbraunModel
from .model import ExtensionModel, FitRequest, per_sample_tolerance
from .smooth_model import JET_PROGRAM_MAX, JETS, TRENDS, SmoothModel

OUTPUT_NORMS = ("2", "inf")

#: each method's class: how it fits, and the loaded model
METHODS: dict[str, type[ExtensionModel]] = {"mcshane": McShane, "whitney": Whitney, "midpoint": Midpoint,
                                            "kirszbraun": KirszbraunModel, "smooth": SmoothModel}


@dataclass(frozen=True)
class ExtensionOptions(FitOptions):
    lipschitz: float | str | None = option(option_help("lipschitz"))
    eps: float | str | None = option(option_help("eps"))
    output_norm: str | int | None = option(option_help("output_norm"))
    smoothing_steps: int | None = option("kirszbraun with a tolerance: iterations of the target smoothing (default 600).")
    trend: str | None = option(f"smooth: the trend fitted before the C^{{1,1}} extension of the residuals, one of "
                               f"{', '.join(TRENDS)} (default quadratic with at least twice its terms' points).")
    jet: str | None = option(f"smooth: how the gradients at the data are chosen, one of {', '.join(JETS)}: the "
                             "least-M cone program, or local quadratic fits (no program; a larger certified "
                             f"Lip(grad F)); default program up to {JET_PROGRAM_MAX:,} points, local above.")


class ExtensionBackend(Backend):
    name = "extension"
    version = __version__
    methods = tuple(METHODS)
    metrics = {m: cls.supported_metrics for m, cls in METHODS.items()}
    metric_reasons = {"kirszbraun": METRIC_REASON,
                      "smooth": "Wells' C^{1,1} extension condition holds in Euclidean (Hilbert) norms only"}
    Options = ExtensionOptions
    #: ``--eps data[:F]``: each sample's tolerance is F eps_i (its own noise bound)
    per_sample_eps = True
    #: every first-order method takes --eps auto and --lipschitz auto (smooth: --eps auto), scored
    #: by its own fits; a Kirszbraun tolerance fit smooths its targets iteratively (about 1 s for
    #: 240 points in 3-D at 150 steps, within 1e-4 of the final fit's constant at 600), so it gets
    #: a coarser search, and its least tolerance for a given L has no closed form, so L is
    #: searched through eps
    tuning = {**{m: Tuning(m, lipschitz=True, fold_keeps=("output_norm",))
                 for m in ("mcshane", "whitney", "midpoint")},
              "kirszbraun": Tuning("kirszbraun", lipschitz=True, lipschitz_through_eps=True, grid=7, rounds=1,
                                   per_round=3, fold_options={"smoothing_steps": 150}, fold_keeps=("output_norm",)),
              # smooth: --eps auto only (no --lipschitz), scored by its own fits with the user's
              # trend and jet; a fit is a cone program, so the search is coarse too
              "smooth": Tuning("smooth", grid=7, rounds=1, per_round=3, fold_keeps=("trend", "jet"))}

    def fit(self, ds: Dataset, method: str, options: ExtensionOptions, progress: Progress) -> ModelRecord:
        if method not in METHODS:
            raise unknown_choice("method", method, self.methods)
        factor = data_factor(options.get("eps"))
        if factor is not None:
            tol: np.ndarray | float = per_sample_tolerance(ds, factor)
            eps = float(np.max(tol))
        else:
            eps = tol = float(options.get("eps", 0.0))
            if not eps >= 0:
                raise UsageError(f"--eps must be >= 0, got {eps}")
        norm = str(options.get("output_norm", "2"))
        if norm not in OUTPUT_NORMS:
            raise unknown_choice("output norm", norm, OUTPUT_NORMS)
        if not np.isfinite(ds.lipschitz_data_upper):
            raise LipfitError("L_data of this dataset is only bracketed with no finite upper end; "
                              "resample without a time limit")
        fitted = METHODS[method].fit_parameters(
            FitRequest(ds, tol, eps, norm, options.get("lipschitz"), options, progress))
        config: dict[str, Any] = {"eps": eps, "output_norm": norm, **({"eps_data": factor} if factor is not None else {}),
                                  **fitted.config}
        return ModelRecord(backend=self.name, method=method, layer=None, config=config,
                           parameters=fitted.parameters, certificate=fitted.certificate, dataset=ds)

    def load(self, rec: ModelRecord) -> ExtensionModel:
        return METHODS[rec.method](rec)


BACKEND = ExtensionBackend()
