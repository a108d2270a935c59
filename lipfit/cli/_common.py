"""Shared CLI plumbing: the Typer app, error handling, consoles and output helpers.

Heavy libraries (numpy, h5py, scipy, torch) are imported inside commands, never here, so that
``lipfit --help`` and shell completion stay fast.
"""

from __future__ import annotations

import functools
import os
import sys
import warnings
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console

from lipfit._version import __version__
from lipfit.errors import LipfitError, UsageError

app = typer.Typer(
    name="lipfit",
    help="Lipschitz-minimal interpolation with certified Lipschitz constants and error bounds.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

stderr = Console(stderr=True, highlight=False, soft_wrap=True)

#: how every command reads --lg (one convention; lipfit converts to the model's metric)
LG_NORM = ("in the Euclidean norm of the raw inputs (outputs Euclidean; lipfit converts it to the model's metric "
           "and says so), or per-input constants l1,...,ln (|g(x)-g(x')| <= sum_j l_j |x_j - x'_j|)")


def _show_flags_as_flags() -> None:
    """Typer's rich help (0.2x) labels boolean flags ``<bool>`` as if they took a value; a flag
    takes none, so its type column is left empty (the plain-text help already does this)."""
    from typer.core import TyperOption

    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None or getattr(shown, "_lipfit_flags", False):
        return

    def display_type_rich(self: TyperOption, ctx: Any) -> str | None:
        return None if self.is_flag else shown(self, ctx)

    display_type_rich._lipfit_flags = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_show_flags_as_flags()


def stdout() -> Console:
    """Tables on stdout; when it is a pipe or file (no terminal width), use a wide page so
    tables are not truncated."""
    return Console(highlight=False, soft_wrap=True, width=None if sys.stdout.isatty() else 160)


def debug_enabled() -> bool:
    return os.environ.get("LIPFIT_DEBUG", "") not in ("", "0")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    stderr.print(f"warning: {message}", markup=False)


def error_line(message: str) -> None:
    stderr.print(f"error: {message}", markup=False)


def command(name: str | None = None, example: str = "", **kwargs: Any) -> Callable:
    """Register a command whose library errors become one ``error:`` line and an exit code."""

    def decorate(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kw: Any) -> Any:
            warnings.showwarning = _show_warning
            try:
                return fn(*args, **kw)
            except (typer.Exit, typer.Abort):
                raise
            except LipfitError as exc:
                if debug_enabled():
                    raise
                error_line(str(exc))
                raise typer.Exit(exc.exit_code) from None
            except KeyboardInterrupt:
                error_line("interrupted")
                raise typer.Exit(130) from None
            except MemoryError:
                error_line("out of memory")
                raise typer.Exit(1) from None
            except Exception as exc:  # a bug: say so in one line; --debug shows the traceback
                if debug_enabled():
                    raise
                error_line(f"internal error: {type(exc).__name__}: {exc} (run with --debug for a traceback)")
                raise typer.Exit(1) from None

        epilog = f"Example:  {example}" if example else None
        app.command(name, epilog=epilog, **kwargs)(wrapper)
        return fn

    return decorate


def only_with(owner: str, given: dict[str, Any]) -> None:
    """Refuse, naming the first, any option in ``given`` (flag -> value) that is set (not None)
    although it applies only with ``owner``."""
    for flag, value in given.items():
        if value is not None:
            raise UsageError(f"{flag} applies only with {owner}")


def print_json(obj: Any) -> None:
    """Exactly one JSON document on stdout."""
    from lipfit.render.tabular import json_text

    sys.stdout.write(json_text(obj))
    sys.stdout.flush()


def show_table(fmt: str, records: Any, view: Callable[[], Any]) -> None:
    """Print ``records`` in the chosen format (:func:`lipfit.render.tabular.show`) on stdout."""
    from lipfit.render.tabular import show

    show(fmt, records, view, stdout(), lambda text: typer.echo(text, nl=False))


def version_callback(value: bool) -> None:
    if value:
        typer.echo(f"lipfit {__version__}")
        raise typer.Exit()
