"""Exact interpolation by residual extension: a model plus the least-Lipschitz extension of its
training residuals.

For a model f with a proven Lipschitz bound L_f and data (x_i, y_i), the residuals
r_i = y_i - f(x_i) have an extension E through every (x_i, r_i) whose constant L_r is the least
any function through them can have (in the model's input metric): the midpoint of the McShane and
Whitney envelopes for a scalar output (any metric), the Kirszbraun extension for vector outputs
(Euclidean or weighted Euclidean inputs).  The sum F = f + E passes through every datum, and
Lip(F) <= L_f + L_r, rounded up: that sum is F's certificate, proven whenever the parts' are
(both are re-derived on load).  F's delivered values are f's plus E's, each within its own proven
evaluation error; the float addition is charged too
(:class:`~lipfit.fitting.corrected.ResidualCorrected`).

The extension is a new model kind, never a substitute for the network: ``lipfit certify`` lists
both parts (``lipschitz.parts``).
"""

from __future__ import annotations

from dataclasses import replace

from lipfit.fitting.certificates import best_certificate
from lipfit.data.dataset import make_dataset
from lipfit.errors import LipfitError, UsageError
from lipfit.exact.rigor import inflate
from lipfit.fitting.backend import backend_for_method, load_backend, load_predictor
from lipfit.fitting.record import Certificate, ModelRecord

SCALAR_METHOD = "midpoint"
"""The residuals' extension for one output: exact, least-Lipschitz in any input metric."""
VECTOR_METHOD = "kirszbraun"
"""For several outputs: exact and least-Lipschitz in (weighted) Euclidean input metrics."""


def extension_method(rec: ModelRecord) -> str:
    """The extension method for the residuals of ``rec`` (see the module docstring)."""
    return SCALAR_METHOD if rec.dataset.n_out == 1 else VECTOR_METHOD


def add_residual_extension(rec: ModelRecord) -> ModelRecord:
    """``rec`` plus the least-Lipschitz extension of its training residuals: a model that
    interpolates every training datum, certified L_f + L_r (the parts' proven bounds, summed
    and rounded up).  Refused for a model without a certified Lipschitz bound or one that
    already has a residual extension."""
    if rec.residual is not None:
        raise UsageError("the model already has a residual extension")
    pred = load_predictor(rec)
    best = best_certificate(pred)
    if best is None:
        raise LipfitError(f"--residual-extension needs a model with a certified Lipschitz bound; "
                          f"{rec.backend}/{rec.method} has none, so the sum would have none either")
    ds = rec.dataset
    method = extension_method(rec)
    if method == VECTOR_METHOD and ds.metric.p != 2.0:
        raise UsageError(f"--residual-extension of a {ds.n_out}-output model needs a Euclidean input metric "
                         f"(the Kirszbraun extension); the model's is {ds.metric.label}")
    residuals = ds.y - pred.predict(ds.x)
    res_ds = make_dataset(ds.x, residuals, ds.box, ds.output_names, noise_bound=0.0, metric=ds.metric,
                          design={"residuals_of": f"{rec.backend}/{rec.method}"}, noise_source="given")
    impl = load_backend(backend_for_method(method))
    ext = impl.fit(res_ds, method, impl.Options.checked({}, f"method '{method}'"), lambda info: None)
    l_r = best_certificate(load_predictor(ext))
    assert l_r is not None  # an exact extension always proves its constant
    total = inflate(best["value"] + l_r["value"], 1)
    text = (f"sum of the parts: {rec.backend}/{rec.method} {best['value']:.6g} ({best['method']}) + the residuals' "
            f"{ext.backend}/{ext.method} extension {l_r['value']:.6g}")
    return replace(rec, residual=ext, certificate=Certificate(total, text),
                   config={**rec.config, "residual_extension": ext.method})
