"""Backends ``lipnet`` (methods p1, p2, p3; layers sandwich, orthogonal, spectral, sll, aol) and
``mlp`` (method mse, the unconstrained baseline of the paper).

In a fit's input metric ||diag(w) x||_p the network is fitted to the scaled inputs z = diag(w) x
(on the scaled box) and evaluated at diag(w) x: its Euclidean constant B in z is its constant in
weighted l2, bounds it in weighted l1 (||z||_2 <= ||z||_1) and gives sqrt(n) B in weighted l-inf
(:meth:`~lipfit.metric.Metric.plain_to_l2`); a P2 cap and the reference constant are then in
weighted l2, the network's own norm.  The scaling's rounding (one product per input) is charged
to the evaluation error."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch

from lipfit.plugin import (
    UNIT_ROUNDOFF,
    Backend,
    Certificate,
    Dataset,
    LipfitError,
    Metric,
    ModelRecord,
    Predictor,
    Progress,
    Tuning,
    UsageError,
    lipschitz_data,
    tolerant_lower_bound,
    unknown_choice,
)

from . import __version__
from .activations import ACTIVATIONS
from .allocator import retain_freed_memory
from .checkpoint import load_state, save_state
from .layers import LAYERS
from .network import LipNet, MLPNet, NetConfig, certify_lipnet
from .options import LipNetOptions, MLPOptions
from .training import (
    Problem,
    Settings,
    State,
    TimeLimitReached,
    augmented_lagrangian,
    minimise_mse,
    polish,
    polish_solver,
)

_TRAINER = "_trainer."
_SETTINGS = set(Settings.__dataclass_fields__)
_NET_DEFAULTS = {"layer": "sandwich", "width": 128, "depth": 6, "activation": "relu"}
# the MLP baseline's default: smooth, so that the Levenberg-Marquardt polish can take it to
# interpolation (train MSE ~1e-10 on the paper's data; a ReLU MLP stalls near 1e-6 with L-BFGS)
MLP_ACTIVATION = "tanh"


def pick_device(name: str | None) -> torch.device:
    name = name or "cpu"
    if name not in ("auto", "cpu", "cuda"):
        raise unknown_choice("device", name, ("auto", "cpu", "cuda"))
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise LipfitError("--device cuda: no CUDA device is available (try --device auto)")
        torch.backends.cuda.matmul.allow_tf32 = False  # certificates need full float64 arithmetic
        torch.backends.cudnn.allow_tf32 = False
    return torch.device(name)


def _positive_int(options: Mapping[str, Any], key: str, default: int) -> int:
    v = options.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise UsageError(f"--{key} must be a positive integer, got {v!r}")
    return int(v)


def _net_config(options: Mapping[str, Any], ds: Dataset, learn_eta: bool, layer_default: str,
                activation_default: str = _NET_DEFAULTS["activation"]) -> NetConfig:
    layer = options.get("layer", layer_default)
    if layer not in LAYERS:
        raise unknown_choice("layer", str(layer), LAYERS)
    act = options.get("activation", activation_default)
    if act not in ACTIVATIONS:
        raise unknown_choice("activation", str(act), ACTIVATIONS)
    return NetConfig(ds.n_in, ds.n_out, layer, _positive_int(options, "width", 128),
                     _positive_int(options, "depth", 6), act, learn_eta)


def _seed(options: Mapping[str, Any]) -> int:
    from lipfit.plugin import draw_seed

    return draw_seed(options.get("seed"))


#: rows a prediction evaluates at once
PREDICT_BATCH = 65536


def _writable(a: np.ndarray) -> np.ndarray:
    """float64, C-contiguous and writable (torch cannot share a read-only buffer, e.g. a memmap)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a if a.flags.writeable else a.copy()


def _tensors(ds: Dataset, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    return (torch.as_tensor(_writable(ds.x), device=device), torch.as_tensor(_writable(ds.y), device=device))


def _state_arrays(net: torch.nn.Module) -> dict[str, np.ndarray]:
    return {k: v.detach().cpu().numpy() for k, v in net.state_dict().items()}


def _load_state(net: torch.nn.Module, params: dict[str, np.ndarray], where: str) -> None:
    state = {k: torch.as_tensor(np.asarray(v)) for k, v in params.items() if not k.startswith(_TRAINER)}
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise LipfitError(f"{where}: parameters do not match the stored configuration "
                          f"({str(exc).splitlines()[0]})") from exc


def _finite(net: torch.nn.Module, s: Settings) -> None:
    """Refuse a diverged fit (a parameter not finite) with a one-line error."""
    if not all(bool(torch.isfinite(p).all()) for p in net.parameters()):
        raise LipfitError(f"training diverged (non-finite weights); try a smaller mu0 (now {s.mu0:g}) "
                          f"or lr (now {s.lr:g}) in --config")


def _history(st: State) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in st.history.items()}


