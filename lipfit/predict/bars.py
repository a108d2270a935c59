"""Certified error bars around any model's values: `lipfit bars` and :func:`certified_bars`.

The bars of ``predict --with-bound`` use nothing of the model but the values it delivers (the
first-order bars of :func:`lipfit.bounds.data_bound.pointwise_bars` and the second-order bars of
:mod:`lipfit.bounds.second_order`), so they certify someone else's predictions as well: an ONNX
file's, a scikit-learn estimator's, any callable's, or a column of numbers computed elsewhere.
What they assume is the data's: a truth with l_g-Lipschitz outputs (and, for second-order bars,
an M-Lipschitz derivative) within the noise bound of the data; each row's ``certified`` flag says
whether those assumptions are proven or given and the row lies in D.  The values are taken as
delivered (cast to float64): a bar bounds the distance of that float64 value to the truth.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from lipfit.errors import LipfitError, UsageError
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.record import read_fit_input, read_model
from lipfit.predict.stage import Prediction, bars_at, check_points, prepare_bars

#: model files ``bars --model`` reads: an ONNX graph or a lipfit model
MODEL_SUFFIXES = (".onnx", ".h5", ".hdf5")


class ExternalModel:
    """Values from outside lipfit, checked: ``predict(x)`` is an (N, n_out) float64 array of finite
    numbers, or a clear error.  It offers no band of its own (``band_bound`` is None)."""

    def __init__(self, fn: Callable[[np.ndarray], Any], n_out: int, name: str):
        self.fn, self.n_out, self.name = fn, n_out, name

    def predict(self, x: np.ndarray) -> np.ndarray:
        try:
            y = np.asarray(self.fn(x), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise LipfitError(f"{self.name}: its values are not an array of numbers ({exc})") from None
        if y.ndim == 1 and self.n_out == 1:
            y = y[:, None]
        if y.shape != (x.shape[0], self.n_out):
            raise LipfitError(f"{self.name}: gave values of shape {y.shape} at {x.shape[0]} points; the data have "
                              f"{self.n_out} output(s), so ({x.shape[0]}, {self.n_out}) was expected")
        bad = ~np.isfinite(y).all(axis=1)
        if bad.any():
            raise LipfitError(f"{self.name}: non-finite values at {int(bad.sum())} of {x.shape[0]} points")
        return y

    def band_bound(self, x: np.ndarray, l_g: float) -> None:
        return None


def as_model(model: Any, n_out: int) -> ExternalModel:
    """A callable, or an object with ``predict`` (a scikit-learn estimator, a lipfit model), as an
    :class:`ExternalModel`."""
    fn = model.predict if hasattr(model, "predict") else model
    if not callable(fn):
        raise UsageError(f"model: expected a callable or an object with predict(X), got {type(model).__name__}")
    return ExternalModel(fn, n_out, f"model {type(model).__name__}")


def onnx_model(path: str, n_in: int, n_out: int) -> ExternalModel:
    """An ONNX file's graph, run by onnxruntime's CPU kernels (the graph is data: nothing in the
    file is executed as code).  Its first input takes the points (float64 or float32, as the graph
    declares), its first output gives the values."""
    try:
        import onnxruntime as ort
    except ImportError:
        raise UsageError("reading ONNX files needs onnxruntime: pip install 'lipfit-certified[onnx]'") from None
    try:
        runtime = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for unreadable graphs
        raise LipfitError(f"'{path}': not a readable ONNX model ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    inp, out = runtime.get_inputs()[0], runtime.get_outputs()[0]
    dtype = {"tensor(double)": np.float64, "tensor(float)": np.float32}.get(inp.type)
    if dtype is None:
        raise LipfitError(f"'{path}': its input '{inp.name}' is {inp.type}; valid: tensor(double), tensor(float)")
    width = inp.shape[-1] if inp.shape else None
    if isinstance(width, int) and width != n_in:
        raise LipfitError(f"'{path}': the graph takes {width} inputs, the data have {n_in}")

    def run(x: np.ndarray) -> np.ndarray:
        return runtime.run([out.name], {inp.name: np.ascontiguousarray(x, dtype=dtype)})[0]

    return ExternalModel(run, n_out, f"'{path}'")


def model_from_file(path: str, n_in: int, n_out: int) -> Any:
    """``bars --model FILE``: an ONNX graph (:func:`onnx_model`) or a lipfit model file (its
    predictor, with its own envelope band where it has one)."""
    suffix = Path(path).suffix.lower()
    if suffix not in MODEL_SUFFIXES:
        raise UsageError(f"'{path}': unknown model format '{suffix}'; valid: {', '.join(MODEL_SUFFIXES)}")
    if not Path(path).is_file():
        raise LipfitError(f"'{path}': no such file")
    if suffix == ".onnx":
        return onnx_model(path, n_in, n_out)
    rec, _ = read_model(path)
    if (rec.dataset.n_in, rec.dataset.n_out) != (n_in, n_out):
        raise LipfitError(f"'{path}': the model maps {rec.dataset.n_in} inputs to {rec.dataset.n_out} outputs, "
                          f"the data {n_in} to {n_out}")
    return load_predictor(rec)


def certified_bars(data: Any, x: Any, values: Any = None, model: Any = None, *,
                   lg: float | str | tuple[float, ...] | None = None, lg_global: bool = False,
                   hessian_bound: float | str | None = None, hessian_global: bool = False) -> Prediction:
    """Certified bars at the rows of ``x`` around ``values`` (an (N, m) array computed anywhere) or
    around ``model``'s values there (a callable, or anything with ``predict(X)``), from the
    dataset ``data`` (a :class:`~lipfit.data.dataset.Dataset`, or a dataset or model file's path).

    The :class:`~lipfit.predict.stage.Prediction` has the values, each row's bar, whether it is
    certified and the assumptions' labels, as ``predict --with-bound`` gives them; ``lg``,
    ``lg_global``, ``hessian_bound`` and ``hessian_global`` mean what they mean there."""
    if (values is None) == (model is None):
        raise UsageError("give the values or a model (exactly one)")
    ds = data
    if isinstance(data, (str, Path)):
        ds, _, _ = read_fit_input(str(data))
    x = check_points(x, ds.n_in)
    if model is not None:
        ctx = prepare_bars(ds, as_model(model, ds.n_out), lg, lg_global, hessian_bound, hessian_global)
        return bars_at(ctx, x, ctx.pred.predict(x))
    y = ExternalModel(lambda _: values, ds.n_out, "values").predict(x)
    return bars_at(prepare_bars(ds, None, lg, lg_global, hessian_bound, hessian_global), x, y)
