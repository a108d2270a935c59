"""One table, four renderings: a rich table, Markdown, CSV, or the records as JSON.

A command that prints rows builds a :class:`TableView` from its records and hands it to
:func:`show` with the format the user chose; the numbers shown for reading and the
full-precision CSV come from the same records.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from rich.console import Console
from rich.table import Table

from lipfit.errors import UsageError
from lipfit.render.report import markdown_table


@dataclass(frozen=True)
class TableView:
    """What a table shows: ``rows`` formatted for reading, ``csv_rows`` at full precision."""

    title: str
    header: list[str]
    rows: list[list[str]]
    csv_header: list[str]
    csv_rows: list[list[Any]]
    left: tuple[str, ...] = ()
    """Columns aligned left (text); the others are numbers, aligned right."""
    caption: str | None = None
    notes: list[str] = field(default_factory=list)
    """Lines printed under the rich table only."""


def to_markdown(view: TableView) -> str:
    return markdown_table(view.header, view.rows) + (f"\n{view.caption}\n" if view.caption else "")


def to_csv(view: TableView) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(view.csv_header)
    w.writerows([["" if v is None else v for v in row] for row in view.csv_rows])
    return buf.getvalue()


def to_rich(view: TableView, console: Console) -> None:
    table = Table(title=view.title, caption=view.caption)
    for h in view.header:
        table.add_column(h, justify="left" if h in view.left else "right")
    for r in view.rows:
        table.add_row(*r)
    console.print(table)
    for line in view.notes:
        console.print(line, markup=False)


FORMATS = ("table", "json", "markdown", "csv")


def choose_format(as_json: bool = False, markdown: bool = False, csv: bool = False) -> str:
    """The one output format the flags ask for (``table`` when none); several is a usage error."""
    if sum([as_json, markdown, csv]) > 1:
        raise UsageError("choose one of --json, --markdown, --csv")
    return "json" if as_json else "markdown" if markdown else "csv" if csv else "table"


def show(fmt: str, records: Any, view: Callable[[], TableView], console: Console,
         write: Callable[[str], None]) -> None:
    """Print ``records`` as JSON (one document) or their ``view`` in ``fmt``."""
    if fmt == "json":
        write(json_text(records))
    elif fmt == "markdown":
        write(to_markdown(view()))
    elif fmt == "csv":
        write(to_csv(view()))
    else:
        to_rich(view(), console)


def json_text(obj: Any) -> str:
    """One JSON document (NaN refused; numpy scalars and arrays as numbers and lists)."""
    return json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n"


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Mapping):  # a typed result (lipfit.document.Document)
        return dict(o)
    raise TypeError(f"cannot serialise {type(o).__name__}")
