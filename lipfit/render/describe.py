"""`lipfit info`: a summary of any lipfit file as a plain dict (JSON-ready)."""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from lipfit.data.dataset import Dataset, read_dataset_group
from lipfit.errors import LipfitError
from lipfit.export.stage import read_metadata
from lipfit.files.hdf5 import (
    DATASET,
    MODEL,
    POINTS,
    PREDICTIONS,
    TRAJECTORIES,
    check_format,
    get_attr,
    open_input,
    read_provenance,
)
from lipfit.files.checksum import ATTRIBUTE as CHECKSUMS
from lipfit.files.provenance import sha256_file
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.record import model_from_file


def dataset_summary(ds: Dataset) -> dict[str, Any]:
    exact = ds.lipschitz_data == ds.lipschitz_data_upper
    return {
        "n": ds.n_points,
        "n_inputs": ds.n_in,
        "n_outputs": ds.n_out,
        "input_names": list(ds.input_names),
        "output_names": list(ds.output_names),
        "domain": {"lower": list(ds.box.lower), "upper": list(ds.box.upper), "source": ds.domain_source},
        "lipschitz_data": ds.lipschitz_data,
        "lipschitz_data_exact": bool(exact),
        "lipschitz_data_upper": ds.lipschitz_data_upper if np.isfinite(ds.lipschitz_data_upper) else None,
        "lipschitz_data_pair": list(ds.lipschitz_pair),
        "lipschitz_data_method": ds.lipschitz_method,
        "metric": ds.metric.to_json(),
        "noise_bound": ds.noise_bound,
        "noise_source": ds.noise_source,
        "noise_bounds": None if ds.noise_bounds is None else noise_distribution(ds.noise_bounds),
        "generator": ds.generator,
        "design": ds.design,
    }


def noise_distribution(eps: np.ndarray) -> dict[str, float]:
    """Quantiles of per-sample noise bounds (what ``info`` shows of them)."""
    q = np.quantile(eps, [0.0, 0.1, 0.5, 0.9, 1.0])
    return {"min": float(q[0]), "p10": float(q[1]), "median": float(q[2]), "p90": float(q[3]), "max": float(q[4])}


# the per-step quantities a trainer records; a history key is ``<phase>_<metric>`` or a bare
# metric, whose phase is the augmented Lagrangian's when it has outer iterations
_METRICS = ("max_residual", "violation", "outer", "step", "mse", "loss", "eta", "mu", "time", "stalled")


def _split_key(key: str) -> tuple[str, str]:
    for metric in _METRICS:
        if key == metric:
            return "", metric
        if key.endswith("_" + metric):
            return key[: -len(metric) - 1], metric
    return "", key


def history_summary(history: dict[str, Any]) -> list[dict[str, Any]]:
    """One entry a training phase, in the order the phases ran: its name, how many records it
    has, and the last recorded objective (``loss``), MSE, worst residual and eta (None where the
    phase did not record it).  Phases are told apart by the keys' prefixes (``warm_mse``,
    ``polish_max_residual``...); unprefixed keys are the main phase (``al`` when they hold the
    augmented Lagrangian's outer iterations)."""
    phases: dict[str, dict[str, np.ndarray]] = {}
    for key, values in history.items():
        phase, metric = _split_key(key)
        phases.setdefault(phase, {})[metric] = np.asarray(values, dtype=float)
    out = []
    for phase, metrics in phases.items():
        n = max((v.size for v in metrics.values()), default=0)
        if n == 0:
            continue

        def last(name: str) -> float | None:
            v = metrics.get(name)
            return float(v[-1]) if v is not None and v.size and np.isfinite(v[-1]) else None

        name = phase or ("al" if "outer" in metrics else "main")
        start = float(metrics["time"][0]) if "time" in metrics and metrics["time"].size else float("inf")
        out.append({"phase": name, "records": int(n), "loss": last("loss"), "mse": last("mse"),
                    "max_residual": last("max_residual"), "eta": last("eta"), "_start": start})
    out.sort(key=lambda e: e.pop("_start"))
    return out


def rederived_certificate(rec) -> dict[str, Any]:
    """The model's certificate as its backend re-derives it from the stored parameters on load
    (``lipschitz_upper``; ``rederived`` True), beside the value the file stores (``stored``),
    which nothing checks.  Without the backend installed nothing is re-derived: ``lipschitz_upper``
    is None and ``stored`` the file's unchecked value."""

    out: dict[str, Any] = {"lipschitz_upper": None, "method": rec.certificate.method,
                           "domain": rec.certificate.domain, "stored": rec.certificate.upper,
                           "rederived": False, "note": None}
    try:
        pred = load_predictor(rec)
    except LipfitError as exc:
        out["note"] = f"not re-derived: {exc}"
        return out
    out["lipschitz_upper"] = pred.certified_lipschitz
    out["rederived"] = True
    stored = rec.certificate.upper
    if stored is not None and out["lipschitz_upper"] is not None and stored != out["lipschitz_upper"]:
        out["note"] = f"the file stores {stored:.17g}, which is not what its parameters prove"
    return out


def describe(path: str | None) -> dict[str, Any]:
    if path is not None and path != "-":
        exported = _export_summary(path)
        if exported is not None:
            return exported
    with open_input(path) as inp:
        f, where = inp.file, inp.name
        fmt = check_format(f, (DATASET, MODEL, TRAJECTORIES, PREDICTIONS, POINTS), where)
        out: dict[str, Any] = {
            "file": where,
            "format": fmt,
            "format_version": get_attr(f, "format_version", str, where),
            "sha256": inp.sha256,
            "checksum": inp.checksum.to_json(),
        }
        if fmt == DATASET:
            out["dataset"] = dataset_summary(read_dataset_group(f, where))
        elif fmt == MODEL:
            rec = model_from_file(f, where)
            out["model"] = {
                "backend": rec.backend,
                "method": rec.method,
                "layer": rec.layer,
                "status": rec.status,
                "config": rec.config,
                "certificate": rederived_certificate(rec),
                "n_parameters": int(sum(np.asarray(v).size for v in rec.parameters.values())),
                "history_length": int(max((len(v) for v in rec.history.values()), default=0)),
                "history": history_summary(rec.history),
            }
            out["dataset"] = dataset_summary(rec.dataset)
        else:  # trajectories, predictions, points: what the file holds, from its attributes and shapes
            out[fmt.split(".", 1)[1]] = _contents(f)
        out["provenance"] = read_provenance(f)
        return out


def _contents(f: h5py.File) -> dict[str, Any]:
    out = {k: (f.attrs[k].item() if hasattr(f.attrs[k], "item") else f.attrs[k])
           for k in f.attrs if k not in ("format", "format_version", CHECKSUMS) and np.ndim(f.attrs[k]) == 0}
    out["datasets"] = {k: list(v.shape) for k, v in f.items() if isinstance(v, h5py.Dataset)}
    return out


def _export_summary(path: str) -> dict[str, Any] | None:
    """`info` of a `lipfit export` file (torch archive or ONNX), from its metadata alone."""
    from pathlib import Path


    if not Path(path).is_file():
        return None
    meta = read_metadata(path)
    if meta is None:
        return None
    return {"file": path, "format": meta.get("format", "lipfit.export"), "format_version": meta.get("format_version", ""),
            "sha256": sha256_file(path), "export": {k: v for k, v in meta.items() if k != "provenance"},
            "provenance": (meta.get("provenance") or {}).get("export", {})}
