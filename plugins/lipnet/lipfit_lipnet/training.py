"""Training: the paper's P1/P2 (augmented Lagrangian), P3 and the MLP baseline (MSE).

Augmented Lagrangian (Bertsekas 2014) for equality constraints r_i = f(x_i) - y_i = 0 (or,
with a tolerance eps, the inequalities ||r_i||^2 - eps^2 <= 0):

    AL = J + mean_i <lam_i, r_i> + (mu / 2) mean_i ||r_i||^2 + inequality terms,

with J = max(eta, L_data) / L_data for P1 and J = 0 for P2, whose eta is held at eta_max (so
the cap holds by construction).  Each outer iteration minimises AL over the network's parameters
with ``inner`` steps of the inner optimiser, then updates the multipliers (lam += mu r) and grows
mu by ``mu_growth`` when the worst residual did not shrink by ``shrink``.  It stops when the
worst residual is below ``tol`` or after ``outer`` iterations.  P3 and the MLP minimise the mean
squared error directly.

Every phase stops between two whole optimiser steps for Ctrl-C or a spent time limit
(:meth:`State.tick`), so the weights are always those after a complete step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager, nullcontext
from dataclasses import asdict, dataclass, field
from typing import Any

import torch

from lipfit.plugin import LipfitError, UsageError, check_interrupt

from .layers import exact_spectral_norms
from .preconditioned import soap


def _setting(default: Any, help: str) -> Any:
    return field(default=default, metadata={"help": help})


@dataclass
class Settings:
    """Optimisation settings; every field can be set with --config (and steps with --steps)."""

    optimizer: str = _setting("lbfgs", 'inner solver of the AL: lbfgs, adam or soap (P3/MLP: the main phase\'s, adam)')
    warm_optimizer: str = _setting("adam", 'P1/P2: the warm start\'s optimiser, adam or soap')
    lr: float = _setting(5e-3, 'Adam learning rate (cosine schedule to lr_final)')
    lr_final: float = _setting(1e-5, 'Adam learning rate at the end of the cosine schedule')
    outer: int = _setting(15, 'augmented-Lagrangian outer iterations')
    inner: int = _setting(10, 'inner optimiser steps per outer iteration (L-BFGS: 20 evaluations each)')
    mu0: float = _setting(100.0, 'initial penalty')
    mu_growth: float = _setting(2.0, 'factor the penalty grows by when the worst residual did not shrink')
    mu_max: float = _setting(1e4, 'largest penalty')
    shrink: float = _setting(0.7, 'grow mu unless the worst residual shrank by this factor')
    tol: float = _setting(1e-4, 'stop when the worst residual ||f(x_i) - y_i|| is below this')
    eta_init: float = _setting(1.3, 'initial eta as a multiple of L_data (P1, P2)')
    warm_steps: int = _setting(2000, 'P1/P2: Adam steps on the MSE with eta fixed, before the AL')
    polish: int = _setting(300, 'P1/P2/P3/MLP: polish steps with eta fixed, after the main phase')
    polish_method: str = _setting("auto", 'lbfgs, soap, lm (Levenberg-Marquardt, MLP only) or auto (see polish_solver)')
    polish_lr: float = _setting(3e-4, 'a first-order polish\'s (soap) learning rate: linear warm-up, then cosine to lr_final')
    polish_power: float = _setting(8.0, 'L-BFGS polish minimises (mean ||r_i||^p)^(2/p): p = 2 is the MSE, large p the max')
    weight_decay: float = _setting(0.0, "MLP baseline: AdamW's decoupled decay in the Adam phase")
    history_every: int = _setting(50, 'MSE methods: record every this many steps')
    bias_init: str = _setting("data", 'LipNets: "data" puts each unit\'s kink at a training point, "zero" keeps b = 0')
    precision: str = _setting("float64", 'MLP: the arithmetic of the Adam phase (float32 or float64); the rest is float64')
    stop_mse: float = _setting(0.0, 'the Adam phase after the warm start stops once the train MSE is at most this (0: never)')

    @property
    def steps(self) -> int:
        return self.outer * self.inner

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def share_steps(self, steps: int, al: bool, fixed: frozenset[str] = frozenset()) -> None:
        """Make the whole fit take at most ``steps`` optimiser steps.  Its phases are the warm
        start (``warm_steps``, P1/P2 only: ``al``), the main phase (``outer x inner``: the
        augmented Lagrangian, or P3's and the MLP's Adam steps) and the ``polish``.  A phase
        named in ``fixed`` (set explicitly by the user: ``warm_steps``, ``polish``, or ``outer``/
        ``inner`` for the main phase) keeps its budget; the others share what is left in
        proportion to their budgets, the main phase taking at least one step.  An L-BFGS or
        Levenberg-Marquardt step counts as one.  Raises :class:`UsageError` when the fixed
        budgets leave the main phase nothing."""
        budgets = {"warm": self.warm_steps if al else 0, "main": self.outer * self.inner, "polish": self.polish}
        keep = {"warm": "warm_steps" in fixed, "main": bool({"outer", "inner"} & fixed), "polish": "polish" in fixed}
        if sum(budgets.values()) <= steps:
            return
        kept = sum(b for k, b in budgets.items() if keep[k])
        if kept + (0 if keep["main"] else 1) > steps:
            given = ", ".join(f"{k} {budgets[k]}" for k in budgets if keep[k])
            raise UsageError(f"--steps {steps} is less than the phase budgets set explicitly ({given})"
                             + ("" if keep["main"] else " plus one main step"))
        free = [k for k in budgets if not keep[k]]
        left, share = steps - kept, (steps - kept) / max(1, sum(budgets[k] for k in free))
        for k in free:
            if k != "main":
                budgets[k] = min(math.floor(budgets[k] * share), left - (0 if keep["main"] else 1))
                left -= budgets[k]
        if not keep["main"]:
            budgets["main"] = left
        self.inner = min(self.inner, budgets["main"])
        self.outer = max(1, budgets["main"] // self.inner)
        self.polish = budgets["polish"]
        if al:
            self.warm_steps = budgets["warm"]

    def total_steps(self, al: bool) -> int:
        """The most optimiser steps a fit with these settings takes: the warm start (P1/P2 only:
        ``al``; P3 and the MLP have none), the main phase and the polish."""
        return (self.warm_steps if al else 0) + self.outer * self.inner + self.polish

    @classmethod
    def from_options(cls, options: Mapping[str, Any], defaults: dict[str, Any], al: bool = False) -> "Settings":
        """Settings from defaults and options (a config file's values included), each checked
        for its type and range; a bad value is a :class:`UsageError` naming the setting.
        ``steps`` bounds the whole fit (see :meth:`share_steps`; ``al``: P1/P2's phases)."""
        fields = set(cls.__dataclass_fields__)
        values = {**defaults, **{k: v for k, v in options.items() if k in fields}}
        for key, value in values.items():
            values[key] = _checked(key, value)
        s = cls(**values)
        if "steps" in options:
            steps = int(options["steps"])
            if steps < 1:
                raise UsageError(f"--steps must be >= 1, got {steps}")
            s.share_steps(steps, al, frozenset(k for k in ("warm_steps", "outer", "inner", "polish") if k in options))
        for key, choices in _CHOICES.items():
            if getattr(s, key) not in choices:
                raise UsageError(f"unknown {key} '{getattr(s, key)}'; valid choices: {', '.join(choices)}")
        return s


POLISH_METHODS = ("auto", "lbfgs", "lm", "soap")
# the first-order optimisers: a cosine learning-rate schedule, no stop on the worst residual
FIRST_ORDER = ("adam", "soap")
BIAS_INITS = ("data", "zero")
PRECISIONS: dict[str, torch.dtype] = {"float64": torch.float64, "float32": torch.float32}
# the string settings and their valid values (checked by Settings.from_options)
_CHOICES: dict[str, Any] = {"optimizer": ("adam", "lbfgs", "soap"), "warm_optimizer": FIRST_ORDER,
                            "precision": PRECISIONS, "bias_init": BIAS_INITS,
                            "polish_method": POLISH_METHODS}
SMOOTH_ACTIVATIONS = frozenset({"tanh", "sigmoid", "softplus", "elu"})
LM_MAX_ROWS = 8000  # Levenberg-Marquardt's kernel is (N m)^2 floats: 512 MB at this many rows


def polish_solver(net, s: Settings, n_rows: int) -> str:
    """The polish's optimiser: ``lm``, ``lbfgs`` or ``soap`` as asked; ``auto`` takes Levenberg-Marquardt
    for an MLP with a smooth activation and at most LM_MAX_ROWS = N m residuals (measured: it
    interpolates the paper's data to a train MSE near 1e-10 in seconds, where L-BFGS stalls
    near 1e-6), L-BFGS otherwise (LipNets, ReLU networks, large data)."""
    from .network import MLPNet

    if s.polish_method == "soap":
        return "soap"
    if s.polish_method == "lm":
        if not isinstance(net, MLPNet):
            raise UsageError("polish_method 'lm' is for the mlp backend; valid choices here: auto, lbfgs")
        return "lm"
    if s.polish_method == "auto" and isinstance(net, MLPNet) and net.cfg.activation in SMOOTH_ACTIVATIONS \
            and n_rows <= LM_MAX_ROWS:
        return "lm"
    return "lbfgs"


# the range of each numeric setting: (lowest allowed, whether the lowest itself is allowed)
_RANGES: dict[str, tuple[float, bool]] = {
    "lr": (0, False), "lr_final": (0, True), "polish_lr": (0, False), "outer": (1, True), "inner": (1, True), "mu0": (0, False),
    "mu_growth": (1, True), "mu_max": (0, False), "shrink": (0, False), "tol": (0, False),
    "eta_init": (0, False), "warm_steps": (0, True), "polish": (0, True), "polish_power": (2, True),
    "weight_decay": (0, True), "history_every": (1, True), "stop_mse": (0, True),
}


def _checked(key: str, value: Any) -> Any:
    kind = type(Settings.__dataclass_fields__[key].default)
    if kind is str:
        if not isinstance(value, str):
            raise UsageError(f"setting '{key}' must be a string, got {value!r}")
        return value
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and kind is int:
        ok = float(value).is_integer()
    if not ok:
        raise UsageError(f"setting '{key}' must be {'an integer' if kind is int else 'a number'}, got {value!r}")
    low, inclusive = _RANGES[key]
    if value < low or (value == low and not inclusive):
        raise UsageError(f"setting '{key}' must be {'>=' if inclusive else '>'} {low:g}, got {value!r}")
    return kind(value)


class TimeLimitReached(Exception):
    """Raised between optimiser steps once the fit's --time-limit has passed."""


@dataclass
class State:
    """Everything a resumed fit needs besides the network: multipliers, penalty, counters, which
    phases are finished and how far the current one got, and the live optimiser (whose state an
    interrupted fit saves, so that ``--resume`` continues the same iterates)."""

    lam: torch.Tensor | None = None
    lam_eta: float = 0.0
    mu: float = 0.0
    outer_done: int = 0
    inner_done: int = 0            # inner steps done in the current outer iteration
    prev_worst: float = math.inf   # worst residual after the previous outer iteration
    step: int = 0                  # optimiser steps over all phases
    finished: list[str] = field(default_factory=list)
    phase_steps: dict[str, int] = field(default_factory=dict)
    history: dict[str, list[float]] = field(default_factory=dict)
    optim: torch.optim.Optimizer | None = None
    optim_phase: str = ""
    saved_optim: tuple[str, dict[str, Any]] | None = None  # restored from a checkpoint
    deadline: float | None = None  # time.perf_counter() past which no new step starts (--time-limit)

    def tick(self) -> None:
        """Between two whole optimiser steps: stop for a deferred Ctrl-C (KeyboardInterrupt) or a
        spent time limit (:class:`TimeLimitReached`)."""
        check_interrupt()
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            raise TimeLimitReached

    def record(self, **values: float) -> None:
        for k, v in values.items():
            self.history.setdefault(k, []).append(float(v))


@dataclass(frozen=True)
class Problem:
    minimise_eta: bool           # P1: the objective is the bound eta itself
    l_data: float
    eta_max: float | None = None  # P2
    eps: float = 0.0             # tolerance on ||r_i||


# a first-order polish starts a fresh optimiser from trained weights: its first steps, before the
# moment estimates settle, are ~lr a coordinate; a linear warm-up over this many steps keeps them
# from undoing the fit
POLISH_WARMUP = 100


def _lr_at(s: Settings, step: int, warmup: int = 0) -> float:
    """Cosine schedule from ``s.lr`` to ``s.lr_final`` over the phase's steps, after a linear
    warm-up over the first ``warmup`` steps."""
    frac = min(1.0, step / max(1, s.steps))
    ramp = min(1.0, (step + 1) / warmup) if warmup else 1.0
    return ramp * (s.lr_final + 0.5 * (s.lr - s.lr_final) * (1 + math.cos(math.pi * frac)))


def _lbfgs(net, params, s: Settings):
    # tolerances at zero: the caller decides how many iterations to spend (the MSE of a
    # near-interpolant is tiny, and the defaults would stop L-BFGS at once)
    return torch.optim.LBFGS(params, lr=1.0, max_iter=20, history_size=50, line_search_fn="strong_wolfe",
                             tolerance_grad=0.0, tolerance_change=0.0)


def _levenberg_marquardt(net, params, s: Settings):
    from .gauss_newton import LevenbergMarquardt

    return LevenbergMarquardt(net)


# Adam with decoupled weight decay (AdamW; Loshchilov & Hutter 2019): weight_decay is 0 for
# every method but the MLP baseline's --weight-decay
OPTIMIZERS: dict[str, Callable] = {
    "adam": lambda net, params, s: torch.optim.AdamW(params, lr=s.lr, weight_decay=s.weight_decay),
    "soap": lambda net, params, s: soap(params, s.lr),
    "lbfgs": _lbfgs,
    "lm": _levenberg_marquardt,
}


def _phase_optimizer(net, params, s: Settings, st: State, phase: str):
    """The optimiser of ``phase``; a checkpoint's saved state for that phase is loaded into it."""
    opt = OPTIMIZERS[s.optimizer](net, params, s)
    if st.saved_optim is not None and st.saved_optim[0] == phase:
        try:
            opt.load_state_dict(st.saved_optim[1])
        except (ValueError, KeyError, IndexError, RuntimeError, TypeError) as exc:
            raise LipfitError(f"--resume: the saved optimiser state does not fit this fit ({exc})") from exc
        st.saved_optim = None
    st.optim, st.optim_phase = opt, phase
    return opt


def _residual(net, x, y) -> torch.Tensor:
    return net(x) - y


def _eta(net) -> float | None:
    """The network's eta (None for a plain MLP, which has none)."""
    log_eta = getattr(net, "log_eta", None)
    return None if log_eta is None else float(torch.exp(log_eta.detach()))


def _worst(r: torch.Tensor) -> float:
    return float(torch.linalg.vector_norm(r.detach(), dim=1).max())


def augmented_lagrangian(net, x, y, prob: Problem, s: Settings, st: State,
                         progress: Callable[[dict], None]) -> State:
    """P1/P2 by the augmented Lagrangian method; resumes from ``st``."""
    n = x.shape[0]
    if "al" in st.finished:
        return polish(net, x, y, s, st, progress, prob.eps)
    if st.lam is None:
        st.lam = torch.zeros(n if prob.eps > 0 else y.shape, dtype=x.dtype, device=x.device)
        st.mu = s.mu0
    # warm start: fit the data with eta held at its initial value, then let the AL move it
    _phase(net, x, y, s, st, progress, prob.eps, "warm", s.warm_steps, s.warm_optimizer)
    params = [p for p in net.parameters() if p.requires_grad]
    opt = _phase_optimizer(net, params, s, st, "al")

    def al_terms() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        r = _residual(net, x, y)
        eta = net.eta
        j = torch.clamp(eta, min=prob.l_data) / prob.l_data if prob.minimise_eta else eta * 0
        if prob.eps > 0:  # ||r_i||^2 - eps^2 <= 0, inequality form
            g = (r**2).sum(dim=1) - prob.eps**2
            pen = (torch.clamp(st.lam + st.mu * g, min=0) ** 2 - st.lam**2).mean() / (2 * st.mu)
        else:
            pen = (st.lam * r).sum(dim=1).mean() + 0.5 * st.mu * (r**2).sum(dim=1).mean()
        if prob.eta_max is not None:  # a learnt eta under P2's cap (files from before eta was fixed)
            h = (eta - prob.eta_max) / prob.l_data
            pen = pen + (torch.clamp(st.lam_eta + st.mu * h, min=0) ** 2 - st.lam_eta**2) / (2 * st.mu)
        return j + pen, r, eta

    # a quasi-Newton solver needs one fixed function: spectral layers on exact norms
    norms = exact_spectral_norms(net) if s.optimizer not in FIRST_ORDER else nullcontext()
    with norms:
        for outer in range(st.outer_done, s.outer):
            while st.inner_done < s.inner:
                if s.optimizer in FIRST_ORDER:
                    for group in opt.param_groups:
                        group["lr"] = _lr_at(s, st.step)

                def closure():
                    opt.zero_grad(set_to_none=True)
                    loss, _, _ = al_terms()
                    loss.backward()
                    return loss

                opt.step(closure)
                st.step += 1
                st.inner_done += 1
                st.tick()
            with torch.no_grad():
                loss, r, eta = al_terms()
                worst = _worst(r)
                if prob.eps > 0:
                    g = (r**2).sum(dim=1) - prob.eps**2
                    st.lam = torch.clamp(st.lam + st.mu * g, min=0)
                    viol = float(torch.clamp(g, min=0).max())
                else:
                    st.lam = st.lam + st.mu * r
                    viol = worst
                eta_v = float(eta)
                if prob.eta_max is not None:
                    h = (eta_v - prob.eta_max) / prob.l_data
                    st.lam_eta = max(0.0, st.lam_eta + st.mu * h)
                    viol = max(viol, max(h, 0.0) * prob.l_data)
            if worst > s.shrink * st.prev_worst:
                st.mu = min(st.mu * s.mu_growth, s.mu_max)
            st.prev_worst = worst
            st.outer_done, st.inner_done = outer + 1, 0
            st.record(outer=outer + 1, eta=eta_v, max_residual=worst, violation=viol, mu=st.mu,
                      loss=float(loss.detach()), time=time.perf_counter())
            progress({"step": outer + 1, "total": s.outer, "eta": eta_v, "max residual": worst})
            target = prob.eps * (1 + 1e-9) if prob.eps > 0 else s.tol
            st.tick()
            if worst <= max(target, s.tol if prob.eps > 0 else 0) and (prob.eta_max is None or eta_v <= prob.eta_max):
                break
    if prob.eta_max is not None:  # P2: a penalty leaves eta feasible only approximately; project it
        with torch.no_grad():
            if float(net.eta) > prob.eta_max:
                net.log_eta.fill_(math.log(prob.eta_max))
    st.finished.append("al")
    return polish(net, x, y, s, st, progress, prob.eps)


def _phase(net, x, y, s: Settings, st: State, progress, eps: float, name: str, steps: int, optimizer: str,
           power: float = 2.0) -> None:
    """Minimise the MSE with eta (if any) held fixed: the warm start before, or the polish
    after, the AL; the polish after P3's and the MLP's main phase.  Its history is stored under
    ``<name>_*``."""
    if name in st.finished:
        return
    eta = getattr(net, "log_eta", None)
    learn = isinstance(eta, torch.nn.Parameter) and eta.requires_grad
    if learn:
        eta.requires_grad_(False)
    sub = Settings(**{**s.to_dict(), "optimizer": optimizer, "outer": 1, "inner": steps, "history_every": 1
                      if optimizer not in FIRST_ORDER else s.history_every,
                      **({"lr": s.polish_lr} if name == "polish" else {})})
    try:
        minimise_mse(net, x, y, sub, st, lambda info: progress({**info, "stage": name}), eps, power, phase=name)
    finally:
        if learn:
            eta.requires_grad_(True)


def polish(net, x, y, s: Settings, st: State, progress, eps: float = 0.0) -> State:
    """``s.polish`` steps of :func:`polish_solver`'s optimiser on the MSE (after Adam), unless
    already within ``s.tol`` when it would start."""
    solver = polish_solver(net, s, y.numel())
    if "polish" not in st.finished and "polish" not in st.phase_steps:
        with torch.no_grad():
            worst = _worst(_residual(net, x, y))
        if not (s.polish and worst > s.tol):
            st.finished.append("polish")
    _phase(net, x, y, s, st, progress, eps, "polish", s.polish, solver, s.polish_power)
    return st


@contextmanager
def _precision(net, x: torch.Tensor, y: torch.Tensor, dtype: torch.dtype):
    """Train in ``dtype`` (the parameters, x and y converted) and return to the data's dtype
    afterwards, however the phase ends; buffers (input and output shifts, a fixed eta) get
    their exact values back, so only the trained parameters carry the lower precision."""
    if dtype == x.dtype:
        yield x, y
        return
    buffers = {k: b.clone() for k, b in net.named_buffers()}
    net.to(dtype)
    try:
        yield x.to(dtype), y.to(dtype)
    finally:
        net.to(x.dtype)
        with torch.no_grad():
            for k, b in net.named_buffers():
                b.copy_(buffers[k])


def _mse_steps(net, x, y, s: Settings, st: State, progress, eps: float, power: float, phase: str) -> None:
    """The optimiser steps of :func:`minimise_mse`."""
    params = [p for p in net.parameters() if p.requires_grad]
    opt = _phase_optimizer(net, params, s, st, phase)
    total = s.steps
    prefix = "" if phase == "main" else f"{phase}_"
    loss_scale = 1.0 / s.tol**2 if s.optimizer == "lbfgs" else 1.0  # keep L-BFGS's line search in range
    stop_mse = s.stop_mse if phase == "main" and power == 2 and eps == 0 else 0.0
    done = st.phase_steps.get(phase, 0)
    last_loss = math.nan
    while done < total:
        if s.optimizer in FIRST_ORDER:
            for group in opt.param_groups:
                group["lr"] = _lr_at(s, done, POLISH_WARMUP if phase == "polish" else 0)

        def closure():
            opt.zero_grad(set_to_none=True)
            r = _residual(net, x, y)
            sq = (r**2).sum(dim=1)
            sq = torch.clamp(sq - eps**2, min=0) if eps > 0 else sq
            loss = (sq.mean() if power == 2 else (sq ** (power / 2)).mean() ** (2 / power))
            loss = loss * loss_scale
            loss.backward()
            return loss

        if s.optimizer == "lm":
            loss = torch.tensor(opt.step(x, y) / x.shape[0])
        else:
            loss = opt.step(closure)
        # L-BFGS returns the loss its step started from: the same value twice means the last
        # step's line search found no decrease (t = 0) and left the weights and its memory as
        # they were, so every later step would repeat it
        stalled = s.optimizer == "lbfgs" and float(loss.detach()) == last_loss
        last_loss = float(loss.detach())
        done += 1
        st.step += 1
        st.phase_steps[phase] = done
        # the loss of a step is the MSE at the weights it started from
        reached = stop_mse > 0 and float(loss.detach()) <= stop_mse
        if done % s.history_every == 0 or done == total or reached or stalled:
            with torch.no_grad():
                r = _residual(net, x, y)
                worst = _worst(r)
                mse = float((r**2).sum(dim=1).mean())
            eta = {} if (value := _eta(net)) is None else {"eta": value}
            st.record(**{prefix + k: v for k, v in dict(
                step=done, mse=mse, max_residual=worst, loss=float(loss.detach()) / loss_scale,
                time=time.perf_counter(), **eta).items()})
            progress({"step": done, "total": total, **eta, "mse": mse, "max residual": worst})
        if stalled:
            st.record(**{prefix + "stalled": done})
        st.tick()
        if reached or stalled or (s.optimizer == "lm" and opt.stalled):
            break
        if phase == "polish":
            with torch.no_grad():  # the polish stops once within tol
                if _worst(_residual(net, x, y)) <= s.tol:
                    break


def minimise_mse(net, x, y, s: Settings, st: State, progress: Callable[[dict], None],
                 eps: float = 0.0, power: float = 2.0, phase: str = "main") -> State:
    """P3 / the MLP baseline: mean of ||f(x_i) - y_i||^2 (hinged at eps when given); with
    ``power`` p > 2, (mean ||r_i||^p)^(2/p), which weighs the worst residuals more.  Runs
    ``s.steps`` steps of ``phase``, continuing from ``st.phase_steps[phase]``.
    Levenberg-Marquardt (``lm``) minimises the p = 2 form and stops early once the worst
    residual is below ``s.tol`` or no step lowers the loss.  The main phase runs in
    ``s.precision`` (the network returns to float64 afterwards, however it ends) and stops once
    a step starts from a train MSE of at most ``s.stop_mse`` (in that arithmetic; 0: never)."""
    if phase in st.finished:
        return st
    # a quasi-Newton or second-order solver needs one fixed function: spectral layers on exact norms
    norms = exact_spectral_norms(net) if s.optimizer not in FIRST_ORDER else nullcontext()
    with _precision(net, x, y, PRECISIONS[s.precision] if phase == "main" else x.dtype) as (x, y), norms:
        _mse_steps(net, x, y, s, st, progress, eps, power, phase)
    st.finished.append(phase)
    return st
