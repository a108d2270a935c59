"""`certify`: certified upper bounds, empirical lower bounds and fit metrics for one model.

The certified upper bound is the smallest of the bounds the model proves about itself: the
backend's own (``Predictor.certified_lipschitz``, e.g. eta for a LipNet, L for an exact
extension) and any extra global bounds it offers (``Predictor.certificates()``, e.g. LipSDP for a
plain MLP).  Each is global (valid on all of R^n).  The empirical lower bound is an estimate on
the domain D (:mod:`lipfit.certify.empirical`).  No number is called certified unless it is proven.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lipfit.certify.empirical import empirical_lipschitz, summary
from lipfit.certify.metrics import fit_metrics
from lipfit.certify.truth import check_bound, true_function
from lipfit.data.dataset import Dataset, read_dataset
from lipfit.document import Document
from lipfit.errors import LipfitError, unknown_choice
from lipfit.fitting.backend import load_backend, load_predictor
from lipfit.fitting.certificates import certified_bounds
from lipfit.fitting.corrected import ResidualCorrected
from lipfit.fitting.record import ModelRecord, read_model


@dataclass(frozen=True)
class Effort:
    n_uniform: int = 20000
    n_starts: int = 16
    iters: int = 30


EFFORTS = {"quick": Effort(5000, 8, 15), "normal": Effort(), "thorough": Effort(200000, 64, 100)}


@dataclass(frozen=True)
class CertifyRow(Document):
    """One model's row of ``lipfit certify``: its certified Lipschitz upper bound (the least of
    the bounds it proves, or None), the empirical lower bound (an estimate on D), L_data, and the
    train (and test) errors; ``truth``, with a generator, the observed sup error against it."""

    model: str
    backend: str
    method: str
    layer: str | None
    setup: str
    status: str
    certified_upper: float | None
    empirical_lower: float
    lipschitz_data: float
    metric: dict[str, Any]
    certified_bounds: list[dict[str, Any]]
    empirical: dict[str, Any]
    train: dict[str, Any]
    test: dict[str, Any] | None = None
    truth: dict[str, Any] | None = field(default=None)
    parts: list[dict[str, Any]] | None = None
    """For a model with a residual extension: each part's proven bound (their sum, rounded up,
    is ``certified_upper``)."""
    gradient_certified_upper: float | None = None
    """For a C^{1,1} model: the proven Lipschitz bound of its Jacobian."""

    def to_json(self) -> dict[str, Any]:
        out = {"model": self.model, "backend": self.backend, "method": self.method, "layer": self.layer,
               "setup": self.setup, "status": self.status,
               "lipschitz": {"certified_upper": self.certified_upper, "empirical_lower": self.empirical_lower,
                             "data": self.lipschitz_data, "metric": self.metric["label"],
                             **({} if self.parts is None else {"parts": self.parts}),
                             **({} if self.gradient_certified_upper is None
                                else {"gradient_certified_upper": self.gradient_certified_upper})},
               "metric": self.metric, "certified_bounds": self.certified_bounds, "empirical": self.empirical,
               "train": self.train, "test": self.test}
        return out if self.truth is None else {**out, "truth": self.truth}


def certify_record(rec: ModelRecord, test: Dataset | None = None, *, seed: int = 0,
                   effort: str = "normal", generator: str | None = None) -> CertifyRow:
    """One row of the paper's tables (:class:`CertifyRow`; its JSON keys as in the design contract).

    With ``generator`` (a registered name, ``module:function`` or ``file.py:function``: the true
    function, imported because it was named), ``truth`` holds the largest error against it
    observed on dense uniform points of D and a local search: an observed lower bound on the sup
    error, not a certificate."""
    if effort not in EFFORTS:
        raise unknown_choice("effort", effort, EFFORTS)
    pred = load_predictor(rec)
    ds = rec.dataset
    if test is not None and (test.n_in != ds.n_in or test.n_out != ds.n_out):
        raise LipfitError(f"test set is {test.n_in} -> {test.n_out}, the model is {ds.n_in} -> {ds.n_out}")
    train_pred = pred.predict(ds.x)
    train = fit_metrics(train_pred, ds.y)
    test_m = fit_metrics(pred.predict(test.x), test.y) if test is not None else None
    bounds = certified_bounds(pred)
    upper = min((b["value"] for b in bounds), default=None)
    e = EFFORTS[effort]
    est = empirical_lipschitz(pred, ds.box, [ds.x] + ([test.x] if test is not None else []),
                              seed, e.n_uniform, e.n_starts, e.iters)
    if upper is not None and est.value > upper * (1 + 1e-9):
        raise LipfitError(f"internal inconsistency: empirical {est.value} exceeds certified {upper}")
    truth = None
    if generator is not None:
        system = true_function(generator, None)
        if system.n_in is not None and system.n_in != ds.n_in:
            raise LipfitError(f"generator '{system.name}' takes {system.n_in} inputs, the model {ds.n_in}")
        truth = {"generator": system.name, **check_bound(pred, system, ds.box, seed),
                 "label": "observed on dense uniform points of D and a local search: a lower bound "
                          "on the sup error, not certified"}
    setup = load_backend(rec.backend).setup_label(rec)
    parts = None
    if isinstance(pred, ResidualCorrected):
        setup += " + residual ext."
        parts = [{"part": name, "certified_upper": value} for name, value in pred.parts()]
    return CertifyRow(rec.name, rec.backend, rec.method, rec.layer, setup, rec.status, upper, est.value,
                      ds.lipschitz_data, ds.metric.to_json(), bounds, summary(est), train, test_m, truth, parts,
                      pred.certified_gradient_lipschitz)


def certify_files(models: list[str | None], test: str | None = None, *, seed: int = 0, effort: str = "normal",
                  generator: str | None = None) -> list[CertifyRow]:
    """The `certify` command as a function: one row (:func:`certify_record`) per model file
    (None: stdin), against the ``test`` dataset file if given."""
    test_ds = read_dataset(test)[0] if test else None
    return [certify_record(read_model(path)[0], test_ds, seed=seed, effort=effort, generator=generator) for path in models]
