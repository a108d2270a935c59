"""1-Lipschitz dense layers (Euclidean norms), each registered by name in :data:`LAYERS`.

Every layer maps (N, n_in) -> (N, n_out) and is 1-Lipschitz by construction for any parameter
values.  :meth:`certified_factor` returns a number proven >= the Lipschitz constant of the layer
defined by its explicit float64 weights (the weights its forward pass uses), in exact arithmetic:
spectral norms, eigenvalue bounds and LMIs are all proven by Cholesky factorisations whose
rounding is charged to explicit margins (:mod:`lipfit.exact.rigor`), so rounding in the construction
of a layer or in its certification can never make a certificate false.

Explicit weights are cached only in eval mode and keyed on the parameters' version counters,
dtype and device, so an optimiser step, ``load_state_dict`` or ``.to()`` invalidates them.

References (maths only): Trockman & Kolter 2021 (Cayley), Wang & Manchester 2023 (Sandwich),
Miyato et al. 2018 (spectral), Araujo et al. 2023 (SLL), Prach & Lampert 2022 (AOL).
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
import torch
from torch import nn

from lipfit.plugin import UNIT_ROUNDOFF, eigenvalue_upper, positive_definite, product_error, spectral_norm_upper

from .activations import make_activation


def cayley(w: torch.Tensor) -> torch.Tensor:
    """Cayley map of a tall (m >= n) or wide matrix: Q^T Q = I (tall) or Q Q^T = I (wide)."""
    m, n = w.shape
    if m < n:
        return cayley(w.T).T
    u, v = w[:n], w[n:]
    z = u - u.T + v.T @ v
    eye = torch.eye(n, dtype=w.dtype, device=w.device)
    # (I+Z)^-1 (I-Z) = 2 (I+Z)^-1 - I, so one inverse serves both blocks; I+Z is well
    # conditioned (its symmetric part is I + V^T V >= I, so ||(I+Z)^-1|| <= 1).
    m_inv = torch.linalg.inv(eye + z)
    top = 2 * m_inv - eye
    bottom = -2 * v @ m_inv
    return torch.cat([top, bottom], dim=0)


def _np(t: torch.Tensor):
    return t.detach().double().cpu().numpy()


def spectral_norm(w: torch.Tensor) -> float:
    """A proven upper bound on the largest singular value (never an iteration estimate):
    the SVD's value raised by a dimension-scaled margin that a Cholesky factorisation proves."""
    return spectral_norm_upper(_np(w))


class CachedWeights(nn.Module):
    """Layers whose explicit weights are derived from parameters: cached in eval mode only."""

    def __init__(self) -> None:
        super().__init__()
        self._cache: tuple[tuple, tuple] | None = None

    def explicit(self) -> tuple[torch.Tensor, ...]:
        """The explicit weights, recomputed from the parameters (each layer defines its own)."""
        raise TypeError(f"{type(self).__name__} must define explicit()")

    def weights(self) -> tuple[torch.Tensor, ...]:
        if self.training or torch.is_grad_enabled():
            self._cache = None
            return self.explicit()
        key = tuple((p._version, p.data_ptr(), p.dtype, p.device) for p in self.parameters())
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, tuple(t.detach() for t in self.explicit()))
        return self._cache[1]

    def _apply(self, fn, recurse=True):  # .to(), .double(), .cuda() drop the cache
        self._cache = None
        return super()._apply(fn, recurse)

    def _load_from_state_dict(self, *args, **kwargs):
        self._cache = None
        return super()._load_from_state_dict(*args, **kwargs)


