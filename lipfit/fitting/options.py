"""The fit options, declared once: their names, help and where each is offered.

The CLI's ``lipfit fit`` flags take their help from here and pass exactly these names on, the
Python API and the scikit-learn estimator accept the same names, and a backend's ``Options``
dataclass (:class:`~lipfit.fitting.sdk.FitOptions`) declares which of them it takes, with their
types, beside settings of its own (a LipNet's optimiser settings, given in a ``--config`` file).  Which options a *method* takes is the backend's to say.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from lipfit.errors import UsageError, number_or_keyword

#: ``--eps data[:F]``: per-sample tolerances, F times each sample's own noise bound eps_i
EPS_DATA = "data"


def parse_eps(value: Any) -> float | str | None:
    """``--eps``: a number >= 0, ``auto``, or ``data`` / ``data:F`` (F >= 0), returned as
    ``"data:F"``; anything else is a usage error naming the choices."""
    if isinstance(value, str) and value.split(":")[0] == EPS_DATA:
        _, _, factor = value.partition(":")
        try:
            f = float(factor) if factor else 1.0
        except ValueError:
            f = float("nan")
        if not (f >= 0 and f != float("inf")):
            raise UsageError(f"--eps data:F needs a finite factor F >= 0, got '{value}'")
        return f"{EPS_DATA}:{f!r}"
    try:
        return number_or_keyword("eps", value, "auto")
    except UsageError:
        raise UsageError(f"--eps must be a number >= 0, 'auto' or 'data[:F]' (F times each sample's noise "
                         f"bound), got '{value}'") from None


def data_factor(value: Any) -> float | None:
    """F of an ``--eps`` parsed by :func:`parse_eps` as ``data:F``, else None."""
    if isinstance(value, str) and value.startswith(EPS_DATA + ":"):
        return float(value.split(":", 1)[1])
    return None


@dataclass(frozen=True)
class FitOption:
    name: str
    help: str
    cli: bool = True
    """A ``lipfit fit`` flag (``--name-with-dashes``)."""
    estimator: bool = True
    """A parameter of :class:`lipfit.sklearn.LipschitzRegressor`."""

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


FIT_OPTIONS: dict[str, FitOption] = {o.name: o for o in (
    FitOption("layer", "LipNet layer: sandwich, orthogonal, spectral, sll, aol."),
    FitOption("rho", "P2/P3 slack as a fraction of L_data (0.1 = the paper's 0.1 L_data)."),
    FitOption("eps", "Fit within tolerance: ||f(x_i) - y_i|| <= EPS; 'auto': by cross-validation; 'data[:F]': F times each sample's own noise bound (extensions)."),
    FitOption("cv", "Folds of the cross-validation of --eps auto / --lipschitz auto / --input-weights auto (default 5)."),
    FitOption("width", "Hidden width (default 128)."),
    FitOption("depth", "Hidden layers (default 6)."),
    FitOption("activation", "Activation (monotone, slope in [0,1]; default relu, mlp: tanh)."),
    FitOption("steps", "Torch backends: at most this many optimiser steps in the whole fit (its phases share them)."),
    FitOption("weight_decay", "MLP baseline: decoupled weight decay (AdamW); no polish unless asked for."),
    FitOption("lipschitz", "Extension: Lipschitz constant L (>= what --eps needs); 'auto': by cross-validation."),
    FitOption("output_norm", "Extension, componentwise methods: 2 or inf."),
    FitOption("metric", "Norm on the inputs that every Lipschitz number is in: l2 (default), l1 or linf."),
    FitOption("input_weights", "Weights w of the norm ||diag(w) x||: none (default), std (1/standard deviation), "
              "W1,...,Wn, or auto (by cross-validation, --cv K)."),
    FitOption("seed", "Random seed (drawn and recorded if omitted)."),
    FitOption("device", "auto, cpu or cuda (torch backends)."),
    FitOption("resume", "Continue an interrupted or time-limited fit from its model file (same iterates).",
              estimator=False),
    FitOption("residual_extension", "Add the least-Lipschitz extension of the fit's residuals: the model then "
              "interpolates every datum, certified L_model + L_residuals. Given a model file without --method, "
              "extends that model (no refit).", estimator=False),
    FitOption("time_limit", "Torch backends: stop after this many seconds, at the end of a step; the model is "
              "complete, certified and marked time-limited.", estimator=False),
)}

#: options the fit stage itself takes for every method (beside each backend's own)
STAGE_OPTIONS = frozenset({"cv", "metric", "input_weights", "residual_extension"})

#: the options of the CLI's ``fit`` and of the estimator, in declaration order
CLI_OPTIONS = tuple(name for name, o in FIT_OPTIONS.items() if o.cli)
ESTIMATOR_OPTIONS = tuple(name for name, o in FIT_OPTIONS.items() if o.estimator)


def help_for(name: str) -> str:
    return FIT_OPTIONS[name].help


def flag(name: str) -> str:
    """``--name-with-dashes`` (for messages about any option name, declared or not)."""
    return "--" + name.replace("_", "-")

