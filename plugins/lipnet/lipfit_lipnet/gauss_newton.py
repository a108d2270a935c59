"""Levenberg-Marquardt for the plain MLP's least-squares fit, solved in the data space.

The objective is F(theta) = sum_i ||r_i||^2 with r_i = f(x_i) - y_i (N times the MSE).  One step
solves the damped Gauss-Newton problem

    min_delta ||r + J delta||^2 + lam ||delta||^2,   delta = -J^T (K + lam I)^-1 r,

with J the (N m) x P Jacobian of the outputs by the parameters and K = J J^T.  P (about 83,000
for the paper's 6 x 128 network) is far larger than N m (1,581), so the step is taken in the
data space (the Woodbury form above) and no P x P matrix is ever formed.

For dense layers K needs no Jacobian either: the gradient of output o at point i with respect to
layer l's weight is the outer product of the back-propagated vector d_{l,o,i} and the layer's
input a_{l,i}, so K = sum_l (D_l D_l^T) * (A_l A_l^T + 1) (elementwise; the + 1 for the bias).
That costs m backward passes and a few (N m)^2 x width products; J^T v is one
vector-Jacobian product.

A step is kept only if it lowers F; lam is divided by 3 after a kept step and doubled (at most
``max_tries`` times per step) after a rejected one.  This converges fast for smooth activations
(tanh, softplus, ...); for ReLU networks the linearisation is poor and L-BFGS is the better
polish (docs/algorithms.md).  Memory is that of K: 8 (N m)^2 bytes.
"""

from __future__ import annotations

import math

import torch

from .network import MLPNet

LAM_MAX = 1e16        # damping beyond which no step can lower F any more: the polish stops
REL_PROGRESS = 1e-13  # a kept step that lowers F by less than this fraction ends the polish too


class LevenbergMarquardt:
    """The polish optimiser of the MLP baseline; ``state_dict`` holds the damping only."""

    def __init__(self, net: MLPNet, lam: float = 1e-2, max_tries: int = 60):
        if not isinstance(net, MLPNet):
            raise TypeError("Levenberg-Marquardt is implemented for the MLP baseline's dense layers")
        self.net = net
        self.lam = float(lam)
        self.max_tries = max_tries
        self.layers = list(net.hidden) + [net.out]
        self.params = [p for layer in self.layers for p in (layer.weight, layer.bias)]
        self.stalled = False  # set when no progress is left (see step): the caller stops

    def state_dict(self) -> dict:
        return {"lam": self.lam, "stalled": self.stalled}

    def load_state_dict(self, state: dict) -> None:
        self.lam = float(state["lam"])
        self.stalled = bool(state.get("stalled", False))

    def objective(self, x: torch.Tensor, y: torch.Tensor) -> float:
        """F(theta) = sum_i ||f(x_i) - y_i||^2."""
        with torch.no_grad():
            return float(((self.net(x) - y) ** 2).sum())

    def kernel(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(f(x), K = J J^T), the rows and columns of K ordered (output o, point i) as o N + i."""
        net = self.net
        h, acts, pre = x - net.x_shift, [], []
        for k, layer in enumerate(self.layers):
            acts.append(h.detach())
            z = layer(h)
            pre.append(z)
            h = net.act(z) if k < len(self.layers) - 1 else z
        f = h + net.y_shift
        n, m = f.shape
        back = [torch.autograd.grad(f[:, o].sum(), pre, retain_graph=o < m - 1) for o in range(m)]
        kern = torch.zeros(m * n, m * n, dtype=x.dtype, device=x.device)
        ones = torch.ones(n, n, dtype=x.dtype, device=x.device)
        for k, a in enumerate(acts):
            d = torch.cat([back[o][k] for o in range(m)])  # (m N) x width of layer k
            kern += (d @ d.T) * torch.addmm(ones, a, a.T).repeat(m, m)
        return f.detach(), kern

    def step(self, x: torch.Tensor, y: torch.Tensor) -> float:
        """One Levenberg-Marquardt step; returns F after it (unchanged when no damping up to
        ``LAM_MAX`` lowered it).  ``stalled`` is set when no step, or only a step that lowers F
        by less than ``REL_PROGRESS`` of it, was found: there is no progress left to make."""
        f0 = self.objective(x, y)
        f, kern = self.kernel(x)
        r = (f - y).T.reshape(-1)
        eye = torch.eye(kern.shape[0], dtype=x.dtype, device=x.device)
        saved = [p.detach().clone() for p in self.params]
        for _ in range(self.max_tries):
            chol, info = torch.linalg.cholesky_ex(kern + self.lam * eye)
            if int(info) == 0:
                v = torch.cholesky_solve(r[:, None], chol)[:, 0]
                grads = torch.autograd.grad(self.net(x), self.params, grad_outputs=v.reshape(y.shape[1], -1).T)
                with torch.no_grad():
                    for p, g in zip(self.params, grads):
                        p.sub_(g)  # theta - J^T (K + lam I)^-1 r
                f1 = self.objective(x, y)
                if math.isfinite(f1) and f1 < f0:
                    self.lam = max(self.lam / 3, 1e-12)
                    self.stalled = f0 - f1 <= REL_PROGRESS * f0  # converged to rounding
                    return f1
                with torch.no_grad():
                    for p, p0 in zip(self.params, saved):
                        p.copy_(p0)
            self.lam *= 2
            if self.lam > LAM_MAX:
                break
        self.stalled = True
        return f0
