"""What a bound assumes, and whether each assumption is known to hold.

Every bound lipfit reports lists its assumptions; it is labelled *certified* only when each of
them holds: ``proven`` (lipfit proved it), or ``given`` (the user stated it, e.g. ``--lg``, or it
is a registered property of a built-in system).  ``violated`` means lipfit proved it false;
``unknown`` that it could not decide; ``assumed`` that the bound takes it without anyone's word
(a noise bound of 0 that nobody gave).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

HOLDS = ("proven", "given")
STATUSES = HOLDS + ("violated", "unknown", "assumed")


@dataclass(frozen=True)
class Assumption:
    key: str
    text: str
    status: str
    detail: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"assumption status '{self.status}'; valid: {', '.join(STATUSES)}")

    @property
    def holds(self) -> bool:
        return self.status in HOLDS

    def to_json(self) -> dict[str, Any]:
        return {"key": self.key, "text": self.text, "status": self.status, "detail": self.detail}


def union(*groups: list[Assumption]) -> list[Assumption]:
    """All assumptions of several bounds, each once (by key, first occurrence kept)."""
    seen: dict[str, Assumption] = {}
    for group in groups:
        for a in group:
            seen.setdefault(a.key, a)
    return list(seen.values())


def certified(assumptions: list[Assumption]) -> bool:
    return all(a.holds for a in assumptions)


def labelled(assumptions: list[Assumption]) -> dict[str, Any]:
    """JSON fields of a bound: ``assumes`` (texts), ``assumptions`` (full), ``certified``, and
    ``not_certified_because`` (the failing ones, or null)."""
    failing = [f"{a.text}: {a.status}" + (f" ({a.detail})" if a.detail else "") for a in assumptions if not a.holds]
    return {"assumes": [a.text for a in assumptions], "assumptions": [a.to_json() for a in assumptions],
            "certified": certified(assumptions), "not_certified_because": "; ".join(failing) or None}


def lipschitz_of_truth(value: float, source: str, note: str) -> Assumption:
    status = {"user": "given", "system": "proven"}.get(source, "unknown")
    if source == "estimated" and not note.startswith("not certified"):
        note = f"not certified: l_g estimated ({note})"
    return Assumption("l_g", f"the true g is {value:.6g}-Lipschitz on D", status, note)


def noise_bound(ds) -> Assumption:
    """The dataset's noise bound (per-sample eps_i where it has them, eps-bar their maximum)."""
    text = (f"every ||y_i - g(x_i)|| <= {ds.noise_bound:g}" if ds.noise_bounds is None
            else f"every ||y_i - g(x_i)|| <= eps_i (per-sample bounds, largest {ds.noise_bound:g})")
    if ds.noise_assumed:
        return Assumption("noise", text, "assumed",
                          "assuming noise 0: the data came with no noise bound (give --noise when importing)")
    if ds.noise_source == "trajectories":
        how = ds.design.get("trajectories", {})
        tau = float(how.get("time_error", 0.0))
        stamps = (f"time stamps within {tau:g} of the true times" if tau > 0
                  else "time stamps exact (no --time-error budget was given)")
        derived = (f"derivative bounds proven from trajectories with sensor noise {how.get('noise', 0):g}, "
                   f"{stamps}, and l_g = {how.get('lg', float('nan')):.6g} (g that Lipschitz on a convex set "
                   "holding the paths and the measurements)")
        if how.get("lg_source") != "given":
            return Assumption("noise", text, "unknown", f"{derived}, but l_g was estimated, not given")
        return Assumption("noise", text, "given", f"{derived} (given with sample --from-trajectories)")
    detail = {"sampled": "noise drawn by lipfit inside that bound", "given": "noise bound given with the data",
              "unrecorded": "noise bound stored in the file (its origin was not recorded)"}[ds.noise_source]
    return Assumption("noise", text, "given", detail)


def evaluation_accuracy(error: float | None) -> Assumption:
    """The delivered float64 values are close to the certified function (``error``: the
    backend's proven bound over D, see :mod:`lipfit.exact.forward_error`; None: no bound)."""
    text = "predict's float64 values are within the charged evaluation error of the certified function on D"
    if error is None:
        return Assumption("evaluation", text, "unknown",
                          "the backend bounds no float evaluation error (e.g. Kirszbraun's values solve a QP "
                          "to a tolerance), so the delivered values are not proven close to the certified function")
    return Assumption("evaluation", text, "proven", f"running error bound {error:.3g}, charged to every sup bound")


def lipschitz_of_model(l_f: float) -> Assumption:
    return Assumption("l_f", f"the model is {l_f:.6g}-Lipschitz (global)", "proven", "the model's certificate")


def stays_in_domain(key: str, whose: str, result: dict[str, Any] | None, why_none: str) -> Assumption:
    """From :func:`lipfit.bounds.invariance.box_invariance` (None when it could not be run)."""
    text = f"{whose} trajectories that start in D stay in D"
    if result is None:
        return Assumption(key, text, "unknown", why_none)
    status = result["status"]
    if status == "proven":
        return Assumption(key, text, "proven", "the field points into D on every face (certified face test)")
    if status == "violated":
        return Assumption(key, text, "violated",
                          f"the field points out of D on the face {result['face']} at {_point(result['point'])}")
    return Assumption(key, text, "unknown", f"face {result['face']}: {result.get('reason', 'undecided')}")


def _point(p) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in p) + ")"
