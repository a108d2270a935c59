"""`sweep`: a grid of fits on Dask."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from ._common import command, stderr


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
    from ..errors import UsageError
    from .. import sweep as sw
    from ._common import print_json, stdout

    if sum([as_json, markdown, csv]) > 1:
        raise UsageError("choose one of --json, --markdown, --csv")
    if report is not None:
        if spec is not None or output is not None:
            raise UsageError("--report DIR reads a sweep directory; give no spec or -o with it")
        records = sw.read_records(report)
    else:
        from ..sweep_spec import load_spec

        if spec is None or output is None:
            raise UsageError("give a sweep spec and -o DIR (or --report DIR)")
        if workers is not None and workers < 1:
            raise UsageError(f"--workers must be >= 1, got {workers}")
        if workers is not None and scheduler is not None:
            raise UsageError("--workers sizes the LocalCluster; a --scheduler's cluster has its own workers")
        plan = load_spec(spec)
        from ._progress import progress_bar

        with progress_bar(f"sweep ({len(plan.tasks)} tasks)") as update:
            def progress(done: int, failed: int, pending: int, total: int) -> None:
                update({"step": done + failed, "total": total, "done": done, "failed": failed,
                        "queued or running": pending})

            records = sw.run_sweep(plan, output, scheduler, workers, progress)
        failed = [r for r in records if r.get("status") != "done"]
        skipped = sum(bool(r.get("skipped")) for r in records)
        stderr.print(f"{len(records) - len(failed)} of {len(records)} tasks done ({skipped} already done before), "
                     f"{len(failed)} failed; records in {output}/records", markup=False)
        for r in failed:
            stderr.print(f"failed: {r['task']}: {r.get('error', '')}", markup=False)
    if as_json:
        print_json(records)
    elif markdown:
        typer.echo(sw.to_markdown(records), nl=False)
    elif csv:
        typer.echo(sw.to_csv(records), nl=False)
    else:
        from rich.table import Table

        header, rows = sw.table(records)
        t = Table(title="lipfit sweep")
        for h in header:
            t.add_column(h, justify="left" if h in ("task", "status", "setup") else "right")
        for row in rows:
            t.add_row(*row)
        stdout().print(t)
    if report is None and any(r.get("status") != "done" for r in records):
        raise typer.Exit(1)
