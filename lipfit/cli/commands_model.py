"""`fit` and the model-consuming stages."""

from __future__ import annotations

import math
from typing import Annotated, Optional

import typer

from lipfit.cli._common import LG_NORM, command, only_with, stderr
from lipfit.fitting.options import CLI_OPTIONS, help_for

HESSIAN_HELP = ("Lipschitz constant M of the true function's derivative (trusted): second-order bars where "
                "tighter; 'estimate' (from the data; not certified).")

Out = Annotated[Optional[str], typer.Option("-o", "--output", help="Output file (default: stdout, if not a terminal).")]


@command(example="lipfit fit data.h5 --method p1 --layer sandwich -o p1.h5")
def fit(
    data: Annotated[Optional[str], typer.Argument(help="Dataset file (default: stdin).")] = None,
    method: Annotated[Optional[str], typer.Option(help="p1|p2|p3 (lipnet), mse (mlp), mcshane|whitney|midpoint|kirszbraun|smooth (extension).")] = None,
    backend: Annotated[Optional[str], typer.Option(help="Backend; implied by --method.")] = None,
    layer: Annotated[Optional[str], typer.Option(help=help_for("layer"))] = None,
    rho: Annotated[Optional[float], typer.Option(help=help_for("rho"))] = None,
    eps: Annotated[Optional[str], typer.Option(help=help_for("eps"))] = None,
    cv: Annotated[Optional[int], typer.Option(help=help_for("cv"))] = None,
    width: Annotated[Optional[int], typer.Option(help=help_for("width"))] = None,
    depth: Annotated[Optional[int], typer.Option(help=help_for("depth"))] = None,
    activation: Annotated[Optional[str], typer.Option(help=help_for("activation"))] = None,
    steps: Annotated[Optional[int], typer.Option(help=help_for("steps"))] = None,
    weight_decay: Annotated[Optional[float], typer.Option(help=help_for("weight_decay"))] = None,
    lipschitz: Annotated[Optional[str], typer.Option(help=help_for("lipschitz"))] = None,
    output_norm: Annotated[Optional[str], typer.Option(help=help_for("output_norm"))] = None,
    metric: Annotated[Optional[str], typer.Option(help=help_for("metric"))] = None,
    input_weights: Annotated[Optional[str], typer.Option(help=help_for("input_weights"))] = None,
    seed: Annotated[Optional[int], typer.Option(help=help_for("seed"))] = None,
    device: Annotated[Optional[str], typer.Option(help=help_for("device"))] = None,
    resume: Annotated[Optional[str], typer.Option(help=help_for("resume"))] = None,
    time_limit: Annotated[Optional[float], typer.Option(help=help_for("time_limit"))] = None,
    residual_extension: Annotated[bool, typer.Option("--residual-extension", help=help_for("residual_extension"))] = False,
    config: Annotated[Optional[str], typer.Option(help="YAML file of options; command-line options win.")] = None,
    output: Out = None,
) -> None:
    """Fit a Lipschitz-minimal model to a dataset (or to a model file's training data)."""
    given = {name: value for name, value in locals().items() if name in CLI_OPTIONS}
    from lipfit.cli._progress import progress_bar
    from lipfit.errors import UsageError
    from lipfit.files.hdf5 import check_output
    from lipfit.fitting.record import read_fit_input, write_model
    from lipfit.fitting.stage import extend_stage, fit_stage, plan_fit

    check_output(output)
    extend = residual_extension and method is None and backend is None and config is None
    plan = None if extend else plan_fit(method, backend, given, config)
    ds, model_in, digest = read_fit_input(data)
    if extend and model_in is None:
        plan = plan_fit(method, backend, given, config)  # a dataset: fit it (default method), then extend
    if plan is None:
        others = sorted(k for k, v in given.items() if v not in (None, False) and k != "residual_extension")
        if others:
            raise UsageError(f"--residual-extension of a model file extends that model; {', '.join(others)} would "
                             "apply to a refit: give --method to refit its data")
        rec, prov = extend_stage(model_in, {data or "-": digest})
    else:
        with progress_bar(f"fit {plan.method}") as update:
            rec, prov = fit_stage(ds, plan, {data or "-": digest}, update)
    where = write_model(output, rec, prov)
    cert = rec.certificate.upper
    m = rec.dataset.metric
    extended = "" if rec.residual is None else f" + residual extension ({rec.residual.backend}/{rec.residual.method})"
    grad = rec.config.get("gradient_lipschitz")
    grad_lower = rec.config.get("gradient_lipschitz_lower_bound")
    grad_text = "" if grad is None else f", of its gradient {grad:.6g}"
    # what the data prove about every C^{1,1} function within their noise, the truth included
    lower_text = "" if grad_lower is None else f"; Lip(grad g) >= {grad_lower:.6g} for every g within the noise"
    stderr.print(f"{rec.backend}/{rec.method}{extended}: certified Lipschitz "
                 f"{'none' if cert is None else f'{cert:.6g}'}{grad_text} (L_data {rec.dataset.lipschitz_data:.6g}"
                 f"{lower_text}"
                 f"{'' if m.euclidean else f'; metric {m.label}'})"
                 f"{'' if rec.status == 'complete' else f' [{rec.status}]'}; wrote {where}", markup=False)
    if rec.status == "time-limited":
        stderr.print(f"time limit reached: continue with --resume {where}", markup=False)
    if rec.status == "interrupted":
        stderr.print(f"interrupted: continue with --resume {where}", markup=False)
        raise typer.Exit(130)


