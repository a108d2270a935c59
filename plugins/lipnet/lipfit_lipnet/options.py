"""The fit options of the torch backends, declared as :class:`~lipfit.plugin.FitOptions`
dataclasses: the network's shape and the run's controls, and every training setting of
:class:`~.training.Settings` (its type and help taken from there)."""

from __future__ import annotations

import typing
from dataclasses import fields, make_dataclass
from typing import Any

from lipfit.plugin import FitOptions, option, option_help

from .training import Settings

#: the options both torch backends take beside the training settings, with their types
COMMON: dict[str, Any] = {"width": int, "depth": int, "activation": str, "steps": int, "seed": int, "device": str,
                          "resume": str, "time_limit": float}
#: the LipNet's own: its layer, the paper's slack rho and the tolerance (parsed by lipfit)
LIPNET_OWN: dict[str, Any] = {"layer": str, "rho": float, "eps": float | str}


def options_class(name: str, own: dict[str, Any], without: set[str]) -> type[FitOptions]:
    """A frozen :class:`FitOptions` dataclass: ``own`` (name -> type, help from lipfit's
    declaration) and the settings, less those named in ``without``; every field None by default."""
    hints = typing.get_type_hints(Settings)
    spec = [(k, t | None, option(option_help(k))) for k, t in own.items()]
    spec += [(f.name, hints[f.name] | None, option(f.metadata["help"])) for f in fields(Settings) if f.name not in without]
    cls = make_dataclass(name, spec, bases=(FitOptions,), frozen=True)
    cls.__module__ = __name__
    return cls


LipNetOptions = options_class("LipNetOptions", {**LIPNET_OWN, **COMMON}, {"weight_decay", "history_every", "precision"})
MLPOptions = options_class("MLPOptions", COMMON, {"bias_init"})