# a fit that stopped early (Ctrl-C, --time-limit) keeps its optimiser state and can be resumed
RESUMABLE = ("interrupted", "time-limited")


def _trainer(st: State, status: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Trainer metadata and arrays for the model file; a fit that stopped early also keeps its
    optimiser state, so ``--resume`` continues the same iterates."""
    meta, arrays = save_state(st, with_optimizer=status in RESUMABLE)
    return meta, {_TRAINER + k: v for k, v in arrays.items()}


def _trainer_state(rec: ModelRecord, device) -> State:
    arrays = {k[len(_TRAINER):]: v for k, v in rec.parameters.items() if k.startswith(_TRAINER)}
    return load_state(rec.config.get("trainer", {}), arrays, rec.history, device)


def _stored_settings(previous: ModelRecord | None) -> dict[str, Any]:
    """A resumed fit keeps the settings it was started with (options given again override them)."""
    if previous is None:
        return {}
    stored = previous.config.get("settings", {})
    return {k: v for k, v in stored.items() if k in _SETTINGS} if isinstance(stored, dict) else {}


def _time_limit(options: Mapping[str, Any]) -> float | None:
    """``--time-limit`` in seconds (None: no limit); it must be a positive number."""
    v = options.get("time_limit")
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise UsageError(f"--time-limit must be a positive number of seconds, got {v!r}")
    return float(v)


def _run(train, st: State, time_limit: float | None) -> str:
    """Run a training loop; Ctrl-C stops it cleanly and the model so far is kept
    (``interrupted``), and so does a spent ``time_limit`` (``time-limited``).  Either way the
    loop stops between two whole optimiser steps."""
    st.deadline = None if time_limit is None else time.perf_counter() + time_limit
    try:
        train()
    except KeyboardInterrupt:
        return "interrupted"
    except TimeLimitReached:
        return "time-limited"
    return "complete"


class TorchPredictor(Predictor):
    """A loaded network: batched predict and Jacobian in float64."""

    def __init__(self, net: torch.nn.Module, certified: float | None, factors: list[float] | None = None,
                 metric: Metric | None = None):
        self.net = net.eval()
        self.n_in, self.n_out = net.cfg.n_in, net.cfg.n_out
        self.metric = metric if metric is not None else Metric()
        self._scale = None if self.metric.weights is None else self.metric.w(self.n_in)
        factor = self.metric.plain_to_l2(self.n_in)
        self._network_certificate = certified
        self._certified = (certified if certified is None or factor == 1.0
                           else certified * factor * (1 + 2 * UNIT_ROUNDOFF))
        self.layer_factors = factors

    @property
    def certified_lipschitz(self) -> float | None:
        return self._certified

    def _inputs(self, x: np.ndarray) -> np.ndarray:
        """diag(w) x: the network's own inputs (x itself in the plain Euclidean metric)."""
        x = _writable(np.atleast_2d(x))
        return x if self._scale is None else np.ascontiguousarray(x * self._scale)

    def predict(self, x: np.ndarray, batch: int = PREDICT_BATCH) -> np.ndarray:
        x = self._inputs(x)
        out = []
        with torch.no_grad():
            for s in range(0, x.shape[0], batch):
                out.append(self.net.inference(torch.as_tensor(x[s : s + batch])).numpy())
        if len(out) == 1:
            return out[0]
        return np.concatenate(out) if out else np.empty((0, self.n_out))

    def field(self) -> Callable[[np.ndarray], np.ndarray]:
        """:meth:`predict` with the network's matrices, biases and scale formed once
        (:meth:`LipNet.frozen`): the same values bit for bit, 8 % less time a call for a
        500-row batch of a 6x128 network.  Valid while the weights stay as they are.  Sets glibc
        to keep freed memory (:func:`retain_freed_memory`), as training does: each call's
        half-megabyte intermediates then reuse their pages."""
        retain_freed_memory()
        run = self.net.frozen()

        def evaluate(x: np.ndarray) -> np.ndarray:
            if x.shape[0] > PREDICT_BATCH:  # predict's own batches
                return self.predict(x)
            return run(torch.as_tensor(self._inputs(x))).numpy()
        return evaluate

    def certificates(self) -> list[dict]:
        """Extra global bounds for a plain MLP (product, ECLipsE-Fast, LipSDP-Neuron)."""
        if not isinstance(self.net, MLPNet):
            return []
        from .mlp_bounds import mlp_certificates

        return mlp_certificates(self.net.weights(), metric=self.metric)

    def export_graph(self):
        """The network as a plain graph (:mod:`lipfit.exact.graph`) for ``lipfit export``."""
        if self._scale is not None:
            raise LipfitError(f"a network in the {self.metric.label} metric cannot be exported: the exported graph "
                              "and its re-derived certificate are Euclidean in the raw inputs; fit with --metric l2 "
                              "and no input weights to export")
        return self._graph()

    def _graph(self):
        """The network's own graph (on diag(w) x in a weighted metric)."""
        from .export import lipnet_graph, mlp_graph

        return mlp_graph(self.net) if isinstance(self.net, MLPNet) else lipnet_graph(self.net)

    def evaluation_error(self, lo: np.ndarray, hi: np.ndarray) -> float | None:
        """A proven bound on sup over [lo, hi] of ||predict(x) - f(x)||, f the exact-arithmetic
        network of the weights the certificate is about: the graph's running error bound
        (:mod:`lipfit.exact.forward_error`), with what this forward does differently charged — the
        Sandwich chain's pre-multiplied matrices, and the shifts it adds in separate steps where
        the graph folds them into one bias."""
        from lipfit.plugin import graph_evaluation_error, inflate

        from .export import shift_charges

        graph = self._graph()
        scaled = self._scale is not None
        if scaled:  # the network runs on [w lo, w hi]
            lo, hi = lo * self._scale, hi * self._scale
        err = graph_evaluation_error(graph, lo, hi, reassociated=self.net.cfg.layer == "sandwich"
                                     if not isinstance(self.net, MLPNet) else False,
                                     extra=shift_charges(self.net, graph))
        if not scaled or err is None:
            return err
        # fl(w x) is within u |w x| of w x per input; the network moves by at most B times that
        if self._network_certificate is None:
            return None
        radius = float(np.sqrt((np.maximum(np.abs(lo), np.abs(hi)) ** 2).sum()))
        return inflate(err + self._network_certificate * UNIT_ROUNDOFF * radius, 4)

    @staticmethod
    def certify_graph(graph) -> dict | None:
        """A proven Lipschitz bound of an exported graph, from its own arrays."""
        from .export import certify_graph

        return certify_graph(graph)

    def jacobian(self, x: np.ndarray, batch: int = 4096) -> np.ndarray:
        """(N, m, n) Jacobians of the network at the rows of x."""
        from torch.func import jacrev, vmap

        fn = vmap(jacrev(lambda v: self.net(v[None])[0]))
        x = self._inputs(x)
        out = [fn(torch.as_tensor(x[s : s + batch])).detach().numpy() for s in range(0, x.shape[0], batch)]
        jac = np.concatenate(out) if out else np.empty((0, self.n_out, self.n_in))
        return jac if self._scale is None else jac * self._scale  # the chain rule through diag(w)


def network_dataset(ds: Dataset) -> Dataset:
    """The dataset a network is fitted to: ``ds`` itself in the plain Euclidean metric, else the
    scaled inputs diag(w) x on the scaled box, Euclidean, with their L_data (the network's norm)."""
    metric = ds.metric
    if metric.euclidean:
        return ds
    if metric.weights is None:
        return replace(ds, metric=Metric())  # l1 / l-inf: the network is Euclidean in x
    w = metric.w(ds.n_in)
    x = np.ascontiguousarray(ds.x * w)
    ld = lipschitz_data(x, ds.y)
    box = type(ds.box).from_arrays(ds.box.lo * w, ds.box.hi * w, ds.box.names)
    return replace(ds, x=x, box=box, metric=Metric(), lipschitz_data=ld.lower, lipschitz_data_upper=ld.upper,
                   lipschitz_pair=ld.pair, lipschitz_method=ld.method)


class _TorchBackend(Backend):
    version = __version__
    layers: tuple[str, ...] = ()
    #: any weighted l1, l2 or l-inf metric (see the module docstring)
    metrics = {"p1": ("l2", "l1", "linf"), "p2": ("l2", "l1", "linf"), "p3": ("l2", "l1", "linf"),
               "mse": ("l2", "l1", "linf")}

    def _common(self, ds: Dataset, options: Mapping[str, Any]) -> tuple[int, torch.device]:
        seed = _seed(options)
        torch.manual_seed(seed)
        retain_freed_memory()  # each step's tensors reuse their pages (allocator.py)
        return seed, pick_device(options.get("device"))

    def _resume(self, options: Mapping[str, Any], method: str) -> ModelRecord | None:
        path = options.get("resume")
        if path is None:
            return None
        from lipfit.plugin import read_model

        rec, _ = read_model(path)
        if rec.backend != self.name or rec.method != method:
            raise UsageError(f"--resume: '{path}' is a {rec.backend}/{rec.method} model, not {self.name}/{method}")
        if rec.status not in RESUMABLE:
            raise UsageError(f"--resume: '{path}' is a complete fit; --resume continues an interrupted "
                             "or time-limited one")
        return rec

    @staticmethod
    def _prepare(net, previous: ModelRecord | None, ds: Dataset, device) -> tuple[State, torch.Tensor, torch.Tensor]:
        """Restore a resumed fit's weights and trainer state; move everything to the device."""
        st = State()
        if previous is not None:
            _load_state(net, previous.parameters, previous.name)
            st = _trainer_state(previous, device)
        net.to(device).train()
        return (st, *_tensors(ds, device))

    @staticmethod
    def _same_data(previous: ModelRecord, ds: Dataset) -> None:
        if previous.dataset.x.shape != ds.x.shape or not (
                np.array_equal(previous.dataset.x, ds.x) and np.array_equal(previous.dataset.y, ds.y)):
            raise UsageError("--resume: the dataset differs from the one the model was fitted to")
        if previous.dataset.metric != ds.metric:
            raise UsageError(f"--resume: the model was fitted in the {previous.dataset.metric.label} metric "
                             f"{list(previous.dataset.metric.weights or [])}; give the same --metric and "
                             "--input-weights")


@dataclass(frozen=True)
class LipNetMethod:
    """What sets one of the paper's problems apart in a fit.

    P1 minimises the bound eta subject to interpolation (eta learnt, no slack rho); P2 and P3
    hold eta at the cap (1 + rho) L_ref, which their certificate must meet: P2 interpolates by an
    augmented Lagrangian, P3 minimises the MSE (one Adam phase and the polish)."""

    name: str
    minimises_eta: bool
    augmented_lagrangian: bool
    settings: dict[str, Any] = field(default_factory=dict)
    """The method's defaults over :class:`Settings`'."""
    mu0_by_layer: dict[str, float] = field(default_factory=dict)
    """The initial penalty by layer, where measured better than Settings' 100."""

    @property
    def takes_rho(self) -> bool:
        return not self.minimises_eta

    def initial_eta(self, settings: Settings, l_ref: float, eta_max: float) -> float:
        return settings.eta_init * l_ref if self.minimises_eta else eta_max


# P1's initial penalty: on the paper's data the Sandwich AL ended at eta = 1.136 L_data with a train
# Max of 5.1e-4 at 100, at 1.218 L_data with 1.9e-4 at 1000 (orthogonal: finite and 2.6e-4); a
# spectral P1 diverged at 1000 and keeps 100
METHODS: dict[str, LipNetMethod] = {m.name: m for m in (
    LipNetMethod("p1", minimises_eta=True, augmented_lagrangian=True,
                 mu0_by_layer={"sandwich": 1000.0, "orthogonal": 1000.0}),
    LipNetMethod("p2", minimises_eta=False, augmented_lagrangian=True),
    LipNetMethod("p3", minimises_eta=False, augmented_lagrangian=False,
                 settings={"outer": 1, "inner": 2000, "optimizer": "adam"}),
)}


class LipNetBackend(_TorchBackend):
    name = "lipnet"
    methods = tuple(METHODS)
    layers = tuple(LAYERS)
    Options = LipNetOptions
    #: --eps auto: a LipNet fit per candidate and fold would take minutes, so the midpoint
    #: extension with the same tolerance scores each candidate (milliseconds a fit)
    tuning = {m: Tuning(eps_scored_by="midpoint") for m in methods}

    @staticmethod
    def setup_label(rec: ModelRecord) -> str:
        """The paper's "setup" column: P1, P2 rho=0.1, P3 eps=0.01, ..."""
        c = rec.config
        label = rec.method.upper()
        if c.get("rho") is not None:
            label += f" rho={c['rho']:g}"
        if c.get("eps"):
            label += f" eps={c['eps']:g}"
        return label

    def fit(self, given: Dataset, method: str, options: LipNetOptions, progress: Progress) -> ModelRecord:
        if method not in METHODS:
            raise unknown_choice("method", method, self.methods)
        m = METHODS[method]
        ds = network_dataset(given)
        l_data = float(ds.lipschitz_data_upper)
        if not (math.isfinite(l_data) and l_data > 0):
            raise LipfitError(f"L_data = {l_data}: a LipNet needs a finite, positive L_data")
        if not m.takes_rho and "rho" in options:
            raise UsageError("--rho applies to p2 and p3 (P1 minimises the bound itself)")
        rho = float(options.get("rho", 0.1))
        eps = float(options.get("eps", 0.0))
        if rho < 0 or eps < 0:
            raise UsageError("--rho and --eps must be >= 0")
        time_limit = _time_limit(options)
        previous = self._resume(options, method)
        seed, device = self._common(ds, options)
        layer = previous.config["net"]["layer"] if previous is not None else options.get("layer", "sandwich")
        defaults = {**m.settings, **({"mu0": m.mu0_by_layer[layer]} if layer in m.mu0_by_layer else {})}
        settings = Settings.from_options(options, {**defaults, **_stored_settings(previous)},
                                         al=m.augmented_lagrangian)
        if previous is not None:
            self._same_data(previous, given)
            cfg = NetConfig(**previous.config["net"])
        else:
            # only P1 learns eta.  P2's objective is constant and a larger eta only enlarges the
            # set of eta-Lipschitz interpolants, so eta = eta_max loses nothing: P2 holds it
            # there, and its certificate meets the cap by construction (no clip after training)
            cfg = _net_config(options, ds, learn_eta=m.minimises_eta, layer_default="sandwich")
        # with a tolerance, the reference constant is the least an eps-fit can have (the pair
        # bound max (|y_i - y_j| - 2 eps)_+ / |x_i - x_j|), not L_data, which noise inflates
        l_ref = l_data if eps == 0 else max(tolerant_lower_bound(ds.x, ds.y, eps), 1e-9 * l_data)
        eta_max = l_ref * (1 + rho)
        net = LipNet(cfg, m.initial_eta(settings, l_ref, eta_max), (ds.box.lo + ds.box.hi) / 2, ds.y.mean(axis=0)).double()
        if previous is None and settings.bias_init == "data":
            net.data_dependent_biases(torch.as_tensor(_writable(ds.x)), torch.Generator().manual_seed(seed))
        st, x, y = self._prepare(net, previous, ds, device)
        polish_solver(net, settings, y.numel())  # refuse polish_method lm before any training
        # a P2 model written before eta was held fixed has it learnt, with the cap as a constraint
        prob = Problem(m.minimises_eta, l_ref, eta_max if not m.minimises_eta and cfg.learn_eta else None, eps)
        if m.augmented_lagrangian:
            status = _run(lambda: augmented_lagrangian(net, x, y, prob, settings, st, progress), st, time_limit)
        else:
            status = _run(lambda: polish(net, x, y, settings, minimise_mse(net, x, y, settings, st, progress, eps),
                                         progress, eps), st, time_limit)
        net.eval().cpu()
        _finite(net, settings)
        bound, factors = certify_lipnet(net)
        if not m.minimises_eta and status != "interrupted" and bound > eta_max:
            # the layers' verification slack (~1e-8), and a spectral layer's power-iteration lag
            # behind the last step, can lift eta x factors just above (1 + rho) L_ref: scale eta
            # down by that much, so the certificate meets the bound
            with torch.no_grad():
                net.log_eta.sub_(math.log(bound / eta_max) + 1e-12)
            bound, factors = certify_lipnet(net)
        trainer, arrays = _trainer(st, status)
        config = {"net": cfg.to_dict(), "settings": settings.to_dict(), "rho": rho if m.takes_rho else None,
                  "eps": eps, "lipschitz_reference": l_ref, "seed": seed, "eta": float(net.eta.detach()),
                  "layer_factors": factors,
                  "device": str(device), "trainer": trainer}
        pred = TorchPredictor(net, bound, factors, given.metric)
        how = "LipNet: eta x verified 1-Lipschitz layer factors"
        if not given.metric.euclidean:
            how += f" (Euclidean in diag(w) x; x {given.metric.plain_to_l2(given.n_in):.6g} for {given.metric.label})"
        return ModelRecord(self.name, method, cfg.layer, config, {**_state_arrays(net), **arrays},
                           Certificate(pred.certified_lipschitz, how), given, _history(st), status)

    def load(self, rec: ModelRecord) -> TorchPredictor:
        cfg = NetConfig(**rec.config["net"])
        dim = rec.dataset.n_in
        net = LipNet(cfg, 1.0, np.zeros(dim), np.zeros(rec.dataset.n_out)).double()
        _load_state(net, rec.parameters, rec.name)
        bound, factors = certify_lipnet(net.eval())  # re-derived from the weights, not trusted
        return TorchPredictor(net, bound, factors, rec.dataset.metric)


class MLPBackend(_TorchBackend):
    name = "mlp"
    methods = ("mse",)
    Options = MLPOptions

    @staticmethod
    def setup_label(rec: ModelRecord) -> str:
        """The paper's "setup" column: MLP wd=0.01."""
        return f"MLP wd={rec.config.get('weight_decay', 0):g}"

    def fit(self, given: Dataset, method: str, options: MLPOptions, progress: Progress) -> ModelRecord:
        if method not in self.methods:
            raise unknown_choice("method", method, self.methods)
        ds = network_dataset(given)
        time_limit = _time_limit(options)
        previous = self._resume(options, method)
        seed, device = self._common(ds, options)
        # weight decay acts in the Adam phase (AdamW); a polish of the plain MSE after it would
        # undo the regularisation, so a fit with weight decay has none unless asked for
        wd = options.get("weight_decay", 0.0)
        decays = isinstance(wd, (int, float)) and not isinstance(wd, bool) and wd > 0
        settings = Settings.from_options(options, {"outer": 1, "inner": 6000, "lr": 1e-3, "lr_final": 1e-6,
                                                   "optimizer": "adam", "polish": 0 if decays else 1000,
                                                   "tol": 1e-5, **_stored_settings(previous)})
        if settings.weight_decay < 0:
            raise UsageError("--weight-decay must be >= 0")
        if previous is not None:
            self._same_data(previous, given)
        cfg = NetConfig(**previous.config["net"]) if previous else _net_config(
            {**options, "layer": "sandwich"}, ds, learn_eta=False, layer_default="sandwich",
            activation_default=MLP_ACTIVATION)
        cfg = NetConfig(cfg.n_in, cfg.n_out, "dense", cfg.width, cfg.depth, cfg.activation, False)
        net = MLPNet(cfg, (ds.box.lo + ds.box.hi) / 2, ds.y.mean(axis=0)).double()
        st, x, y = self._prepare(net, previous, ds, device)
        # the paper's baseline is trained to interpolation: Adam, then the polish
        # (Levenberg-Marquardt for the default tanh network, see training.polish_solver)
        status = _run(lambda: polish(net, x, y, settings, minimise_mse(net, x, y, settings, st, progress), progress),
                      st, time_limit)
        net.eval().cpu()
        trainer, arrays = _trainer(st, status)
        config = {"net": cfg.to_dict(), "settings": settings.to_dict(), "seed": seed,
                  "weight_decay": settings.weight_decay, "device": str(device), "trainer": trainer}
        return ModelRecord(self.name, method, None, config, {**_state_arrays(net), **arrays},
                           Certificate(None, "plain MLP: no certificate from training"), given,
                           _history(st), status)

    def load(self, rec: ModelRecord) -> TorchPredictor:
        cfg = NetConfig(**rec.config["net"])
        net = MLPNet(cfg, np.zeros(rec.dataset.n_in), np.zeros(rec.dataset.n_out)).double()
        _load_state(net, rec.parameters, rec.name)
        return TorchPredictor(net, None, metric=rec.dataset.metric)


LIPNET = LipNetBackend()
MLP = MLPBackend()