@command(example="lipfit certify mlp.h5 p1.h5 p2.h5 --test test.h5")
def certify(
    models: Annotated[Optional[list[str]], typer.Argument(help="Model files (default: one from stdin).")] = None,
    test: Annotated[Optional[str], typer.Option(help="Test dataset for test MSE/Max.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON (an array when several models).")] = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print a Markdown table.")] = False,
    csv: Annotated[bool, typer.Option("--csv", help="Print CSV.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the empirical searches (deterministic).")] = 0,
    effort: Annotated[str, typer.Option(help="Empirical search effort: quick, normal or thorough.")] = "normal",
    generator: Annotated[Optional[str], typer.Option(help="The true function (NAME, module:function or file.py:function): adds the observed error against it.")] = None,
) -> None:
    """Certified upper and empirical lower Lipschitz bounds, and train/test errors, one row per model."""
    from lipfit.certify.stage import certify_files
    from lipfit.cli._common import show_table
    from lipfit.render.tables import certify_view
    from lipfit.render.tabular import choose_format

    fmt = choose_format(as_json, markdown, csv)
    rows = certify_files(models or [None], test, seed=seed, effort=effort, generator=generator)
    show_table(fmt, rows[0] if len(rows) == 1 else rows, lambda: certify_view(rows))


