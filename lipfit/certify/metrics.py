"""The paper's fit metrics: MSE = mean_i ||f(x_i) - y_i||^2 and Max = max_i ||f(x_i) - y_i||."""

from __future__ import annotations

from typing import Any

import numpy as np


def fit_metrics(pred: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    err = np.linalg.norm(np.asarray(pred) - np.asarray(y), axis=1)
    return {"n": int(err.size), "mse": float(np.mean(err**2)), "max": float(err.max())}
