"""Report figures (matplotlib, an optional extra: ``pip install 'lipfit-certified[plot]'``).

* error over time of one or more simulations (the paper's Fig. 2);
* the learned model's error against measured trajectories, with the certified bound;
* one trajectory, model versus truth, per coordinate (Fig. 3);
* slices of the learned versus the true vector field over two coordinates, the others fixed
  (Fig. 4).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lipfit.errors import LipfitError
from lipfit.files.atomic import atomic_path


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise LipfitError("plots need matplotlib: pip install 'lipfit-certified[plot]'") from exc
    return plt


def _save(fig, path: Path) -> str:
    """Write the figure atomically (a reader sees the old file or the whole new one)."""

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, format=path.suffix.lstrip(".") or "png")
    return str(path)


def error_over_time(curves: Sequence[tuple[str, np.ndarray, np.ndarray]], path: Path, title: str) -> str:
    """curves: (label, t, mse(t)); log scale."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for label, t, mse in curves:
        ax.semilogy(t, np.where(np.asarray(mse, dtype=float) > 0, mse, np.nan), label=label)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"MSE of $\|x_f(t) - x_g(t)\|^2$")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    out = _save(fig, path)
    plt.close(fig)
    return out


#: bound values above this are left out of a log-scale figure (they would overflow its transform)
PLOT_CEILING = 1e30


def measured_errors(t: Sequence[np.ndarray], errors: Sequence[np.ndarray], bounds: Sequence[np.ndarray] | None,
                    delta: float | None, certified: bool, path: Path, title: str) -> str:
    """Each trajectory's error against its measurements over time (log scale), the sensor noise
    delta as a line, and the bound per trajectory (dashed) where there is one, up to
    :data:`PLOT_CEILING`."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for j, (tj, err) in enumerate(zip(t, errors)):
        ax.semilogy(tj, np.where(err > 0, err, np.nan), color="tab:blue", alpha=0.5, lw=1,
                    label="learned vs measured" if j == 0 else None)
        if bounds is not None:
            shown = np.where(np.asarray(bounds[j]) <= PLOT_CEILING, bounds[j], np.nan)
            ax.semilogy(tj, shown, "--", color="tab:red", alpha=0.6, lw=1,
                        label=("certified bound" if certified else "bound (NOT certified)") if j == 0 else None)
    if delta:
        ax.axhline(delta, color="black", lw=1, label=f"sensor noise delta = {delta:g}")
    ax.set_xlabel("time since the first sample [s]")
    ax.set_ylabel(r"$\|x_f(t_k) - \tilde x_k\|$")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    out = _save(fig, path)
    plt.close(fig)
    return out


def trajectory(t: np.ndarray, model: np.ndarray, truth: np.ndarray, names: Sequence[str], path: Path,
               title: str) -> str:
    """One trajectory: each coordinate over time, learned (dashed) versus true (solid)."""
    plt = _pyplot()
    n = model.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        ax.plot(t, truth[:, k], label="true system", color="black")
        ax.plot(t, model[:, k], "--", label="learned model", color="tab:red")
        ax.set_ylabel(names[k])
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="best")
    axes[-1, 0].set_xlabel("time t [s]")
    out = _save(fig, path)
    plt.close(fig)
    return out


def field_slices(model: Callable[[np.ndarray], np.ndarray], truth: Callable[[np.ndarray], np.ndarray] | None,
                 lo: np.ndarray, hi: np.ndarray, axes: tuple[int, int], fixed: dict[int, float],
                 in_names: Sequence[str], out_names: Sequence[str], path: Path, title: str,
                 n_grid: int = 61) -> str:
    """Contours of each output channel over two inputs, the others fixed: true, learned, |error|."""
    plt = _pyplot()
    a, b = axes
    ga, gb = np.meshgrid(np.linspace(lo[a], hi[a], n_grid), np.linspace(lo[b], hi[b], n_grid))
    x = np.zeros((ga.size, lo.size))
    for k, v in fixed.items():
        x[:, k] = v
    x[:, a], x[:, b] = ga.ravel(), gb.ravel()
    fm = model(x)
    rows = [("learned", fm)]
    if truth is not None:
        ft = truth(x)
        rows = [("true", ft), ("learned", fm), ("|error|", np.abs(fm - ft))]
    m = fm.shape[1]
    fig, grid = plt.subplots(len(rows), m, figsize=(3.3 * m, 2.9 * len(rows)), squeeze=False)
    for r, (label, vals) in enumerate(rows):
        for c in range(m):
            ax = grid[r, c]
            cs = ax.contourf(ga, gb, vals[:, c].reshape(ga.shape), levels=20, cmap="viridis")
            fig.colorbar(cs, ax=ax)
            ax.set_title(f"{label} {out_names[c]}")
            ax.set_xlabel(in_names[a])
            ax.set_ylabel(in_names[b])
    fixed_txt = ", ".join(f"{in_names[k]} = {v:g}" for k, v in fixed.items())
    fig.suptitle(f"{title} ({fixed_txt})")
    out = _save(fig, path)
    plt.close(fig)
    return out