@command(example="lipfit simulate p1.h5 --initial test.h5 --n 500 --t-final 10 --plot figs/p1 --json")
def simulate(
    model: Annotated[Optional[str], typer.Argument(help="Model file (default: stdin).")] = None,
    generator: Annotated[Optional[str], typer.Option(help="True system (default: the dataset's generator).")] = None,
    initial: Annotated[Optional[str], typer.Option(help="Dataset whose inputs are the initial conditions.")] = None,
    n: Annotated[Optional[int], typer.Option("--n", help="Number of initial conditions (uniform in D, or the first N of --initial).")] = None,
    seed: Annotated[int, typer.Option(help="Seed for sampled initial conditions.")] = 0,
    t_final: Annotated[float, typer.Option(help="Final time.")] = 10.0,
    dt: Annotated[float, typer.Option(help="Step (rk4) and output spacing.")] = 0.01,
    method: Annotated[str, typer.Option(help="rk4 (fixed step, default) or dopri5 (adaptive).")] = "rk4",
    rtol: Annotated[float, typer.Option(help="dopri5 relative tolerance (each component, each step).")] = 1e-6,
    atol: Annotated[float, typer.Option(help="dopri5 absolute tolerance (each component, each step).")] = 1e-8,
    stop_at_boundary: Annotated[bool, typer.Option("--stop-at-boundary", help="Stop learned trajectories when they leave D.")] = False,
    error_estimate: Annotated[bool, typer.Option("--error-estimate/--no-error-estimate",
                                                 help="Integrate again to estimate the integration error (rk4 at 2 dt, Richardson extrapolation; dopri5 at tolerances/10).")] = True,
    output: Out = None,
    plot: Annotated[Optional[str], typer.Option(help="Write PNG figures with this path prefix.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON summary on stdout.")] = False,
    against: Annotated[Optional[str], typer.Option(help="Measured trajectories (as sample --from-trajectories reads them): run the learned model from each one's first state and compare, beside the certified bound.")] = None,
    time: Annotated[Optional[str], typer.Option(help="With --against: the time column.")] = None,
    states: Annotated[Optional[str], typer.Option(help="With --against: the state columns.")] = None,
    trajectory: Annotated[Optional[str], typer.Option(help="With --against: the trajectory id column.")] = None,
    noise: Annotated[Optional[float], typer.Option(help="With --against: the sensor's noise bound (default: the training trajectories').")] = None,
    lg: Annotated[Optional[str], typer.Option(help="With --against: l_g for the certified bound " + LG_NORM + " (default: as bound chooses it).")] = None,
    time_error: Annotated[Optional[float], typer.Option(help="With --against: a bound on every time stamp's error (charged to the bound; default 0: stamps taken as exact).")] = None,
) -> None:
    """Integrate the learned and the true vector field from the same initial conditions; or, with
    --against, the learned field from measured trajectories' first states, compared with them.

    Each field is integrated a second time to estimate the integration error (rk4 at 2 dt, the
    error then extrapolated à la Richardson, about half a solve more; dopri5 at a tenth of the
    tolerances; --no-error-estimate skips it); the JSON's "integration" reports the estimate and,
    for dopri5, whether the tolerances asked for were met."""
    from lipfit.cli._common import print_json
    from lipfit.dynamics.stage import simulate_files

    if against is not None:
        _against(model, against, time, states, trajectory, noise, lg, method, dt, rtol, atol, seed, plot, as_json,
                 {"--generator": generator, "--initial": initial, "--n": n, "-o": output}, time_error or 0.0)
        return
    only_with("--against", {"--time": time, "--states": states, "--trajectory": trajectory, "--noise": noise,
                            "--lg": lg, "--time-error": time_error})
    if output is None and not as_json and plot is None:
        from lipfit.files.hdf5 import check_output

        check_output(None)
    run = simulate_files(model, generator, initial, n, seed, t_final, dt, method, rtol, atol, stop_at_boundary,
                         error_estimate, output, write=output is not None or not (as_json or plot))
    if plot:
        from lipfit.render.simulation_figures import simulation_figures

        stderr.print("wrote " + ", ".join(simulation_figures(run.record, run.simulation, run.system, plot)),
                     markup=False)
    summary = run.summary
    stderr.print(f"{run.simulation.x0.shape[0]} trajectories to t = {t_final}: final MSE {summary['mse'][-1]}, "
                 f"max {summary['max'][-1]}; {summary['left_domain']} left D", markup=False)
    if as_json:
        print_json(summary)


def _against(model, path, time, states, trajectory, noise, lg, method, dt, rtol, atol, seed, plot, as_json,
             others, time_error: float = 0.0) -> None:
    from lipfit.cli._common import print_json, show_table
    from lipfit.data.trajectories import read_trajectories
    from lipfit.dynamics.against import check_dimensions, compare
    from lipfit.errors import UsageError
    from lipfit.fitting.record import read_model
    from lipfit.render.tables import against_view
    from lipfit.render.tabular import choose_format

    measured = read_trajectories(path, time, states, trajectory)
    rec, _ = read_model(model)
    check_dimensions(rec, measured)
    given = [k for k, v in others.items() if v is not None]
    if given:
        raise UsageError(f"--against compares with measurements; it cannot be combined with {', '.join(given)} "
                         "(its output is the table, --json and --plot)")
    cmp = compare(rec, measured, noise, lg, method, dt, rtol, atol, seed, time_error)
    summary = cmp.summary()
    if plot:
        from lipfit.render.simulation_figures import against_figure

        stderr.print("wrote " + against_figure(cmp, f"{rec.backend}/{rec.method}", plot), markup=False)
    label = summary["bound"]
    stderr.print(f"{summary['n_trajectories']} measured trajectories: MSE {summary['mse']:.4g}, max error "
                 f"{summary['max_error']:.4g}; bound "
                 + ("certified" if label["certified"] else f"NOT certified ({label['not_certified_because']})")
                 + f"; the comparison is an estimate (numerical integration, error ~{summary['integration_error_estimate']:.2g})",
                 markup=False)
    if as_json:
        print_json(summary)
    else:
        show_table(choose_format(False), summary["trajectories"], lambda: against_view(summary))


