"""`sample`, `info` and `backends`."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from lipfit.cli._common import LG_NORM, command, only_with, print_json, stderr, stdout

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
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a Dask scheduler whose workers compute L_data (tile-pair tasks); with --adaptive, they evaluate the generator.")] = None,
    adaptive: Annotated[bool, typer.Option("--adaptive", help="Measure where the certified bound is largest until it is <= --target (--n/--grid/--scheme: the starting design, default 2^(n+1) Sobol points).")] = False,
    target: Annotated[Optional[float], typer.Option(help="With --adaptive: the certified sup error bound to reach.")] = None,
    lg: Annotated[Optional[str], typer.Option(help="Lipschitz constant l_g of the true function " + LG_NORM + ". With --adaptive: default the generator's known one; with --from-trajectories: a number (on a convex set holding the paths), or 'estimate' (not certified).")] = None,
    batch: Annotated[int, typer.Option(help="With --adaptive: points measured per round.")] = 16,
    method: Annotated[str, typer.Option(help="With --adaptive: the method refitted each round.")] = "midpoint",
    max_n: Annotated[int, typer.Option(help="With --adaptive: stop at this many points.")] = 10_000,
    as_json: Annotated[bool, typer.Option("--json", help="With --adaptive: print the history (N, certified bound) as JSON.")] = False,
    from_trajectories: Annotated[Optional[str], typer.Option("--from-trajectories", help="Measured trajectories (long format: time, states, optional id; .csv, .npy, .npz or .h5) into derivative samples with proven bounds; needs --noise (sensor bound) and --lg.")] = None,
    time: Annotated[Optional[str], typer.Option(help="With --from-trajectories: the time column (default: 't' or 'time', else the first).")] = None,
    states: Annotated[Optional[str], typer.Option(help="With --from-trajectories: the state columns (default: all others).")] = None,
    trajectory: Annotated[Optional[str], typer.Option(help="With --from-trajectories: the trajectory id column (default: one trajectory).")] = None,
    stride: Annotated[str, typer.Option(help="With --from-trajectories: chord half-width in samples, or 'auto' (per sample, the least bound).")] = "auto",
    time_error: Annotated[Optional[float], typer.Option(help="With --from-trajectories: a bound on every time stamp's error (the derivative bounds charge it; default 0: stamps taken as exact).")] = None,
    output: Out = None,
) -> None:
    """Sample a generator on a box (grid and/or a design), or import measurements, into a dataset;
    or sample adaptively until a certified error bound is reached."""
    from lipfit.data.dataset import write_dataset
    from lipfit.data.sampling import sample_stage
    from lipfit.errors import UsageError
    from lipfit.files.hdf5 import check_output

    check_output(output)
    if from_trajectories is not None:
        _from_trajectories(from_trajectories, time, states, trajectory, noise, lg, stride, domain, time_limit, seed,
                           (generator, grid, n or None, from_file, inputs, outputs, adaptive or None, target), output,
                           time_error or 0.0)
        return
    only_with("--from-trajectories", {"--time": time, "--states": states, "--trajectory": trajectory,
                                       "--stride": None if stride == "auto" else stride, "--time-error": time_error})
    if adaptive or target is not None:
        if not adaptive or target is None:
            raise UsageError("--adaptive needs --target E (the certified sup error bound to reach), and --target --adaptive")
        if from_file is not None or time_limit is not None:
            raise UsageError("--adaptive samples a generator; it cannot be combined with --from or --time-limit")
        _adaptive(domain, generator, grid, n, scheme, noise, seed, scheduler, target, lg, batch, method, max_n,
                  as_json, output)
        return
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


def _from_trajectories(path, time, states, trajectory, noise, lg, stride, domain, time_limit, seed, others,
                       output, time_error: float = 0.0) -> None:
    from lipfit.data.dataset import write_dataset
    from lipfit.dynamics.measured import trajectories_stage
    from lipfit.errors import UsageError

    if any(v is not None and v is not False for v in others):
        raise UsageError("--from-trajectories takes --time, --states, --trajectory, --noise, --lg, --stride, "
                         "--time-error, --domain and --time-limit; not --generator, --grid, --n, --from, --inputs, --outputs or --adaptive")
    done = trajectories_stage(path, time, states, trajectory, noise, lg, stride, domain, time_limit,
                              0 if seed is None else seed, time_error)
    stderr.print(done.note, markup=False)
    where = write_dataset(output, done.dataset, done.dataset.provenance)
    stderr.print(f"wrote {where}", markup=False)


def _adaptive(domain, generator, grid, n, scheme, noise, seed, scheduler, target, lg, batch, method, max_n,
              as_json: bool, output) -> None:
    from lipfit.cli._progress import progress_bar
    from lipfit.data.dataset import write_dataset
    from lipfit.design.adaptive import AdaptivePlan, AdaptiveStopped, adaptive_stage

    plan = AdaptivePlan(target, lg, batch, method, max_n, scheduler=scheduler)
    try:
        with progress_bar("adaptive sampling") as update:
            ds = adaptive_stage(domain, generator, plan, grid, n, scheme, noise, seed, update)
    except AdaptiveStopped as exc:
        where = write_dataset(output, exc.dataset, exc.dataset.provenance)
        stderr.print(f"wrote the {exc.dataset.n_points} points measured before the failure to {where}", markup=False)
        raise
    where = write_dataset(output, ds, ds.provenance)
    info = ds.design["adaptive"]
    last = info["history"][-1]
    label = ("certified sup error bound" if last["certified"]
             else f"sup error bound (NOT certified: {last.get('not_certified_because')})")
    outcome = (f"<= {target:g}" if info["target_reached"]
               else f"(target {target:g} NOT reached: {info['not_reached_because']})")
    stderr.print(f"{ds.n_points} points, {label} {last['bound']:.6g} {outcome} after {len(info['history'])} fits; "
                 f"wrote {where}", markup=False)
    if as_json:
        print_json(info)


@command(name="next", example="lipfit next model.h5 --k 20 -o next.csv")
def next_command(
    source: Annotated[Optional[str], typer.Argument(help="A model file (the data-driven bound) or a dataset file (the covering radius); default: stdin.")] = None,
    k: Annotated[int, typer.Option("--k", help="How many new inputs.")] = 10,
    lg: Annotated[Optional[str], typer.Option(help="With a model: Lipschitz constant l_g of the true function " + LG_NORM + " (default: the generator's known one).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the candidate points.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the points and the certified sup bound before and the predicted one after as JSON.")] = False,
    output: Annotated[Optional[str], typer.Option("-o", "--output", help="The points: .csv, .npy or .h5 (default: CSV on stdout unless --json).")] = None,
) -> None:
    """Where to measure next: K inputs in D chosen greedily where the certified bound is largest."""
    from lipfit.design.next import read_source, write_points
    from lipfit.files.provenance import make_provenance

    result = read_source(source, k, lg, seed)
    if output is not None or not as_json:
        prov = make_provenance("next", {"k": k, "lg": lg, "seed": seed}, seed, result.source)
        where = write_points(output, result.points_table(), prov)
        if where != "-":
            stderr.print(f"wrote {result.next.points.shape[0]} points to {where}", markup=False)
    stderr.print(result.next.message(), markup=False)
    if as_json:
        print_json(result.next.to_json())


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
