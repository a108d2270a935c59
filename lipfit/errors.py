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


class LipfitWarning(UserWarning):
    """Something the user should know (e.g. merged duplicates); the CLI prints ``warning: ...``."""
