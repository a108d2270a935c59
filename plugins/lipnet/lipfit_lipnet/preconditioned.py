"""SOAP, a preconditioned first-order optimiser, for the LipNet's first-order phases.

SOAP (Vyas et al. 2024, "SOAP: Improving and Stabilizing Shampoo using Adam") runs Adam in the
eigenbasis of Shampoo's Kronecker-factored preconditioner, so that every weight matrix's update
sees the curvature between its rows and between its columns.  The implementation is heavyball's
(an optional dependency: ``pip install lipfit-certified-lipnet[train]``), run eagerly: heavyball
compiles its kernels with ``torch.compile`` by default, which costs tens of seconds a process on
a CPU and needs a C++ compiler.  SOAP preconditions matrices only, so the vectors and scalars
(biases, the layers' scales, eta) take Adam at the same learning rate.

The optimiser changes only how the weights are found: every certificate is computed from the
final float64 weights, whatever produced them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import torch

from lipfit.plugin import UsageError

# heavyball's own defaults, except no weight decay (it would pull the weights off the fit)
SOAP_BETAS = (0.9, 0.95)
SOAP_PRECONDITION_FREQUENCY = 2


class Composite(torch.optim.Optimizer):
    """Several optimisers over disjoint parameter groups, stepped as one: the closure runs once
    a step (one forward and backward), then every part steps on the gradients it left.
    ``param_groups`` lists every part's groups, so a learning-rate schedule sets them all;
    ``state_dict``/``load_state_dict`` carry every part's state (``--resume``)."""

    def __init__(self, parts: Sequence[torch.optim.Optimizer]):
        self.parts = list(parts)
        # torch.optim.Optimizer.__init__ is not called: the parts own the groups and the state
        self.defaults: dict[str, Any] = {}
        self.state: dict = {}

    @property
    def param_groups(self) -> list[dict[str, Any]]:  # type: ignore[override]
        return [g for p in self.parts for g in p.param_groups]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self.parts:
            p.zero_grad(set_to_none=set_to_none)

    def step(self, closure: Callable[[], torch.Tensor] | None = None):  # type: ignore[override]
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        with warnings.catch_warnings():
            # heavyball flags a learning rate that changes between steps, which the schedule does
            warnings.filterwarnings("ignore", message="Learning rate changed between steps")
            for p in self.parts:
                p.step()
        return loss

    def state_dict(self) -> dict[str, Any]:
        """Every part's state as plain data (see :func:`_plain`): what a model file can hold."""
        return {"parts": [_plain(p.state_dict()) for p in self.parts]}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        parts = state_dict.get("parts")
        if not isinstance(parts, list) or len(parts) != len(self.parts):
            raise ValueError("the saved state is not a SOAP optimiser's")
        for p, s in zip(self.parts, parts):
            p.load_state_dict(_restored(s, p.state_dict()))


_SET = "set"


def _plain(tree: Any) -> Any:
    """``tree`` with its sets as ``{"set": sorted list}`` and its bytes left out.  heavyball's
    state holds sets (which tensors are initialised) and a pickled preconditioner schedule
    (bytes); a model file never holds pickle, and the schedule is rebuilt from the optimiser's
    constructor arguments, which a resumed fit passes again (:func:`_restored`)."""
    if isinstance(tree, dict):
        return {k: _plain(v) for k, v in tree.items() if not isinstance(v, bytes)}
    if isinstance(tree, set):
        return {_SET: sorted(tree)}
    if isinstance(tree, (list, tuple)):
        return type(tree)(_plain(v) for v in tree)
    return tree


def _restored(tree: Any, live: Any) -> Any:
    """Inverse of :func:`_plain`: sets back, and every left-out bytes value taken from ``live``,
    the state of the freshly built optimiser that is about to load ``tree``."""
    if isinstance(tree, dict):
        if set(tree) == {_SET}:
            return set(tree[_SET])
        out = {k: _restored(v, live.get(k) if isinstance(live, dict) else None) for k, v in tree.items()}
        if isinstance(live, dict):
            out.update({k: v for k, v in live.items() if isinstance(v, bytes)})
        return out
    if isinstance(tree, (list, tuple)):
        return type(tree)(_restored(v, None) for v in tree)
    return tree


def soap(params: Sequence[torch.nn.Parameter], lr: float) -> Composite:
    """SOAP on the matrices of ``params`` and Adam on the rest, both at ``lr`` (the caller's
    schedule sets it each step).  Raises :class:`UsageError` when heavyball is missing."""
    try:
        import heavyball
        import heavyball.utils
    except ImportError as exc:
        raise UsageError("optimizer 'soap' needs heavyball: pip install 'lipfit-certified-lipnet[train]' "
                         "(or choose adam)") from exc
    heavyball.utils.compile_mode = None  # eager: see the module's docstring
    matrices = [p for p in params if p.ndim >= 2]
    rest = [p for p in params if p.ndim < 2]
    parts: list[torch.optim.Optimizer] = []
    if matrices:
        parts.append(heavyball.SOAP(matrices, lr=lr, betas=SOAP_BETAS, weight_decay=0.0,
                                    precondition_frequency=SOAP_PRECONDITION_FREQUENCY,
                                    storage_dtype="float64" if matrices[0].dtype == torch.float64 else "float32"))
    if rest:
        parts.append(torch.optim.Adam(rest, lr=lr))
    return Composite(parts)
