"""`sample --from-trajectories` as a function: measured trajectories into a dataset of chords
with proven per-sample derivative bounds (:mod:`lipfit.data.chords`), l_g given or estimated."""

from __future__ import annotations

from typing import Any

import numpy as np

from lipfit.bounds.lg_estimate import ESTIMATOR, estimate
from lipfit.data.chords import chord_samples
from lipfit.data.dataset import Dataset, with_provenance
from lipfit.data.sampling import Sampled
from lipfit.data.trajectories import Measured, chord_dataset, read_trajectories
from lipfit.domain import DomainSpec, load_domain
from lipfit.errors import UsageError, number_or_keyword
from lipfit.files.provenance import make_provenance, sha256_file

#: strides of the first pass of ``--lg estimate`` (short chords stay close to g(x~_k))
ESTIMATE_STRIDES = 4


def parse_stride(value: Any) -> int | str:
    """``--stride``: ``auto`` or an integer >= 1."""
    if value is None or value == "auto":
        return "auto"
    try:
        s = int(str(value))
    except ValueError:
        raise UsageError(f"--stride must be 'auto' or an integer >= 1, got '{value}'") from None
    if s < 1:
        raise UsageError(f"--stride must be 'auto' or an integer >= 1, got {s}")
    return s


def estimate_lg(measured: Measured, delta: float, seed: int = 0) -> dict[str, Any]:
    """An estimate (not a bound) of g's Lipschitz constant from the trajectories: the chords of
    strides up to :data:`ESTIMATE_STRIDES` with l_g = 0 (their sensor bound only), then the
    extreme-value estimator of :mod:`lipfit.bounds.lg_estimate` on those samples."""
    best = None
    for s in range(1, ESTIMATE_STRIDES + 1):
        ch = chord_samples(measured.times, measured.states, delta, 0.0, s)
        if best is None or np.median(ch.eps) < np.median(best.eps):
            best = ch
    assert best is not None
    _, first = np.unique(best.x, axis=0, return_index=True)
    e = estimate(best.x[first], best.d[first], float(np.median(best.eps[first])), seed)
    return {"value": float(e["value"]), "estimator": f"{ESTIMATOR}, on chords of stride <= {ESTIMATE_STRIDES}",
            "lower_of_chords": float(e["lower_certified"])}


def trajectories_stage(path: str, time: str | None = None, states: str | None = None, trajectory: str | None = None,
                       noise: float | None = None, lg: float | str | None = None, stride: Any = "auto",
                       domain: str | DomainSpec | None = None, time_limit: float | None = None,
                       seed: int = 0, time_error: float = 0.0) -> Sampled:
    """Read the trajectory file (:func:`lipfit.data.trajectories.read_trajectories`) and make the
    dataset of (x~_k, d_k) with the proven bound of each sample, for sensor noise ``noise`` (delta:
    every ||x~_k - x(t_k)|| <= it) and ``lg`` (l_g, a bound on g's Lipschitz constant; ``estimate``:
    estimated from the data, and the bounds are then not certified); ``time_error``: a bound on
    every time stamp's error (0: the stamps are taken as exact, a premise the dataset records)."""
    if noise is None:
        raise UsageError("--from-trajectories needs --noise DELTA: the sensor's bound on ||measured - true state|| "
                         "(0 if the states are exact)")
    lg_value = number_or_keyword("lg", lg, "estimate")
    if lg_value is None:
        raise UsageError("--from-trajectories needs --lg L (a bound on the Lipschitz constant of the true field) "
                         "or --lg estimate (then the derivative bounds are not certified)")
    stride_value = parse_stride(stride)
    spec = load_domain(domain) if isinstance(domain, str) else domain
    measured = read_trajectories(path, time, states, trajectory)
    extra: dict[str, Any] = {"file": path}
    if lg_value == "estimate":
        est = estimate_lg(measured, float(noise), seed)
        lg_num, lg_source = est["value"], "estimated"
        extra["lg_estimate"] = est
    else:
        if not lg_value >= 0:
            raise UsageError(f"--lg must be >= 0, got {lg_value}")
        lg_num, lg_source = float(lg_value), "given"
    box = spec.box if spec is not None else None
    source = "domain file" if spec is not None else "bounding box of the measured states"
    if not (time_error >= 0 and np.isfinite(time_error)):
        raise UsageError(f"--time-error must be a finite number >= 0, got {time_error}")
    ds, dropped = chord_dataset(measured, float(noise), lg_num, stride_value, box, lg_source, source, time_limit, extra,
                                float(time_error))
    options = {"from_trajectories": path, "time": time, "states": states, "trajectory": trajectory, "noise": noise,
               "lg": lg, "stride": stride_value, "domain": domain if isinstance(domain, str) else None,
               "time_limit": time_limit, "time_error": time_error}
    hashes = {path: sha256_file(path)}
    if isinstance(domain, str):
        hashes[domain] = sha256_file(domain)
    ds = with_provenance(ds, make_provenance("sample", options, seed if lg_source == "estimated" else None, hashes))
    return Sampled(ds, _note(ds, measured, dropped, lg_num, lg_source))


def _note(ds: Dataset, measured: Measured, dropped: dict[str, int], lg: float, lg_source: str) -> str:
    info = ds.design["trajectories"]["eps"]
    gone = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in dropped.items() if v)
    lg_text = f"l_g = {lg:.6g} " + ("given" if lg_source == "given" else "ESTIMATED: the bounds are NOT certified")
    tau = ds.design["trajectories"].get("time_error", 0.0)
    lg_text += f"; time stamps within {tau:g}" if tau > 0 else "; time stamps taken as exact (--time-error T charges jitter)"
    return (f"{ds.n_points} derivative samples from {len(measured.times)} trajectories ({measured.n_samples} "
            f"measured states{'; dropped ' + gone if gone else ''}); proven bounds eps_k: median "
            f"{info['median']:.3g}, max {info['max']:.3g} ({lg_text})")