def _scaled(w: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    return alpha * w / torch.linalg.matrix_norm(w).clamp_min(1e-300)


class SandwichLayer(CachedWeights):
    """h -> sqrt(2) A^T Psi sigma(sqrt(2) Psi^-1 B h + b), with A A^T + B B^T = I from a Cayley
    map; as an output layer (``last``) h -> B h + b with ||B|| <= 1."""

    def __init__(self, n_in: int, n_out: int, activation: str = "relu", last: bool = False):
        super().__init__()
        self.n_in, self.n_out, self.last = n_in, n_out, last
        self.xy = nn.Parameter(torch.empty(n_out + n_in, n_out))
        nn.init.xavier_normal_(self.xy)
        self.alpha = nn.Parameter(torch.linalg.matrix_norm(self.xy.detach()).reshape(()))
        self.bias = nn.Parameter(torch.zeros(n_out))
        if not last:
            self.d = nn.Parameter(torch.zeros(n_out))
            self.act = make_activation(activation)

    def explicit(self) -> tuple[torch.Tensor, ...]:
        """(W1^T, W2^T) in batch-row form: z = h W1^T + b, h' = sigma(z) W2^T, with
        W1 = sqrt2 Psi^-1 B and W2 = sqrt2 A^T Psi (the output layer: B^T only)."""
        q = cayley(_scaled(self.xy, self.alpha))
        a_t, b_t = q[: self.n_out], q[self.n_out :]   # A^T (n_out, n_out), B^T (n_in, n_out)
        if self.last:
            return (b_t,)
        psi = torch.exp(self.d.clamp(-20, 20))
        return (math.sqrt(2) * b_t / psi[None, :], math.sqrt(2) * psi[:, None] * a_t.T)

    def cayley_blocks(self) -> tuple[torch.Tensor, torch.Tensor]:
        q = cayley(_scaled(self.xy, self.alpha))
        return q[: self.n_out], q[self.n_out :]

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        w = self.weights()
        if self.last:
            return h @ w[0] + self.bias
        return self.act(h @ w[0] + self.bias) @ w[1]

    def preactivation(self, h: torch.Tensor) -> torch.Tensor:
        """The activation's input without the bias (see :func:`~.network.data_dependent_biases`)."""
        return h @ self.weights()[0]

    def certified_factor(self) -> float:
        with torch.no_grad():
            weights = tuple(t.double() for t in self.explicit())  # exactly what forward() uses
            if self.last:
                return spectral_norm(weights[0])
            psi = torch.exp(self.d.detach().double().clamp(-20, 20))
            return sandwich_lmi_factor(weights[0].T, weights[1].T, psi)


def sandwich_lmi_factor(w1: torch.Tensor, w2: torch.Tensor, psi: torch.Tensor) -> float:
    """A proven Lipschitz bound of h -> W2 sigma(W1 h + c) for sigma slope-restricted in [0, 1]
    (for a Sandwich layer W1 = sqrt2 Psi^-1 B, W2 = sqrt2 A^T Psi with A A^T + B B^T = I).

    LipSDP for one layer: Lip <= sqrt(rho) if, for a diagonal T >= 0,
    [[rho I, -W1^T T], [-T W1, 2T - W2^T W2]] is positive definite.  T = (1 + s) Psi^2 makes it
    so for rho slightly above 1 + s when the Sandwich identity holds; positive definiteness is
    proven by :func:`lipfit.exact.rigor.positive_definite`, with the rounding of forming the matrix
    charged as uncertainty.  Falls back to ||W1|| ||W2|| (each proven) if no s passes.
    """
    w1n, w2n, psin = _np(w1), _np(w2), _np(psi)
    n, n_in = w1n.shape
    gram = w2n.T @ w2n
    gram_err = product_error(w2n.T, w2n)
    for s in (1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2):
        t = (1 + s) * psin**2
        rho = (1 + s) * (1 + 1e-9)
        m = np.empty((n_in + n, n_in + n))
        m[:n_in, :n_in] = rho * np.eye(n_in)
        m[:n_in, n_in:] = -(w1n.T * t[None, :])
        m[n_in:, :n_in] = -(t[:, None] * w1n)
        m[n_in:, n_in:] = np.diag(2 * t) - gram
        # each entry rounded at most twice (t, its product with W1, the subtraction) besides the Gram
        if positive_definite(m, gram_err + 4 * UNIT_ROUNDOFF * float(np.linalg.norm(m))):
            return math.sqrt(rho) * (1 + 2 * UNIT_ROUNDOFF)
    return spectral_norm(w1) * spectral_norm(w2) * (1 + 2 * UNIT_ROUNDOFF)


class _DenseLayer(CachedWeights):
    """h -> sigma(W_hat h + b) (no activation when ``last``), with W_hat = explicit()[0] a
    rescaled or orthogonalised version of the free matrix ``w``; its certificate is the exact
    spectral norm of W_hat."""

    def __init__(self, n_in: int, n_out: int, activation: str = "relu", last: bool = False):
        super().__init__()
        self.w = nn.Parameter(torch.empty(n_out, n_in))
        nn.init.xavier_normal_(self.w)
        self.bias = nn.Parameter(torch.zeros(n_out))
        self.act = None if last else make_activation(activation)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        (w,) = self.weights()
        z = torch.nn.functional.linear(h, w, self.bias)
        return z if self.act is None else self.act(z)

    def preactivation(self, h: torch.Tensor) -> torch.Tensor:
        """The activation's input without the bias (see :func:`~.network.data_dependent_biases`)."""
        return torch.nn.functional.linear(h, self.weights()[0])

    def certified_factor(self) -> float:
        with torch.no_grad():
            return spectral_norm(self.explicit()[0])


class OrthogonalLayer(_DenseLayer):
    """h -> sigma(Q h + b) with Q from a Cayley map (isometry if tall, orthonormal rows if wide)."""

    def __init__(self, n_in: int, n_out: int, activation: str = "relu", last: bool = False):
        super().__init__(n_in, n_out, activation, last)
        self.alpha = nn.Parameter(torch.linalg.matrix_norm(self.w.detach()).reshape(()))

    def explicit(self) -> tuple[torch.Tensor, ...]:
        return (cayley(_scaled(self.w, self.alpha)),)


class SpectralLayer(_DenseLayer):
    """h -> sigma(W h / s + b) with s an estimate of sigma_max(W) (Miyato et al. 2018).

    In training, s comes from one power iteration per step on a carried vector ``u`` (a buffer,
    so the estimate sharpens as W moves slowly); the last s used is kept in the buffer ``scale``,
    so the network evaluated after training is exactly the one trained.  The estimate may be
    below sigma_max(W); that costs nothing in rigour, because :meth:`certified_factor` is the exact
    spectral norm (full SVD) of the explicit weight W / s, which may then slightly exceed 1.
    :meth:`exact_scale` sets s = sigma_max(W) exactly (the factor becomes 1 to rounding).

    With ``exact_norm`` set (see :func:`exact_spectral_norms`) training divides by the exact,
    differentiable sigma_max(W) instead: a fixed function of the parameters, as a quasi-Newton
    line search needs (a power iteration moving between its evaluations broke L-BFGS polishes).
    """

    exact_norm = False

    def __init__(self, n_in: int, n_out: int, activation: str = "relu", last: bool = False):
        super().__init__(n_in, n_out, activation, last)
        u = torch.randn(n_out, generator=torch.Generator().manual_seed(n_in * 7919 + n_out))
        self.register_buffer("u", u / u.norm())
        # float64 from the start, so that .double() after construction divides by the exact norm
        self.register_buffer("scale", torch.linalg.matrix_norm(self.w.detach().double(), ord=2).reshape(()))

    def explicit(self) -> tuple[torch.Tensor, ...]:
        if self.exact_norm and not _transformed():
            sigma = torch.linalg.matrix_norm(self.w, ord=2)
            with torch.no_grad():
                self.scale.copy_(sigma.detach())
            return (self.w / sigma,)
        if self.training and torch.is_grad_enabled() and not _transformed():
            with torch.no_grad():  # one power iteration on the carried vector
                w = self.w.detach()
                v = torch.nn.functional.normalize(torch.mv(w.T, self.u.to(w.dtype)), dim=0, eps=1e-300)
                u = torch.mv(w, v)
                self.scale.copy_(torch.linalg.vector_norm(u))
                self.u.copy_(u / self.scale.clamp_min(1e-300))
            # sigma = u^T W v with u, v held fixed: its gradient is u v^T (Miyato et al.)
            return (self.w / torch.dot(self.u.to(w.dtype), torch.mv(self.w, v)),)
        return (self.w / self.scale.to(self.w.dtype),)

    def exact_scale(self) -> None:
        """Divide by the exact largest singular value from now on (an SVD)."""
        with torch.no_grad():
            self.scale.copy_(torch.linalg.matrix_norm(self.w.detach().double(), ord=2).to(self.scale.dtype))
        self._cache = None

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # files written before the power iteration divide by the exact norm: keep their function
        if prefix + "w" in state_dict and prefix + "scale" not in state_dict:
            w = torch.as_tensor(state_dict[prefix + "w"])
            state_dict[prefix + "scale"] = torch.linalg.matrix_norm(w.double(), ord=2).to(w.dtype)
            state_dict[prefix + "u"] = self.u.detach().clone()
        return super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


@contextmanager
def exact_spectral_norms(net: nn.Module):
    """Within the block, spectral layers train on their exact norms (``exact_norm``); on leaving
    it each divides by the exact norm of its final weights, so the network kept is the function
    that was optimised."""
    layers = [m for m in net.modules() if isinstance(m, SpectralLayer)]
    for m in layers:
        m.exact_norm, m._cache = True, None
    try:
        yield
    finally:
        for m in layers:
            m.exact_norm = False
            m.exact_scale()


def _transformed() -> bool:
    """True inside a torch.func transform (jacrev, vmap, jvp...), where a buffer may not be
    updated in place: the layer then divides by its stored ``scale``."""
    return bool(torch._C._are_functorch_transforms_active())


class AOLLayer(_DenseLayer):
    """h -> sigma(W diag(d) h + b), d_j = (sum_i |W^T W|_ji)^-1/2 (almost-orthogonal rescaling)."""

    def explicit(self) -> tuple[torch.Tensor, ...]:
        gram = (self.w.T @ self.w).abs().sum(dim=1)
        d = torch.where(gram > 0, gram.clamp_min(1e-300).rsqrt(), torch.zeros_like(gram))
        return (self.w * d[None, :],)


class SLLBlock(CachedWeights):
    """Residual h -> h - 2 W^T diag(t) sigma(W h + b), t_i = 1 / sum_j |W W^T|_ij e^(q_j - q_i),
    on a fixed width (the network pads its input and keeps the first outputs)."""

    def __init__(self, n_in: int, n_out: int, activation: str = "relu", last: bool = False):
        super().__init__()
        if n_in != n_out:
            raise ValueError("an SLL block keeps its width")
        self.w = nn.Parameter(torch.empty(n_out, n_in))
        nn.init.xavier_normal_(self.w)
        self.bias = nn.Parameter(torch.zeros(n_out))
        self.q = nn.Parameter(torch.zeros(n_out))
        self.act = make_activation(activation)

    def explicit(self) -> tuple[torch.Tensor, ...]:
        q = self.q.clamp(-20, 20)
        scaled = (self.w @ self.w.T).abs() * torch.exp(q[None, :] - q[:, None])
        s = scaled.sum(dim=1)
        t = torch.where(s > 0, 1.0 / s.clamp_min(1e-300), torch.zeros_like(s))
        return self.w, t

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        w, t = self.weights()
        return h - 2 * (self.act(h @ w.T + self.bias) * t) @ w

    def preactivation(self, h: torch.Tensor) -> torch.Tensor:
        """The activation's input without the bias (see :func:`~.network.data_dependent_biases`)."""
        return h @ self.weights()[0].T

    def certified_factor(self) -> float:
        with torch.no_grad():
            return sll_factor(*(_np(v) for v in self.explicit()))


def sll_factor(w: np.ndarray, t: np.ndarray) -> float:
    """A proven Lipschitz bound of h -> h - 2 W^T diag(t) sigma(W h + b), sigma slope in [0, 1].

    The Jacobian is I - 2 W^T T D W with D diagonal in [0, 1]; its norm is at most
    max(1, 2 lambda_max(W^T T W) - 1), with lambda_max proven by :func:`lipfit.exact.rigor.eigenvalue_upper`."""
    tw = t[:, None] * w  # one rounding per entry: relative u, charged below
    err = product_error(w.T, tw) * (1 + 2 * UNIT_ROUNDOFF) + UNIT_ROUNDOFF * float(
        np.linalg.norm(np.abs(w.T) @ np.abs(tw)))
    lam = eigenvalue_upper(w.T @ tw, err)
    return max(1.0, (2 * lam - 1) * (1 + 2 * UNIT_ROUNDOFF))


LAYERS: dict[str, type[CachedWeights]] = {
    "sandwich": SandwichLayer,
    "orthogonal": OrthogonalLayer,
    "spectral": SpectralLayer,
    "sll": SLLBlock,
    "aol": AOLLayer,
}
