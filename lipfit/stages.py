"""The record-level functions: what each command calls, on plain records and files.

The object API (:func:`lipfit.sample`, :func:`lipfit.fit`, :class:`lipfit.Model`) is built on
these; use them to work with :class:`~lipfit.fitting.record.ModelRecord` objects and lipfit files
directly.  Each name is defined in the module of its stage (``lipfit.<stage>.<module>``); this
module only gathers them, so it imports every stage when it is first imported.
"""

from __future__ import annotations

from lipfit.bounds.covering import covering_radius, weighted_covering
from lipfit.bounds.report import BoundReport, CoveringPlan, SamplePlan
from lipfit.bounds.stage import BoundRequest, bound_model, plan_samples, pointwise_bound, probable_covering_radius
from lipfit.certify.empirical import empirical_lipschitz
from lipfit.certify.stage import CertifyRow, certify_record
from lipfit.data.dataset import make_dataset, read_dataset, write_dataset
from lipfit.data.lipdata import lipschitz_data, lipschitz_data_reference
from lipfit.data.sampling import SampleRequest, import_dataset, plan_sample
from lipfit.domain import load_domain, parse_domain
from lipfit.dynamics.simulate import simulate as simulate_dynamics
from lipfit.export.stage import Exported, export_model
from lipfit.fitting.backend import discover, load_backend, load_predictor, register_backend, unregister_backend
from lipfit.fitting.record import Certificate, ModelRecord, read_model, write_model
from lipfit.fitting.residual import add_residual_extension
from lipfit.predict.bars import certified_bars
from lipfit.predict.stage import Prediction, predict_with_bound
from lipfit.systems.registry import System, registered_systems, resolve_generator

__all__ = [
    "load_domain", "parse_domain", "System", "resolve_generator", "registered_systems",
    "SampleRequest", "plan_sample", "import_dataset", "make_dataset", "lipschitz_data",
    "lipschitz_data_reference", "read_dataset", "write_dataset", "ModelRecord", "Certificate",
    "read_model", "write_model", "add_residual_extension", "discover", "load_backend", "load_predictor", "register_backend",
    "unregister_backend", "CertifyRow", "certify_record", "empirical_lipschitz", "simulate_dynamics",
    "covering_radius", "weighted_covering", "BoundRequest", "BoundReport", "bound_model", "pointwise_bound",
    "SamplePlan", "plan_samples", "CoveringPlan", "probable_covering_radius", "Prediction", "predict_with_bound",
    "certified_bars", "Exported", "export_model",
]
