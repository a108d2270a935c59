"""`sample`, `info` and `backends`."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from lipfit.cli._common import command, print_json, stderr, stdout

Out = Annotated[Optional[str], typer.Option("-o", "--output", help="Output file (default: stdout, if not a terminal).")]


@command(example="lipfit sample --domain examples/box.yaml --grid 3 --n 500 --seed 0 -o data.h5")
def sample(
    domain: Annotated[Optional[str], typer.Option(help="Domain YAML (a box with named coordinates).")] = None,
    generator: Annotated[Optional[str], typer.Option(help="NAME, module:function or file.py:function.")] = None,
    grid: Annotated[Optional[int], typer.Option(help="K grid points per axis, endpoints included.")] = None,
    n: Annotated[int, typer.Option("--n", help="Number of points drawn by --scheme.")] = 0,
    scheme: Annotated[str, typer.Option(help="uniform, sobol, halton or maximin.")] = "uniform",
    noise: Annotated[Optional[float], typer.Option(help="Bounded noise: ||y - g(x)|| <= EPS (recorded as eps-bar).")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Random seed (drawn and recorded if omitted).")] = None,
    from_file: Annotated[Optional[str], typer.Option("--from", help="Import measurements: .csv, .npy, .npz or .h5.")] = None,
    inputs: Annotated[Optional[str], typer.Option(help="With --from: input columns (names or indices, comma-separated).")] = None,
    outputs: Annotated[Optional[str], typer.Option(help="With --from: output columns.")] = None,
    time_limit: Annotated[Optional[float], typer.Option(
        help="Seconds for the exact L_data search; past it a certified bracket [lower, upper] is stored.")] = None,
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a Dask scheduler whose workers compute L_data (tile-pair tasks).")] = None,
    output: Out = None,
) -> None:
    """Sample a generator on a box (grid and/or a design), or import measurements, into a dataset."""
    from lipfit.data.dataset import write_dataset
    from lipfit.data.sampling import sample_stage
    from lipfit.files.hdf5 import refuse_terminal

    refuse_terminal(output)
    done = sample_stage(domain, generator, grid, n, scheme, noise, seed, from_file, inputs, outputs, time_limit,
                        scheduler)
    ds = done.dataset
    stderr.print(done.note, markup=False)
    prov = ds.provenance
    where = write_dataset(output, ds, prov)
    if ds.lipschitz_data == ds.lipschitz_data_upper:
        stderr.print(f"L_data = {ds.lipschitz_data:.6g} (exact); wrote {where}", markup=False)
    else:
        stderr.print(f"L_data in [{ds.lipschitz_data:.6g}, {ds.lipschitz_data_upper:.6g}] (certified bracket: "
                     f"the exact search passed --time-limit); wrote {where}", markup=False)


@command(example="lipfit info data.h5 --json")
def info(
    file: Annotated[Optional[str], typer.Argument(help="A lipfit file (default: stdin).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Describe a lipfit dataset, model or trajectories file."""
    from lipfit.render.describe import describe
    from lipfit.render.report import render_info

    summary = describe(file)
    if as_json:
        print_json(summary)
    else:
        render_info(summary, stdout())


@command(example="lipfit backends --json")
def backends(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    check: Annotated[bool, typer.Option("--check", help="Also import each backend and report failures.")] = False,
) -> None:
    """List installed backends (read from plugin metadata; nothing is imported without --check)."""
    from lipfit.cli._common import show_table
    from lipfit.fitting.backend import backend_rows
    from lipfit.render.tables import backends_view
    from lipfit.render.tabular import choose_format

    rows = backend_rows(check)
    show_table(choose_format(as_json), rows, lambda: backends_view(rows))
