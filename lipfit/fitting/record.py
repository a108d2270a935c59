"""Model files: what a backend fitted, its certificate, history and its training dataset."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import h5py
import numpy as np

from lipfit.data.dataset import Dataset, read_dataset_group, write_dataset_group
from lipfit.errors import LipfitError
from lipfit.files.hdf5 import (
    DATASET,
    MODEL,
    check_format,
    get_array,
    get_attr,
    get_json,
    open_input,
    put_array,
    read_provenance,
    set_json,
    tag,
    write_output,
    write_provenance,
)


@dataclass(frozen=True)
class Certificate:
    """A proven global Lipschitz upper bound (``upper``), or None when nothing is proven."""

    upper: float | None
    method: str
    domain: str = "global"


@dataclass
class ModelRecord:
    """Everything a model file holds; ``parameters`` are plain arrays, one per tensor."""

    backend: str
    method: str
    layer: str | None
    config: dict[str, Any]
    parameters: dict[str, np.ndarray]
    certificate: Certificate
    dataset: Dataset
    history: dict[str, np.ndarray] = field(default_factory=dict)
    status: str = "complete"
    provenance: dict[str, Any] = field(default_factory=dict)
    name: str = ""
    residual: ModelRecord | None = None
    """The extension of this model's training residuals that is added to its output
    (:mod:`lipfit.fitting.residual`), or None; its dataset holds the residuals."""


RESIDUAL_GROUP = "residual_extension"


def _write_record(g: h5py.Group, rec: ModelRecord) -> None:
    """A record's fields into ``g`` (the file's root, or the group of its residual extension)."""
    g.attrs["backend"] = rec.backend
    g.attrs["method"] = rec.method
    g.attrs["layer"] = rec.layer or ""
    g.attrs["status"] = rec.status
    set_json(g, "config", rec.config)
    c = g.create_group("certificate")
    c.attrs["lipschitz_upper"] = np.nan if rec.certificate.upper is None else rec.certificate.upper
    c.attrs["certified"] = rec.certificate.upper is not None
    c.attrs["method"] = rec.certificate.method
    c.attrs["domain"] = rec.certificate.domain
    p = g.create_group("parameters", track_order=True)
    for k, v in rec.parameters.items():
        put_array(p, k, np.asarray(v))
    h = g.create_group("history", track_order=True)
    for k, v in rec.history.items():
        put_array(h, k, np.asarray(v))
    write_dataset_group(g.create_group("dataset"), rec.dataset)
    write_provenance(g["dataset"], rec.dataset.provenance)
    if rec.residual is not None:
        _write_record(g.create_group(RESIDUAL_GROUP), rec.residual)


def write_model(target: str | None, rec: ModelRecord, prov: dict[str, Any]) -> str:
    def build(f: h5py.File) -> None:
        tag(f, MODEL)
        _write_record(f, rec)
        write_provenance(f, prov)

    return write_output(target, build)


def _group(f: h5py.Group, key: str, where: str) -> h5py.Group:
    g = f.get(key)
    if not isinstance(g, h5py.Group):
        raise LipfitError(f"{where}: missing group '{key}'")
    return g


def read_model(path: str | None) -> tuple[ModelRecord, str]:
    """Read a model file (or stdin); returns the record and the file's sha256."""
    with open_input(path) as inp:
        return model_from_file(inp.file, inp.name), inp.sha256


def read_fit_input(path: str | None) -> tuple[Dataset, ModelRecord | None, str]:
    """What ``lipfit fit`` reads: a dataset file, or a model file (its training dataset, and the
    model itself); returns the dataset, the model (None for a dataset file) and the sha256."""
    with open_input(path) as inp:
        if check_format(inp.file, (DATASET, MODEL), inp.name) == MODEL:
            rec = model_from_file(inp.file, inp.name)
            return rec.dataset, rec, inp.sha256
        return read_dataset_group(inp.file, inp.name), None, inp.sha256


def model_from_file(f: h5py.File, where: str) -> ModelRecord:
    """Read a model from an open HDF5 file; every field is checked."""
    check_format(f, MODEL, where)
    return _read_record(f, where, read_provenance(f))


def _read_record(f: h5py.Group, where: str, provenance: dict[str, Any]) -> ModelRecord:
    c = _group(f, "certificate", where)
    certified = get_attr(c, "certified", bool, where)
    upper = get_attr(c, "lipschitz_upper", float, where)
    if certified and not np.isfinite(upper):
        raise LipfitError(f"{where}: certificate is marked certified but holds no finite bound")
    param_g = _group(f, "parameters", where)
    params = {k: get_array(param_g, k, where) for k in param_g}
    hist_g = f.get("history")
    history = {k: get_array(hist_g, k, where) for k in hist_g} if isinstance(hist_g, h5py.Group) else {}
    config = get_json(f, "config", where)
    if not isinstance(config, dict):
        raise LipfitError(f"{where}: attribute 'config' should be a JSON object")
    rec = ModelRecord(
        backend=get_attr(f, "backend", str, where),
        method=get_attr(f, "method", str, where),
        layer=get_attr(f, "layer", str, where, default="") or None,
        config=config,
        parameters=params,
        certificate=Certificate(
            upper if certified else None,
            get_attr(c, "method", str, where, default=""),
            get_attr(c, "domain", str, where, default="global"),
        ),
        dataset=read_dataset_group(_group(f, "dataset", where), where),
        history=history,
        status=get_attr(f, "status", str, where, default="complete"),
        provenance=provenance,
        name=where,
    )
    residual = f.get(RESIDUAL_GROUP)
    if residual is not None:
        if not isinstance(residual, h5py.Group):
            raise LipfitError(f"{where}: '{RESIDUAL_GROUP}' should be a group")
        rec.residual = _read_record(residual, f"{where}:/{RESIDUAL_GROUP}", {})
        if rec.residual.residual is not None:
            raise LipfitError(f"{where}: a residual extension cannot hold another")
    return rec