@command(example="lipfit bound p1.h5 --check --json")
def bound(
    model: Annotated[Optional[str], typer.Argument(help="Model file (default: stdin).")] = None,
    lg: Annotated[Optional[str], typer.Option(help="Lipschitz constant l_g of the true function (trusted) " + LG_NORM + ", or 'estimate' (from the data; not certified).")] = None,
    delta: Annotated[float, typer.Option(help="Failure probability for the random-sampling bound.")] = 0.05,
    tolerance: Annotated[float, typer.Option(help="Relative width of the covering-radius bracket.")] = 1e-3,
    check: Annotated[bool, typer.Option("--check", help="Compare with the observed sup error (known generator).")] = False,
    generator: Annotated[Optional[str], typer.Option(help="The true function: NAME, module:function or file.py:function (default: the dataset's).")] = None,
    gain: Annotated[Optional[float], typer.Option(help="Incremental gain K of the true system (simulation bound).")] = None,
    t_final: Annotated[float, typer.Option(help="Horizon of the simulation-error curves.")] = 10.0,
    plan: Annotated[bool, typer.Option("--plan", help="Plan the number of uniform samples for --target.")] = False,
    target: Annotated[Optional[float], typer.Option(help="With --plan: the sup error to guarantee.")] = None,
    hessian_bound: Annotated[Optional[str], typer.Option(help=HESSIAN_HELP)] = None,
    seed: Annotated[int, typer.Option(help="Seed of the estimates and the check.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Certified a-priori error bounds: covering radius, sup error on D, with high probability, and
    for simulations."""
    from lipfit.bounds.stage import BoundRequest, bound_model
    from lipfit.cli._common import print_json, stdout
    from lipfit.errors import UsageError
    from lipfit.fitting.record import read_model

    if plan and target is None:
        raise UsageError("--plan needs --target E (the sup error to guarantee)")
    if target is not None and not (target > 0 and math.isfinite(target)):
        raise UsageError(f"--target must be a finite number > 0, got {target}")
    request = BoundRequest(lg=lg, delta=delta, tolerance=tolerance, check=check, gain=gain, t_final=t_final,
                           seed=seed, generator=generator, target=target if plan else None, hessian_bound=hessian_bound)
    rec, _ = read_model(model)
    out = bound_model(rec, request)
    if as_json:
        print_json(out)
        return
    from lipfit.render.report import render_bound

    render_bound(out, stdout())


@command(example="lipfit predict p1.h5 points.csv --with-bound -o predictions.csv")
def predict(
    model: Annotated[str, typer.Argument(help="Model file.")],
    points: Annotated[str, typer.Argument(help="Points: .csv, .npy or .h5.")],
    with_bound: Annotated[bool, typer.Option("--with-bound", help="Add certified pointwise error bars.")] = False,
    lg: Annotated[Optional[str], typer.Option(help="Lipschitz constant l_g of the true function " + LG_NORM + ".")] = None,
    lg_global: Annotated[bool, typer.Option("--lg-global", help="Declare --lg valid outside D too (bars outside D are otherwise not certified).")] = False,
    hessian_bound: Annotated[Optional[str], typer.Option(help=HESSIAN_HELP)] = None,
    hessian_global: Annotated[bool, typer.Option("--hessian-global", help="Declare --hessian-bound valid outside D too (outside D the bars are otherwise first-order; the 'order' column says which).")] = False,
    output: Annotated[Optional[str], typer.Option("-o", "--output", help="Output: .csv, .npy or .h5; '-' or none: CSV on stdout.")] = None,
    chunk: Annotated[int, typer.Option(help="Rows read, predicted and written at a time (memory is bounded by it).")] = 100_000,
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a Dask scheduler whose workers predict the chunks.")] = None,
) -> None:
    """Evaluate a model at points, optionally with error bounds (a certified flag per row); files
    of any size stream through in chunks."""
    from lipfit.errors import UsageError
    from lipfit.files.provenance import make_provenance, sha256_file
    from lipfit.fitting.record import read_model
    from lipfit.predict.stage import bound_note
    from lipfit.predict.stream import stream_predict

    rec, digest = read_model(model)

    def prov() -> dict:
        return make_provenance("predict", {"with_bound": with_bound, "lg": lg, "lg_global": lg_global,
                                           "hessian_bound": hessian_bound, "hessian_global": hessian_global}, None,
                               {model: digest, points: sha256_file(points)})

    if hessian_bound is not None and not with_bound:
        raise UsageError("--hessian-bound applies to the error bars: add --with-bound")
    totals = stream_predict(rec, points, output, with_bound, lg, lg_global, prov, chunk, scheduler, (model, digest),
                            hessian_bound, hessian_global)
    if with_bound:
        stderr.print(bound_note(totals), markup=False)
    if totals["files"]:
        stderr.print("wrote " + ", ".join(totals["files"]), markup=False)


@command(example="lipfit bars data.h5 --predictions predictions.csv --lg 4.2 -o bars.csv")
def bars(
    data: Annotated[str, typer.Argument(help="Dataset file (or a model file: its training data) whose data the bars use.")],
    model: Annotated[Optional[str], typer.Option("--model", help="A model whose values to bound at --points: .onnx, or a lipfit model .h5.")] = None,
    points: Annotated[Optional[str], typer.Option("--points", help="Points for --model: .csv, .npy or .h5.")] = None,
    predictions: Annotated[Optional[str], typer.Option("--predictions", help="CSV of values computed elsewhere: the inputs, then the predictions (or columns named as the data's).")] = None,
    lg: Annotated[Optional[str], typer.Option(help="Lipschitz constant l_g of the true function " + LG_NORM + ".")] = None,
    lg_global: Annotated[bool, typer.Option("--lg-global", help="Declare --lg valid outside D too (bars outside D are otherwise not certified).")] = False,
    hessian_bound: Annotated[Optional[str], typer.Option(help=HESSIAN_HELP)] = None,
    hessian_global: Annotated[bool, typer.Option("--hessian-global", help="Declare --hessian-bound valid outside D too.")] = False,
    output: Annotated[Optional[str], typer.Option("-o", "--output", help="Output: .csv, .npy or .h5; '-' or none: CSV on stdout.")] = None,
    chunk: Annotated[int, typer.Option(help="Rows read, bounded and written at a time (memory is bounded by it).")] = 100_000,
) -> None:
    """Certified error bars around any model's values (an ONNX file's, or a column of predictions
    made elsewhere), from the data alone; the same bars and columns as predict --with-bound."""
    from lipfit.errors import UsageError
    from lipfit.files.provenance import make_provenance, sha256_file
    from lipfit.fitting.record import read_fit_input
    from lipfit.predict.bars import model_from_file
    from lipfit.predict.stage import bound_note, prepare_bars
    from lipfit.predict.stream import stream_bars

    if (model is None) == (predictions is None):
        raise UsageError("give --model FILE with --points POINTS, or --predictions CSV (exactly one)")
    if model is not None and points is None:
        raise UsageError("--model needs --points POINTS: where to evaluate it")
    if predictions is not None and points is not None:
        raise UsageError("--points goes with --model; a --predictions file holds its own points")
    if chunk < 1:
        raise UsageError(f"--chunk must be >= 1, got {chunk}")
    ds, _, digest = read_fit_input(data)
    source = points if model is not None else predictions
    values = None if model is None else model_from_file(model, ds.n_in, ds.n_out)
    ctx = prepare_bars(ds, values, lg, lg_global, hessian_bound, hessian_global)

    def prov() -> dict:
        files = {data: digest, source: sha256_file(source), **({model: sha256_file(model)} if model else {})}
        return make_provenance("bars", {"lg": lg, "lg_global": lg_global, "hessian_bound": hessian_bound,
                                        "hessian_global": hessian_global}, None, files)

    totals = stream_bars(ctx, source, output, model is None, prov, chunk)
    stderr.print(bound_note(totals), markup=False)
    if totals["files"]:
        stderr.print("wrote " + ", ".join(totals["files"]), markup=False)


@command(name="export", example="lipfit export p1.h5 -o p1.onnx")
def export_model(
    model: Annotated[str, typer.Argument(help="Model file.")],
    output: Annotated[str, typer.Option("-o", "--output", help="Output file: .pt2 (torch) or .onnx.")],
    format: Annotated[Optional[str], typer.Option("--format", help="torch or onnx (default: from the -o suffix).")] = None,
) -> None:
    """Export a model as a plain float64 torch module or ONNX graph, with its certificate
    recomputed from the exported weights (Kirszbraun, a QP per query, cannot be exported)."""
    from lipfit.export.stage import export_model as run_export
    from lipfit.fitting.record import read_model

    rec, digest = read_model(model)
    done = run_export(rec, output, format, {model: digest})
    cert, check = done.certified_lipschitz, done.check
    stderr.print(f"{rec.backend}/{rec.method} as {done.format}: certified Lipschitz "
                 f"{'none' if cert is None else f'{cert:.6g}'} (recomputed from the exported weights); outputs "
                 f"agree with the model to {check['max_relative_difference']:.2g} at {check['points']} points; "
                 f"wrote {output}", markup=False)
