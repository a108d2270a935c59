"""A rich progress display on stderr for backends' progress callbacks."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from ._common import stderr


def _describe(info: dict[str, Any]) -> str:
    parts = []
    for key, value in info.items():
        if key in ("step", "total"):
            continue
        parts.append(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}")
    return "  ".join(parts)


@contextmanager
def progress_bar(title: str) -> Iterator[Any]:
    """Yields a callback ``update(info)``; ``info`` may carry ``step`` and ``total``."""
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[status]}"),
                  TimeElapsedColumn(), console=stderr, transient=False) as bar:
        task = bar.add_task(title, total=None, status="")

        def update(info: dict[str, Any]) -> None:
            bar.update(task, completed=info.get("step"), total=info.get("total"), status=_describe(info))

        yield update
