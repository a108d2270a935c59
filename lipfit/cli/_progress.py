"""A rich progress display on stderr for backends' progress callbacks."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from lipfit.cli._common import stderr


def _describe(info: dict[str, Any]) -> str:
    parts = []
    for key, value in info.items():
        if key in ("step", "total"):
            continue
        parts.append(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}")
    return "  ".join(parts)


@contextmanager
def progress_bar(title: str) -> Iterator[Any]:
    """Yields a callback ``update(info)``; ``info`` may carry ``step`` and ``total``.  The bar
    appears with the first update, so a run refused before it starts prints only its error."""
    state: dict[str, Any] = {}

    def update(info: dict[str, Any]) -> None:
        if "bar" not in state:
            bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                           TextColumn("{task.fields[status]}"), TimeElapsedColumn(), console=stderr,
                           transient=False)
            bar.start()
            state["bar"], state["task"] = bar, bar.add_task(title, total=None, status="")
        state["bar"].update(state["task"], completed=info.get("step"), total=info.get("total"),
                            status=_describe(info))

    try:
        yield update
    finally:
        if "bar" in state:
            state["bar"].stop()
