"""Proven bounds on the float64 evaluation error of a model graph over a box. That is how far
the values a backend delivers can be from the exact-arithmetic function its certificate
describes.

Every certified sup bound is a statement about that exact function f; the user receives the
float64 value f~.  :func:`graph_evaluation_error` bounds sup_{x in box} ||f~(x) - f(x)||_2 for a
:class:`~lipfit.exact.graph.Graph` evaluated in float64 in *any* summation order (BLAS blocking, fused
multiply-adds, a product of two stored matrices formed first — the Sandwich chain), by a
norm-wise running error analysis (Higham, "Accuracy and Stability of Numerical Algorithms",
2002, §3.5):

* an affine map fl(W h' + b) of a computed input h' with ||h' - h|| <= E is within
  ||W||_2 E + gamma_{k+2} (||W||_F (H + E) + ||b||) of W h + b, where H bounds ||h|| on the box
  (|fl(W h' + b) - (W h' + b)| <= gamma_{k+1} (|W||h'| + |b|) componentwise, and
  || |W||h'| ||_2 <= ||W||_F ||h'||_2);
* an activation is 1-Lipschitz coordinatewise and its libm evaluation is charged
  16 u (|z| + 1) per coordinate (every registered activation has |phi(z)| <= |z| + 1, and
  libm/SLEEF are within 3.5 ulp);
* a product P~ = fl(A B) applied in place of A (B z) adds gamma_{k+2} ||A||_F ||B||_F ||z||;
* H is carried as ||h~(c)|| + E + R with c the box's centre and R a bound on
  sup_x ||h(x) - h(c)|| (the product of the operations' spectral-norm bounds times the box's
  half-diagonal).

The bounds are loose by design (norm-wise, worst case over the box) and tiny for well-scaled
models (about 1e-12 for the paper's 6 x 128 LipNet); they grow with the outputs' magnitude,
which is the point: near 1e15 they are of order one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lipfit.exact.graph import Graph, Op
from lipfit.exact.rigor import UNIT_ROUNDOFF, gamma, inflate, spectral_norm_upper

#: charge per coordinate of an activation's libm evaluation, in units of (|z| + 1)
ACTIVATION_CHARGE = 16 * UNIT_ROUNDOFF


@dataclass
class _State:
    """The running bounds at one point of the graph: ``hc`` the float64 value at the centre,
    ``err`` a bound on ||h~(x) - h(x)|| for any x in the box and any evaluation order, ``radius``
    a bound on ||h(x) - h(c)||."""

    hc: np.ndarray
    err: float
    radius: float

    @property
    def size(self) -> float:
        """A bound on ||h(x)|| (exact) and, with ``err`` added, on ||h~(x)||."""
        return inflate(float(np.linalg.norm(self.hc)) + self.err + self.radius, 3)


def _fro(a: np.ndarray) -> float:
    return inflate(float(np.linalg.norm(a)), a.size + 1)


def _affine(st: _State, w: np.ndarray, b: np.ndarray | None) -> _State:
    """h -> h W^T + b (w of shape (k', k))."""
    norm = spectral_norm_upper(w)
    bias = 0.0 if b is None else _fro(b)
    local = gamma(w.shape[1] + 2) * (_fro(w) * (st.size + st.err) + bias)
    hc = st.hc @ w.T + (0.0 if b is None else b)
    return _State(hc, inflate(norm * st.err + local, 3), inflate(norm * st.radius, 1))


#: numpy forms of the graph's activations, for the value at the box's centre
_ACTIVATIONS = {
    "relu": lambda z: np.maximum(z, 0.0),
    "tanh": np.tanh,
    "sigmoid": lambda z: 1.0 / (1.0 + np.exp(-z)),
    "softplus": lambda z: np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z))),
    "elu": lambda z: np.where(z > 0, z, np.expm1(np.minimum(z, 0.0))),
    "leaky_relu": lambda z: np.where(z >= 0, z, 0.01 * z),
}


def _activation(st: _State, name: str) -> _State:
    k = st.hc.size
    local = ACTIVATION_CHARGE * (st.size + st.err + np.sqrt(k))
    return _State(_ACTIVATIONS[name](st.hc), inflate(st.err + local, 2), st.radius)


def _sandwich(st: _State, op: Op, pending: float) -> tuple[_State, _State]:
    """(the activation's output z, the op's output z W_out^T); ``pending`` is a charge carried
    into the pre-activation (a reassociated product of the op before)."""
    pre = _affine(st, op["weight_in"], op["bias"])
    pre.err = inflate(pre.err + pending, 1)
    z = _activation(pre, op["activation"])
    return z, _affine(z, op["weight_out"], None)


