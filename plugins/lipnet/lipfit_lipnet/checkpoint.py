"""Trainer state in a model file: JSON-safe metadata plus plain arrays, never pickle.

An optimiser's ``state_dict`` is a tree of dicts, lists, tuples, numbers and tensors.  It is
stored as a JSON skeleton in which every tensor is replaced by ``{"tensor": "<key>"}`` and the
tensors as separate arrays, so a file can be read with h5py and ``json.loads`` alone; decoding
builds only dicts, lists, tuples, numbers and tensors.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from lipfit.plugin import LipfitError

from .training import State

OPTIM = "optim."


def encode_tree(tree: Any, arrays: dict[str, np.ndarray], prefix: str = OPTIM) -> Any:
    """The JSON skeleton of ``tree``; its tensors are added to ``arrays`` under ``prefix<k>``."""
    if isinstance(tree, torch.Tensor):
        key = f"{prefix}{len(arrays)}"
        arrays[key] = tree.detach().cpu().numpy().copy()
        return {"tensor": key}
    if isinstance(tree, dict):
        return {"dict": [[k, encode_tree(v, arrays, prefix)] for k, v in tree.items()]}
    if isinstance(tree, (list, tuple)):
        return {"list": [encode_tree(v, arrays, prefix) for v in tree], "tuple": isinstance(tree, tuple)}
    if tree is None or isinstance(tree, (bool, int, float, str)):
        return {"value": tree}
    raise TypeError(f"cannot store a {type(tree).__name__} in a checkpoint")


def decode_tree(node: Any, arrays: dict[str, np.ndarray], device: torch.device) -> Any:
    """Inverse of :func:`encode_tree`; anything but the four node kinds is refused."""
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise LipfitError("checkpoint: malformed optimiser state")
    if "tensor" in node:
        key = node["tensor"]
        if not isinstance(key, str) or key not in arrays:
            raise LipfitError(f"checkpoint: optimiser tensor {key!r} is missing")
        return torch.as_tensor(np.asarray(arrays[key])).to(device)
    if "dict" in node:
        return {k: decode_tree(v, arrays, device) for k, v in node["dict"]}
    if "list" in node:
        items = [decode_tree(v, arrays, device) for v in node["list"]]
        return tuple(items) if node.get("tuple") else items
    if "value" in node and (node["value"] is None or isinstance(node["value"], (bool, int, float, str))):
        return node["value"]
    raise LipfitError("checkpoint: malformed optimiser state")


def save_state(st: State, with_optimizer: bool) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(metadata for the model's config, arrays for its parameters) describing ``st``."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {
        "mu": st.mu, "lam_eta": st.lam_eta, "outer_done": st.outer_done, "inner_done": st.inner_done,
        "prev_worst": st.prev_worst if math.isfinite(st.prev_worst) else None, "step": st.step,
        "finished": list(st.finished), "phase_steps": dict(st.phase_steps), "optimizer": None,
    }
    if st.lam is not None:
        arrays["lam"] = st.lam.detach().cpu().numpy()
    if with_optimizer and st.optim is not None:
        meta["optimizer"] = {"phase": st.optim_phase, "state": encode_tree(st.optim.state_dict(), arrays)}
    return meta, arrays


def load_state(meta: dict[str, Any], arrays: dict[str, np.ndarray], history: dict[str, Any],
               device: torch.device) -> State:
    """The :class:`State` a checkpoint describes (the optimiser state is loaded when its phase
    starts again)."""
    try:
        st = State(
            mu=float(meta.get("mu", 0.0)), lam_eta=float(meta.get("lam_eta", 0.0)),
            outer_done=int(meta.get("outer_done", 0)), inner_done=int(meta.get("inner_done", 0)),
            prev_worst=math.inf if meta.get("prev_worst") is None else float(meta["prev_worst"]),
            step=int(meta.get("step", 0)), finished=[str(v) for v in meta.get("finished", [])],
            phase_steps={str(k): int(v) for k, v in dict(meta.get("phase_steps", {})).items()},
            history={k: list(np.asarray(v, dtype=float)) for k, v in history.items()},
        )
    except (TypeError, ValueError, AttributeError) as exc:
        raise LipfitError(f"checkpoint: malformed trainer state ({exc})") from exc
    if "lam" in arrays:
        st.lam = torch.as_tensor(np.asarray(arrays["lam"]), dtype=torch.float64, device=device)
    opt = meta.get("optimizer")
    if opt is not None:
        if not isinstance(opt, dict) or not isinstance(opt.get("phase"), str):
            raise LipfitError("checkpoint: malformed optimiser state")
        # on the CPU: the optimiser moves its state to the parameters' device when it loads it
        st.saved_optim = (opt["phase"], decode_tree(opt["state"], arrays, torch.device("cpu")))
    return st
