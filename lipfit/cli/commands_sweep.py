"""`sweep`: a grid of fits on Dask."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from lipfit.cli._common import command, stderr


@command(example="lipfit sweep examples/sweep.yaml -o sweep_out   (then: lipfit sweep --report sweep_out --markdown)")
def sweep(
    spec: Annotated[Optional[str], typer.Argument(help="Sweep spec (YAML): datasets, grid, runs, certify, bound, simulate.")] = None,
    output: Annotated[Optional[str], typer.Option("-o", "--output", help="Output directory (models/, records/, data/).")] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a running Dask scheduler (default: a LocalCluster here).")] = None,
    workers: Annotated[Optional[int], typer.Option(help="LocalCluster worker processes (default: one per core).")] = None,
    report: Annotated[Optional[str], typer.Option("--report", help="Rebuild the table of a sweep directory from its records (runs nothing).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the records as JSON.")] = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print a Markdown table.")] = False,
    csv: Annotated[bool, typer.Option("--csv", help="Print CSV.")] = False,
) -> None:
    """Run a grid of fits (each certified, and bounded or simulated if asked) as Dask tasks:
    resumable, a failed task recorded and the rest run on."""
    from lipfit.cli._common import show_table
    from lipfit.cli._progress import progress_bar
    from lipfit.render.tables import sweep_view
    from lipfit.render.tabular import choose_format
    from lipfit.sweep.run import sweep_stage

    fmt = choose_format(as_json, markdown, csv)
    with progress_bar("sweep") as update:
        def progress(done: int, failed: int, pending: int, total: int) -> None:
            update({"step": done + failed, "total": total, "done": done, "failed": failed,
                    "queued or running": pending})

        records, summary = sweep_stage(spec, output, scheduler, workers, report, progress)
    for line in summary:
        stderr.print(line, markup=False)
    show_table(fmt, records, lambda: sweep_view(records))
    if report is None and any(r.get("status") != "done" for r in records):
        raise typer.Exit(1)