def _sll(st: _State, op: Op) -> _State:
    w, t = op["weight"], op["t"]
    z = _activation(_affine(st, w, op["bias"]), op["activation"])
    scaled = _State(z.hc * t, inflate(z.err * float(np.abs(t).max()) + UNIT_ROUNDOFF * z.size * float(np.abs(t).max()), 2),
                    inflate(z.radius * float(np.abs(t).max()), 1))
    v = _affine(scaled, 2.0 * w.T, None)
    hc = st.hc - v.hc
    local = UNIT_ROUNDOFF * (st.size + st.err + v.size + v.err)
    return _State(hc, inflate(st.err + v.err + local, 3), inflate(st.radius + v.radius, 1))


def _envelope(st: _State, op: Op) -> _State:
    """u_k = min_i (U_ik + L_k ||h - x_i||) and l_k alike (and their mean): L_k-Lipschitz in h,
    each term within gamma_{n+6} (|U_ik| + L_k d_i) of its exact value."""
    pts = np.asarray(op["points"], dtype=np.float64)
    consts = np.asarray(op["constants"], dtype=np.float64)
    d = np.sqrt(((st.hc[:, None, :] - pts[None]) ** 2).sum(axis=2))  # (1, N): from the centre
    far = inflate(inflate(float(d.max()) + st.radius, pts.shape[1] + 3) + st.err, 2)  # any x, any h~
    top = float(max(np.abs(op["upper"]).max(), np.abs(op["lower"]).max()))
    term = gamma(pts.shape[1] + 8) * (top + consts * far)  # per output, covering the mean's extra rounding
    lip = float(np.sqrt((consts**2).sum()))
    local = inflate(float(np.sqrt((term**2).sum())), consts.size + 2)
    u = (op["upper"][None] + consts * d[:, :, None]).min(axis=1)
    lw = (op["lower"][None] - consts * d[:, :, None]).max(axis=1)
    hc = {"mcshane": u, "whitney": lw}.get(op["kind"], 0.5 * (u + lw))
    return _State(hc, inflate(lip * st.err + local, 3), inflate(lip * st.radius, 1))


def graph_evaluation_error(graph: Graph, lo: np.ndarray, hi: np.ndarray, reassociated: bool = False,
                           extra: dict[int, float] | None = None) -> float:
    """A proven bound on sup_{x in [lo, hi]} ||f~(x) - f(x)||_2, f the exact-arithmetic function of
    the graph's float64 arrays and f~ any float64 evaluation of it (see the module docstring).

    ``reassociated``: the evaluator multiplies each Sandwich op's output matrix into the next
    op's input matrix first (charged).  ``extra``: absolute errors a backend's own evaluation adds
    after op k (e.g. a shift applied in two additions where the graph folds it into one bias),
    propagated through the rest of the graph."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    centre = (lo + hi) / 2
    radius = inflate(float(np.linalg.norm(hi - lo)) / 2, lo.size + 3)
    # the float centre is within an ulp of the exact one: fold that into the radius
    radius = inflate(radius + float(np.linalg.norm(np.spacing(np.abs(centre) + np.abs(hi - lo)))), 1)
    st = _State(centre[None, :], 0.0, radius)
    extra = extra or {}
    pending = 0.0  # the charge of a reassociated product, applied to the next op's pre-activation
    for k, op in enumerate(graph.ops):
        charge, pending = pending, 0.0
        if op.kind == "affine":
            st = _affine(st, op["weight"], op["bias"])
            st.err = inflate(st.err + charge, 1)
        elif op.kind == "activation":
            st = _activation(st, op["name"])
        elif op.kind == "sandwich":
            z, st = _sandwich(st, op, charge)
            nxt = graph.ops[k + 1] if k + 1 < len(graph.ops) else None
            if reassociated and nxt is not None and nxt.kind in ("sandwich", "affine"):
                w_next = nxt["weight_in"] if nxt.kind == "sandwich" else nxt["weight"]
                inner = op["weight_out"].shape[0]
                pending = gamma(inner + 2) * _fro(op["weight_out"]) * _fro(w_next) * (z.size + z.err)
        elif op.kind == "sll":
            st = _sll(st, op)
        else:
            st = _envelope(st, op)
        if k in extra:
            st.err = inflate(st.err + extra[k], 1)
    return inflate(st.err, 1)
