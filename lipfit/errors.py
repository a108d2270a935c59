"""Exceptions that the CLI turns into one ``error:`` line and an exit code.

``LipfitError`` is bad data or a failed run (exit 1); ``UsageError`` is a bad option, name or
combination on the command line (exit 2).  Library code raises these with a message that names
the bad value and, where there is a finite set, the valid choices.
"""

from __future__ import annotations

from collections.abc import Iterable


class LipfitError(Exception):
    """Bad input data or a failed run."""

    exit_code = 1


class UsageError(LipfitError):
    """An unknown option value, name or an invalid combination of options."""

    exit_code = 2


def unknown_choice(kind: str, value: str, choices: Iterable[str]) -> UsageError:
    """Build the standard "unknown X 'v'; valid choices: a, b, c" error."""
    valid = ", ".join(sorted(choices)) or "(none installed)"
    return UsageError(f"unknown {kind} '{value}'; valid choices: {valid}")


def number_or_keyword(option: str, value: object, keyword: str) -> float | str | None:
    """An option that takes a finite number >= 0 or one keyword (``--eps auto``,
    ``--lg estimate``): the float, the keyword, or None; anything else is a usage error."""
    if value is None or value == keyword:
        return value  # type: ignore[return-value]
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise UsageError(f"--{option} must be a number >= 0 or '{keyword}', got '{value}'") from None
    if not (v >= 0 and v != float("inf")):
        raise UsageError(f"--{option} must be a finite number >= 0 or '{keyword}', got {value}")
    return v


class LipfitWarning(UserWarning):
    """Something the user should know (e.g. merged duplicates); the CLI prints ``warning: ...``."""
