"""`fit` and the model-consuming stages."""

from __future__ import annotations

import math
from typing import Annotated, Optional

import typer

from ._common import command, stderr

Out = Annotated[Optional[str], typer.Option("-o", "--output", help="Output file (default: stdout, if not a terminal).")]


@command(example="lipfit fit data.h5 --method p1 --layer sandwich -o p1.h5")
def fit(
    data: Annotated[Optional[str], typer.Argument(help="Dataset file (default: stdin).")] = None,
    method: Annotated[Optional[str], typer.Option(help="p1|p2|p3 (lipnet), mse (mlp), mcshane|whitney|midpoint|kirszbraun (extension).")] = None,
    backend: Annotated[Optional[str], typer.Option(help="Backend; implied by --method.")] = None,
    layer: Annotated[Optional[str], typer.Option(help="LipNet layer: sandwich, orthogonal, spectral, sll, aol.")] = None,
    rho: Annotated[Optional[float], typer.Option(help="P2/P3 slack as a fraction of L_data (0.1 = the paper's 0.1 L_data).")] = None,
    eps: Annotated[Optional[str], typer.Option(help="Fit within tolerance: ||f(x_i) - y_i|| <= EPS; 'auto': by cross-validation.")] = None,
    cv: Annotated[Optional[int], typer.Option(help="Folds of the cross-validation of --eps auto / --lipschitz auto (default 5).")] = None,
    width: Annotated[Optional[int], typer.Option(help="Hidden width (default 128).")] = None,
    depth: Annotated[Optional[int], typer.Option(help="Hidden layers (default 6).")] = None,
    activation: Annotated[Optional[str], typer.Option(help="Activation (monotone, slope in [0,1]; default relu, mlp: tanh).")] = None,
    steps: Annotated[Optional[int], typer.Option(help="Torch backends: at most this many optimiser steps in the whole fit (its phases share them).")] = None,
    weight_decay: Annotated[Optional[float], typer.Option(help="MLP baseline: decoupled weight decay (AdamW); no polish unless asked for.")] = None,
    lipschitz: Annotated[Optional[str], typer.Option(help="Extension: Lipschitz constant L (>= what --eps needs); 'auto': by cross-validation.")] = None,
    output_norm: Annotated[Optional[str], typer.Option(help="Extension, componentwise methods: 2 or inf.")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Random seed (drawn and recorded if omitted).")] = None,
    device: Annotated[Optional[str], typer.Option(help="auto, cpu or cuda (torch backends).")] = None,
    resume: Annotated[Optional[str], typer.Option(help="Continue an interrupted or time-limited fit from its model file (same iterates).")] = None,
    time_limit: Annotated[Optional[float], typer.Option(help="Torch backends: stop after this many seconds, at the end of a step; the model is complete, certified and marked time-limited.")] = None,
    config: Annotated[Optional[str], typer.Option(help="YAML file of options; command-line options win.")] = None,
    output: Out = None,
) -> None:
    """Fit a Lipschitz-minimal model to a dataset."""
    from ..artifacts import read_dataset, refuse_terminal
    from ..fitting import fit_stage, plan_fit
    from ..model import write_model
    from ._progress import progress_bar

    refuse_terminal(output)
    given = {"layer": layer, "rho": rho, "eps": eps, "width": width, "depth": depth,
             "activation": activation, "steps": steps, "weight_decay": weight_decay,
             "lipschitz": lipschitz, "output_norm": output_norm, "seed": seed, "device": device,
             "resume": resume, "time_limit": time_limit, "cv": cv}
    plan = plan_fit(method, backend, given, config)
    ds, digest = read_dataset(data)
    with progress_bar(f"fit {plan.method}") as update:
        rec, prov = fit_stage(ds, plan, {data or "-": digest}, update)
    where = write_model(output, rec, prov)
    cert = rec.certificate.upper
    stderr.print(f"{plan.backend}/{plan.method}: certified Lipschitz "
                 f"{'none' if cert is None else f'{cert:.6g}'} (L_data {ds.lipschitz_data:.6g})"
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
    from ..artifacts import read_dataset
    from ..certify import caption, certify_record, rows_as_table, to_csv, to_markdown
    from ..errors import UsageError
    from ..model import read_model
    from ._common import print_json, stdout

    if sum([as_json, markdown, csv]) > 1:
        raise UsageError("choose one of --json, --markdown, --csv")
    test_ds = read_dataset(test)[0] if test else None
    rows = []
    for path in models or [None]:
        rec, _ = read_model(path)
        rows.append(certify_record(rec, test_ds, seed, effort, generator))
    if as_json:
        print_json(rows[0] if len(rows) == 1 else rows)
    elif markdown:
        typer.echo(to_markdown(rows), nl=False)
    elif csv:
        typer.echo(to_csv(rows), nl=False)
    else:
        from rich.table import Table

        header, body = rows_as_table(rows)
        table = Table(title="lipfit certify", caption=caption(rows))
        for h in header:
            table.add_column(h, justify="left" if h in ("model", "setup", "layer") else "right")
        for r in body:
            table.add_row(*r)
        console = stdout()
        console.print(table)
        for row in rows:  # a model with several certificates: show each method
            if len(row["certified_bounds"]) > 1:
                console.print(f"{row['model']}: certified bounds by method: " + "; ".join(
                    f"{b['method']} {b['value']:.4f}" for b in row["certified_bounds"]), markup=False)
            if "truth" in row:
                t = row["truth"]
                console.print(f"{row['model']}: largest error against '{t['generator']}' observed at "
                              f"{t['n']} points and a local search: {t['observed_sup_error']:.4g} "
                              "(not certified)", markup=False)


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
) -> None:
    """Integrate the learned and the true vector field from the same initial conditions.

    Each field is integrated a second time to estimate the integration error (rk4 at 2 dt, the
    error then extrapolated à la Richardson, about half a solve more; dopri5 at a tenth of the
    tolerances; --no-error-estimate skips it); the JSON's "integration" reports the estimate and,
    for dopri5, whether the tolerances asked for were met."""
    import numpy as np

    from ..artifacts import read_dataset
    from ..backend import load_predictor
    from ..model import read_model
    from ..provenance import make_provenance
    from ..simulate import simulate_model
    from ..trajectories import write_trajectories
    from ._common import print_json

    if output is None and not as_json and plot is None:
        from ..artifacts import refuse_terminal

        refuse_terminal(None)
    rec, digest = read_model(model)
    inputs = {model or "-": digest}
    init = None
    if initial:
        test_ds, d2 = read_dataset(initial)
        init, inputs[initial] = test_ds.x, d2
    sim, system = simulate_model(rec, generator, init, n, seed, t_final, dt, method, rtol, atol, stop_at_boundary,
                                 error_estimate)
    x0 = sim.x0
    summary = sim.summary()
    prov = make_provenance("simulate", {"generator": system.name, "n": int(x0.shape[0]), "t_final": t_final,
                                        "dt": dt, "method": method, "rtol": rtol, "atol": atol,
                                        "stop_at_boundary": stop_at_boundary, "error_estimate": error_estimate},
                           seed, inputs)
    if output is not None or not (as_json or plot):
        write_trajectories(output, sim, {"generator": system.name, "model_backend": rec.backend,
                                         "model_method": rec.method}, prov, rec.dataset.input_names)
    if plot:
        from pathlib import Path

        from .. import plots
        from ..systems import evaluate

        pred = load_predictor(rec)

        def g(x):
            return evaluate(system, x)

        label = f"{rec.backend}/{rec.method}" + (f" ({rec.layer})" if rec.layer else "")
        prefix = Path(plot)
        e = sim.errors()
        files = [plots.error_over_time([(label + ", all", sim.t, e["mse"]),
                                        (label + ", inside D", sim.t, e["mse_inside"])],
                                       prefix.with_name(prefix.name + "_error.png"),
                                       f"simulation error over {x0.shape[0]} initial conditions")]
        files.append(plots.trajectory(sim.t, sim.model[:, 0], sim.truth[:, 0], rec.dataset.input_names,
                                      prefix.with_name(prefix.name + "_trajectory.png"),
                                      f"trajectory from x0 = {np.array2string(x0[0], precision=2)}"))
        box = rec.dataset.box
        a, b = 0, box.dim - 1
        others = [k for k in range(box.dim) if k not in (a, b)]
        for tag_, pick in (("mid", lambda k: (box.lo[k] + box.hi[k]) / 2), ("high", lambda k: box.hi[k])):
            fixed = {k: float(pick(k)) for k in others}
            files.append(plots.field_slices(pred.predict, g, box.lo, box.hi, (a, b), fixed, box.names,
                                            rec.dataset.output_names,
                                            prefix.with_name(f"{prefix.name}_field_{tag_}.png"),
                                            f"{label}: vector field"))
            if not others:
                break
        stderr.print("wrote " + ", ".join(files), markup=False)
    stderr.print(f"{x0.shape[0]} trajectories to t = {t_final}: final MSE {summary['mse'][-1]}, "
                 f"max {summary['max'][-1]}; {summary['left_domain']} left D", markup=False)
    if as_json:
        print_json(summary)


@command(example="lipfit bound p1.h5 --check --json")
def bound(
    model: Annotated[Optional[str], typer.Argument(help="Model file (default: stdin).")] = None,
    lg: Annotated[Optional[str], typer.Option(help="Lipschitz constant l_g of the true function (trusted), or 'estimate' (from the data; not certified).")] = None,
    delta: Annotated[float, typer.Option(help="Failure probability for the random-sampling bound.")] = 0.05,
    tolerance: Annotated[float, typer.Option(help="Relative width of the covering-radius bracket.")] = 1e-3,
    check: Annotated[bool, typer.Option("--check", help="Compare with the observed sup error (known generator).")] = False,
    generator: Annotated[Optional[str], typer.Option(help="The true function: NAME, module:function or file.py:function (default: the dataset's).")] = None,
    gain: Annotated[Optional[float], typer.Option(help="Incremental gain K of the true system (simulation bound).")] = None,
    t_final: Annotated[float, typer.Option(help="Horizon of the simulation-error curves.")] = 10.0,
    plan: Annotated[bool, typer.Option("--plan", help="Plan the number of uniform samples for --target.")] = False,
    target: Annotated[Optional[float], typer.Option(help="With --plan: the sup error to guarantee.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the estimates and the check.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Certified a-priori error bounds: covering radius, sup error on D, with high probability, and
    for simulations."""
    from ..bounds import bound_model
    from ..errors import UsageError
    from ..model import read_model
    from ._common import print_json, stdout

    if plan and target is None:
        raise UsageError("--plan needs --target E (the sup error to guarantee)")
    if target is not None and not (target > 0 and math.isfinite(target)):
        raise UsageError(f"--target must be a finite number > 0, got {target}")
    rec, _ = read_model(model)
    out = bound_model(rec, lg, delta, tolerance, check, gain, t_final, seed, generator=generator,
                      target=target if plan else None)
    if as_json:
        print_json(out)
        return
    from ..report import render_bound

    render_bound(out, stdout())


@command(example="lipfit predict p1.h5 points.csv --with-bound -o predictions.csv")
def predict(
    model: Annotated[str, typer.Argument(help="Model file.")],
    points: Annotated[str, typer.Argument(help="Points: .csv, .npy or .h5.")],
    with_bound: Annotated[bool, typer.Option("--with-bound", help="Add certified pointwise error bars.")] = False,
    lg: Annotated[Optional[float], typer.Option(help="Lipschitz constant l_g of the true function.")] = None,
    lg_global: Annotated[bool, typer.Option("--lg-global", help="Declare --lg valid outside D too (bars outside D are otherwise not certified).")] = False,
    output: Annotated[Optional[str], typer.Option("-o", "--output", help="Output: .csv, .npy or .h5; '-' or none: CSV on stdout.")] = None,
    chunk: Annotated[int, typer.Option(help="Rows read, predicted and written at a time (memory is bounded by it).")] = 100_000,
    scheduler: Annotated[Optional[str], typer.Option(help="Address of a Dask scheduler whose workers predict the chunks.")] = None,
) -> None:
    """Evaluate a model at points, optionally with error bounds (a certified flag per row); files
    of any size stream through in chunks."""
    from ..model import read_model
    from ..predict import bound_note
    from ..provenance import make_provenance, sha256_file
    from ..stream import stream_predict

    rec, digest = read_model(model)

    def prov() -> dict:
        return make_provenance("predict", {"with_bound": with_bound, "lg": lg, "lg_global": lg_global}, None,
                               {model: digest, points: sha256_file(points)})

    totals = stream_predict(rec, points, output, with_bound, lg, lg_global, prov, chunk, scheduler, (model, digest))
    if with_bound:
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
    from ..export import export_model as run_export
    from ..model import read_model

    rec, digest = read_model(model)
    meta = run_export(rec, output, format, {model: digest})
    cert = meta["certified_lipschitz"]
    check = meta["check"]
    stderr.print(f"{rec.backend}/{rec.method} as {meta['export_format']}: certified Lipschitz "
                 f"{'none' if cert is None else f'{cert:.6g}'} (recomputed from the exported weights); outputs "
                 f"agree with the model to {check['max_relative_difference']:.2g} at {check['points']} points; "
                 f"wrote {output}", markup=False)
