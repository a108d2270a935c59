"""`lipfit export`: a model as a plain torch module or an ONNX graph, certificate included.

The backend turns its predictor into a :class:`~lipfit.exact.graph.Graph` (``export_graph``) and
recomputes the Lipschitz certificate from the graph's own arrays (``certify_graph``); the export
is refused unless that certificate agrees with the model's to 1e-12 relative.  Before anything
is written, the exported function is evaluated (torch: the module; ONNX: onnxruntime on the
serialised graph) at check points — the training inputs, uniform points of D and points around
it — and must agree with the model's predictions to the format's tolerance (1e-12 torch, 1e-9
ONNX, relative to max(1, |y|)).  The file is written atomically.  Formats are a registry
(:data:`FORMATS`); what each file holds is in docs/file-format.md.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lipfit._version import __version__
from lipfit.document import Document
from lipfit.errors import LipfitError, UsageError, unknown_choice
from lipfit.files.atomic import atomic_path
from lipfit.files.hdf5 import json_safe
from lipfit.files.provenance import make_provenance
from lipfit.fitting.backend import load_predictor
from lipfit.fitting.certificates import best_certificate

EXPORT_FORMAT = "lipfit.export"
EXPORT_VERSION = "1.0"
METADATA = "lipfit.json"  # the torch archive's extra file holding the metadata


@dataclass(frozen=True)
class ExportFormat:
    suffix: str
    tolerance: float
    extra: str  # the optional extra that provides it
    module: str  # the module with write(graph, meta, binary stream) and evaluate_graph(graph, meta, x)

    def load(self):
        from importlib import import_module

        try:
            return import_module(self.module)
        except ImportError as exc:
            raise LipfitError(f"export to this format needs {self.extra} ({exc.name} is not installed)") from None


FORMATS: dict[str, ExportFormat] = {
    # torch lives in the lipnet plugin (the core never imports it)
    "torch": ExportFormat(".pt2", 1e-12, "the lipnet plugin and torch", "lipfit_lipnet.export_torch"),
    "onnx": ExportFormat(".onnx", 1e-9, "the onnx extra: pip install 'lipfit-certified[onnx]'", "lipfit.export.onnx_graph"),
}

CERTIFICATE_RTOL = 1e-12

#: what an export's certificate is a statement about (in its metadata, ``certificate_scope``)
CERTIFICATE_SCOPE = ("the certificate is a Lipschitz bound of the function that the exported float64 arrays "
                     "define in exact arithmetic; a float64 runtime evaluates it to rounding; a float32 (or "
                     "lower-precision) runtime evaluates a different function, which it does not cover")

def format_for(path: str, fmt: str | None) -> str:
    if fmt is not None:
        if fmt not in FORMATS:
            raise unknown_choice("format", fmt, FORMATS)
        return fmt
    suffix = Path(path).suffix.lower()
    for name, spec in FORMATS.items():
        if suffix == spec.suffix:
            return name
    raise UsageError(f"cannot tell the format from '{path}': give --format "
                     + "|".join(FORMATS) + " (or name the file " + ", ".join(f"*{f.suffix}" for f in FORMATS.values()) + ")")


def check_points(rec, seed: int = 0, n_uniform: int = 500) -> np.ndarray:
    """Training inputs (at most 500), uniform points of D, and points of the box twice as wide."""
    ds, box = rec.dataset, rec.dataset.box
    rng = np.random.default_rng(seed)
    train = ds.x[rng.permutation(ds.n_points)[:500]]
    inside = box.lo + rng.random((n_uniform, box.dim)) * box.widths
    around = box.lo - box.widths / 2 + rng.random((n_uniform // 5, box.dim)) * 2 * box.widths
    return np.vstack([train, inside, around])


def agreement(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(1, max |b|): the measure both tolerances are stated in."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@dataclass(frozen=True)
class Exported(Document):
    """An export written: its ``path`` and ``format``, the Lipschitz bound ``certified_lipschitz``
    recomputed from the exported weights (None when nothing is proven), the ``check`` of the
    exported graph against the model, and the ``metadata`` stored in the file (its JSON)."""

    path: str
    format: str
    certified_lipschitz: float | None
    check: dict[str, Any]
    metadata: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return self.metadata


def export_model(rec, path: str, fmt: str | None = None, inputs: dict[str, str] | None = None) -> Exported:
    """Export a model record to ``path`` (:class:`Exported`: the certificate recomputed from the
    exported weights, the check against the model and the metadata stored in the file)."""

    fmt = format_for(path, fmt)
    spec = FORMATS[fmt]
    writer = spec.load()
    pred = load_predictor(rec)
    graph = pred.export_graph()
    if graph is None:
        raise LipfitError(f"backend '{rec.backend}' cannot export its models (its predictor offers no export_graph)")
    cert = pred.certify_graph(graph)
    model_cert = best_certificate(pred)
    if (cert is None) != (model_cert is None) or (
            cert is not None and abs(cert["value"] - model_cert["value"]) > CERTIFICATE_RTOL * model_cert["value"]):
        raise LipfitError(f"the certificate recomputed from the exported weights ({cert and cert['value']}) "
                          f"does not agree with the model's ({model_cert and model_cert['value']}); not exported")
    pts = check_points(rec)
    reference = pred.predict(pts)
    ds = rec.dataset
    meta: dict[str, Any] = {
        "format": EXPORT_FORMAT, "format_version": EXPORT_VERSION, "export_format": fmt,
        "backend": rec.backend, "method": rec.method, "layer": rec.layer,
        "n_inputs": ds.n_in, "n_outputs": ds.n_out,
        "input_names": list(ds.input_names), "output_names": list(ds.output_names),
        "certified_lipschitz": None if cert is None else cert["value"],
        "certificate_method": None if cert is None else cert["method"],
        "model_certified_lipschitz": None if model_cert is None else model_cert["value"],
        "certificate_scope": CERTIFICATE_SCOPE,
        "lipschitz_data": ds.lipschitz_data, "noise_bound": ds.noise_bound,
        "domain": {"lower": list(ds.box.lower), "upper": list(ds.box.upper), "names": list(ds.box.names),
                   "source": ds.domain_source},
        "dtype": "float64", "lipfit_version": __version__,
    }
    try:
        got = writer.evaluate_graph(graph, json_safe(meta), pts)
    except ImportError as exc:
        raise LipfitError(f"checking the {fmt} export needs {spec.extra} ({exc.name} is not installed)") from None
    diff = agreement(got, reference)
    if not diff <= spec.tolerance:
        raise LipfitError(f"the exported {fmt} graph differs from the model by {diff:.3g} (relative) at its check "
                          f"points, above the {spec.tolerance:g} it must meet; not exported")
    meta["check"] = {"points": int(pts.shape[0]), "max_relative_difference": diff, "tolerance": spec.tolerance,
                     "against": "lipfit predict of the model"}
    meta["provenance"] = {"model": rec.provenance,
                          "export": make_provenance("export", {"format": fmt}, None, inputs)}
    meta = json_safe(meta)
    out = io.BytesIO()  # serialised in memory, so that a refused write is Python's clean OSError
    writer.write(graph, meta, out)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(out.getbuffer())
    return Exported(path, fmt, meta["certified_lipschitz"], meta["check"], meta)


def read_metadata(path: str) -> dict[str, Any] | None:
    """The metadata of a lipfit export (torch ``.pt2`` archive or ONNX file), or None when
    ``path`` is neither; reads the zip entry or the ONNX protobuf only (nothing is executed)."""
    import zipfile

    if zipfile.is_zipfile(path):
        import json

        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.endswith("/extra/" + METADATA)]
            return json.loads(z.read(names[0]).decode("utf-8")) if names else None
    if Path(path).suffix.lower() == ".onnx":
        return FORMATS["onnx"].load().read_metadata(path)
    return None

