"""The `lipfit` command line: a thin layer that parses, calls library functions and renders.

Internal to lipfit (its public surface: ``lipfit``, ``lipfit.plugin``, ``lipfit.stages``,
``lipfit.sklearn``): names here may move between releases.
"""

from __future__ import annotations

import os
from typing import Annotated

import typer

from lipfit.cli import commands_data, commands_model, commands_sweep  # noqa: F401  (register the commands)
from lipfit.cli._common import app, version_callback


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=version_callback, is_eager=True, help="Show the version.")
    ] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
) -> None:
    """lipfit: fit functions and vector fields with a certified Lipschitz constant, certify them,
    simulate them and bound their error.

    Pipeline: lipfit sample --domain examples/box.yaml --grid 3 --n 500 | lipfit fit | lipfit certify
    """
    if debug:
        os.environ["LIPFIT_DEBUG"] = "1"


def main() -> None:
    app()


__all__: list[str] = []
