"""What a backend plugin imports: the one public module for writing a backend.

A backend subclasses :class:`Backend` (class attributes ``name``, ``version``, ``methods``;
methods ``fit(dataset, method, options, progress) -> ModelRecord`` and ``load(record) ->
Predictor``) and its models subclass :class:`Predictor` (``predict(x)``,
``certified_lipschitz``).  Every other hook — ``layers``, ``Options``, ``tuning``, ``metrics``,
``per_sample_eps``, ``setup_label``; a predictor's ``jacobian``, ``evaluation_error``,
``certificates``, ``band_bound``, ``export_graph``, ``certify_graph`` — has a default in the base
class, so a backend overrides only what it offers.  A backend that misses a required member is
refused when it is loaded, naming it.  The guide, with a complete backend: ``docs/plugins.md``.

The proof helpers (:mod:`lipfit.exact.rigor`: unit round-off, gamma_k, proven norms and
eigenvalue bounds, positive definiteness), the model graph and its proven evaluation error,
the exact envelopes and L_data are re-exported here so a backend never imports lipfit's
internal modules: those may move between releases, this module's names do not.
"""

from __future__ import annotations

from lipfit.bounds.curvature_exact import exact_curvature_lower
from lipfit.data.dataset import Dataset
from lipfit.data.lipdata import lipschitz_data
from lipfit.data.tolerant import gap_ratio, tolerant_lower_bound
from lipfit.data.sampling import draw_seed
from lipfit.errors import LipfitError, LipfitWarning, UsageError, unknown_choice
from lipfit.exact.cones import ConeEnvelope
from lipfit.exact.forward_error import graph_evaluation_error
from lipfit.exact.graph import Graph, Op, activation, affine
from lipfit.exact.rigor import (
                                UNIT_ROUNDOFF,
                                eigenvalue_upper,
                                gamma,
                                inflate,
                                inflate_array,
                                positive_definite,
                                product_error,
                                spectral_norm_upper,
)
from lipfit.export.stage import METADATA as EXPORT_METADATA
from lipfit.fitting.sdk import Backend, FitOptions, Predictor, Progress, Tuning, option
from lipfit.fitting.options import data_factor
from lipfit.fitting.options import help_for as option_help
from lipfit.fitting.record import Certificate, ModelRecord, read_model
from lipfit.metric import EUCLIDEAN, Metric
from lipfit.runtime.interrupt import check_interrupt

__all__ = [
    "Backend", "FitOptions", "option", "option_help", "Predictor", "Progress", "Tuning", "data_factor",
    "ModelRecord", "Certificate", "read_model", "Dataset",
    "EUCLIDEAN", "Metric", "lipschitz_data", "tolerant_lower_bound", "gap_ratio", "draw_seed", "LipfitError", "LipfitWarning", "UsageError",
    "unknown_choice", "ConeEnvelope", "graph_evaluation_error", "Graph", "Op", "activation", "affine",
    "UNIT_ROUNDOFF", "eigenvalue_upper", "gamma", "inflate", "inflate_array", "positive_definite", "product_error",
    "spectral_norm_upper", "EXPORT_METADATA", "check_interrupt", "exact_curvature_lower",
]
