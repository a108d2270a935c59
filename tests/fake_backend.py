"""An in-memory backend for the core's tests: fits in microseconds, needs no torch, and is
registered in-process only (the ``fake_backend`` fixture).

Method ``constant``: the model is the mean of the outputs, a constant map, so its certified
Lipschitz constant is exactly 0 and its evaluation is exact (it returns the stored numbers); with
the option ``certified=False`` it claims no certificate, for the paths a model without one takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lipfit import plugin


class ConstantModel(plugin.Predictor):
    def __init__(self, record: plugin.ModelRecord):
        self.value = np.asarray(record.parameters["value"], dtype=np.float64)
        self.n_in, self.n_out = record.dataset.n_in, self.value.size
        self.metric = record.dataset.metric
        self._certified = 0.0 if record.config.get("certified", True) else None

    @property
    def certified_lipschitz(self) -> float | None:
        return self._certified

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.value, (np.atleast_2d(x).shape[0], self.n_out)).copy()

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.zeros((np.atleast_2d(x).shape[0], self.n_out, self.n_in))

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float:
        return 0.0  # predict returns the stored numbers themselves


class FakeBackend(plugin.Backend):
    name, version, methods = "fake", "1.0", ("constant",)
    metrics = {"constant": ("l2", "l1", "linf")}

    @dataclass(frozen=True)
    class Options(plugin.FitOptions):
        certified: bool | None = plugin.option("Claim the (exact) certificate 0 (default true).")

    def fit(self, dataset, method, options, progress) -> plugin.ModelRecord:
        progress({"stage": "averaging"})
        certified = options.get("certified", True)
        cert = plugin.Certificate(0.0 if certified else None, "a constant map" if certified else "none claimed")
        return plugin.ModelRecord(self.name, method, None, {"certified": certified},
                                  {"value": dataset.y.mean(axis=0)}, cert, dataset)

    def load(self, record: plugin.ModelRecord) -> ConstantModel:
        return ConstantModel(record)
