"""Measured trajectories (`sample --from-trajectories`, `simulate --against`): reading them, and
the dataset of chords with proven derivative bounds that they give.

A trajectory file is a table in long format (CSV, NPY, NPZ or HDF5, read as in
:mod:`lipfit.data.importing`, nothing executed): a time column, state columns and optionally a
trajectory id column; each trajectory's rows in strictly increasing time (irregular steps allowed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lipfit.data.chords import Chords, chord_samples
from lipfit.data.dataset import Dataset, make_dataset
from lipfit.data.lipdata import rows_certainly_distinct
from lipfit.data.importing import Table, read_table, select_columns
from lipfit.domain import Box
from lipfit.errors import LipfitError, UsageError

TIME_NAMES = ("t", "time")


@dataclass(frozen=True)
class Measured:
    """Trajectories as measured: per trajectory its times (K_j,) and states (K_j, n)."""

    times: list[np.ndarray]
    states: list[np.ndarray]
    ids: list[str]
    state_names: tuple[str, ...]
    time_name: str

    @property
    def n_samples(self) -> int:
        return int(sum(len(t) for t in self.times))


def _column(spec: str | None, cols: tuple[str, ...], option: str) -> int | None:
    if spec is None:
        return None
    picked = select_columns(spec, cols, option)
    if len(picked) != 1:
        raise UsageError(f"{option} names one column, got {len(picked)}")
    return picked[0]


def read_trajectories(path: str, time: str | None = None, states: str | None = None,
                      trajectory: str | None = None) -> Measured:
    """Read a long-format trajectory table.  ``time``: the time column (default: one named ``t``
    or ``time``, else the first); ``trajectory``: the id column (default: none, one trajectory);
    ``states``: the state columns (default: all others).  One-line errors for NaN, a trajectory of
    one point, or times that do not increase."""
    table = read_table(path)
    if not isinstance(table, Table):
        raise LipfitError(f"'{path}': expected a table of time and state columns, not arrays 'x' and 'y'")
    cols = table.columns
    t_col = _column(time, cols, "--time")
    if t_col is None:
        named = [k for k, c in enumerate(cols) if c.lower() in TIME_NAMES]
        t_col = named[0] if named else 0
    id_col = _column(trajectory, cols, "--trajectory")
    if id_col == t_col:
        raise UsageError("--trajectory and --time name the same column")
    used = {t_col} | ({id_col} if id_col is not None else set())
    s_cols = select_columns(states, cols, "--states") if states else [k for k in range(len(cols)) if k not in used]
    if not s_cols:
        raise LipfitError(f"'{path}': no state columns (columns: {', '.join(cols)})")
    if used & set(s_cols):
        raise UsageError("a state column cannot also be the time or the trajectory column")
    values = table.values
    bad = np.flatnonzero(~np.all(np.isfinite(values[:, [t_col, *s_cols] + ([id_col] if id_col is not None else [])]),
                                 axis=1))
    if bad.size:
        raise LipfitError(f"'{path}': NaN or inf in {bad.size} row(s), first at data row {int(bad[0])} (0-based)")
    ids = values[:, id_col] if id_col is not None else np.zeros(values.shape[0])
    uniq, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    key = np.argsort(np.argsort(first))[inverse.ravel()]  # trajectories in the order they first appear
    grouped = np.split(np.argsort(key, kind="stable"), np.cumsum(np.bincount(key))[:-1])
    times, stat, names = [], [], []
    for v, rows in zip(uniq[np.argsort(first)], grouped):
        label = f"{v:g}" if id_col is not None else "0"
        if rows.size < 2:
            raise LipfitError(f"'{path}': trajectory {label} has {rows.size} point; each trajectory needs at least 2")
        t = values[rows, t_col]
        step = np.diff(t)
        if not np.all(step > 0):
            r = int(rows[int(np.argmax(~(step > 0))) + 1])
            raise LipfitError(f"'{path}': trajectory {label}: times do not increase at data row {r} (0-based); "
                              "sort each trajectory's rows by time, without repeats")
        times.append(t)
        stat.append(values[rows][:, s_cols])
        names.append(label)
    return Measured(times, stat, names, tuple(cols[k] for k in s_cols), cols[t_col])


def chord_dataset(measured: Measured, delta: float, lg: float, stride: int | str, box: Box | None,
                  lg_source: str, domain_source: str, time_limit: float | None = None,
                  extra: dict[str, Any] | None = None, time_error: float = 0.0) -> tuple[Dataset, dict[str, int]]:
    """The dataset of (x~_k, d_k) with per-sample bounds eps_k (:mod:`lipfit.data.chords`);
    samples outside ``box`` (None: the measurements' bounding box) are dropped, and of samples
    at one repeated state the one with the least eps_k is kept.  Returns it and the drop counts."""
    ch = chord_samples(measured.times, measured.states, delta, lg, stride, time_error)
    dropped = {"phi_at_least_1": ch.dropped_phi, "outside_domain": 0, "repeated_state": 0}
    if ch.x.shape[0] == 0:
        raise LipfitError("no sample has a derivative bound (phi >= 1 at every stride): the steps are too long "
                          f"for l_g = {lg:g}; sample more often or give a smaller --lg if one holds")
    if box is None:
        box = Box.bounding(ch.x, measured.state_names)
    elif box.dim != ch.x.shape[1]:
        raise LipfitError(f"the domain has {box.dim} coordinates but the trajectories have {ch.x.shape[1]} states")
    keep = box.contains(ch.x)
    dropped["outside_domain"] = int((~keep).sum())
    if not keep.any():
        raise LipfitError("every measured state lies outside the domain")
    ch = _subset(ch, keep)
    ch, dropped["repeated_state"] = _least_at_repeats(ch)
    eps = ch.eps
    design = {"trajectories": {
        "n_trajectories": len(measured.times), "n_measured": measured.n_samples, "noise": float(delta),
        "lg": float(lg), "lg_source": lg_source, "time_error": float(time_error), "stride": stride if stride == "auto" else int(stride),
        "dropped": dropped, "time": measured.time_name, **(extra or {}),
        "eps": {"max": float(eps.max()), "median": float(np.median(eps)), "min": float(eps.min()),
                "argmax": {"trajectory": measured.ids[int(ch.trajectory[int(np.argmax(eps))])],
                           "time": float(ch.time[int(np.argmax(eps))]),
                           "stencil": [int(v) for v in ch.stencil[int(np.argmax(eps))]]}},
        "stencils": {"median_width": float(np.median(ch.stencil.sum(axis=1))),
                     "max_width": int(ch.stencil.sum(axis=1).max())},
    }}
    names = tuple(f"d{name}/dt" for name in measured.state_names)
    ds = make_dataset(ch.x, ch.d, Box(box.lower, box.upper, measured.state_names), names, None, None,
                      domain_source, time_limit=time_limit, design=design, noise_source="trajectories",
                      noise_bounds=eps)
    return ds, dropped


def _subset(ch: Chords, keep: np.ndarray) -> Chords:
    return Chords(ch.x[keep], ch.d[keep], ch.eps[keep], ch.trajectory[keep], ch.time[keep], ch.stencil[keep],
                  ch.phi[keep], ch.dropped_phi)


def _least_at_repeats(ch: Chords) -> tuple[Chords, int]:
    """One sample per distinct state: the one with the least bound (each pair's bound holds, but
    two chords at one state would make L_data infinite)."""
    if rows_certainly_distinct(ch.x):
        return ch, 0
    _, group = np.unique(ch.x, axis=0, return_inverse=True)
    group = group.ravel()
    if group.max() + 1 == group.size:
        return ch, 0
    order = np.lexsort((ch.eps, group))
    first = np.ones(order.size, dtype=bool)
    first[1:] = group[order][1:] != group[order][:-1]
    keep = np.zeros(group.size, dtype=bool)
    keep[order[first]] = True
    return _subset(ch, keep), int((~keep).sum())
