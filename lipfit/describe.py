"""`lipfit info`: a summary of any lipfit file as a plain dict (JSON-ready)."""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from .artifacts import DATASET, MODEL, TRAJECTORIES, check_format, get_attr, open_input, read_dataset_group, read_provenance
from .dataset import Dataset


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
        "noise_bound": ds.noise_bound,
        "generator": ds.generator,
        "design": ds.design,
    }


def describe(path: str | None) -> dict[str, Any]:
    with open_input(path) as inp:
        f, where = inp.file, inp.name
        fmt = check_format(f, (DATASET, MODEL, TRAJECTORIES), where)
        out: dict[str, Any] = {
            "file": where,
            "format": fmt,
            "format_version": get_attr(f, "format_version", str, where),
            "sha256": inp.sha256,
        }
        if fmt == DATASET:
            out["dataset"] = dataset_summary(read_dataset_group(f, where))
        elif fmt == MODEL:
            from .model import model_from_file

            rec = model_from_file(f, where)
            out["model"] = {
                "backend": rec.backend,
                "method": rec.method,
                "layer": rec.layer,
                "status": rec.status,
                "config": rec.config,
                "certificate": {
                    "lipschitz_upper": rec.certificate.upper,
                    "method": rec.certificate.method,
                    "domain": rec.certificate.domain,
                },
                "n_parameters": int(sum(np.asarray(v).size for v in rec.parameters.values())),
                "history_length": int(max((len(v) for v in rec.history.values()), default=0)),
            }
            out["dataset"] = dataset_summary(rec.dataset)
        else:
            out["trajectories"] = {
                k: (f.attrs[k].item() if hasattr(f.attrs[k], "item") else f.attrs[k])
                for k in f.attrs
                if k not in ("format", "format_version") and np.ndim(f.attrs[k]) == 0
            }
            out["trajectories"]["datasets"] = {
                k: list(v.shape) for k, v in f.items() if isinstance(v, h5py.Dataset)
            }
        out["provenance"] = read_provenance(f)
        return out
