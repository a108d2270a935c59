"""`fit` and the model-consuming stages."""

from __future__ import annotations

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
    eps: Annotated[Optional[float], typer.Option(help="Fit within tolerance: ||f(x_i) - y_i|| <= EPS.")] = None,
    width: Annotated[Optional[int], typer.Option(help="Hidden width (default 128).")] = None,
    depth: Annotated[Optional[int], typer.Option(help="Hidden layers (default 6).")] = None,
    activation: Annotated[Optional[str], typer.Option(help="Activation (monotone, slope in [0,1]).")] = None,
    steps: Annotated[Optional[int], typer.Option(help="Optimisation steps (backend-specific meaning).")] = None,
    weight_decay: Annotated[Optional[float], typer.Option(help="MLP baseline: weight decay.")] = None,
    lipschitz: Annotated[Optional[float], typer.Option(help="Extension: Lipschitz constant L >= L_data.")] = None,
    output_norm: Annotated[Optional[str], typer.Option(help="Extension, componentwise methods: 2 or inf.")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Random seed (drawn and recorded if omitted).")] = None,
    device: Annotated[Optional[str], typer.Option(help="auto, cpu or cuda (torch backends).")] = None,
    resume: Annotated[Optional[str], typer.Option(help="Continue from a model or checkpoint file.")] = None,
    config: Annotated[Optional[str], typer.Option(help="YAML file of options; command-line options win.")] = None,
    output: Out = None,
) -> None:
    """Fit a Lipschitz-minimal model to a dataset."""
    from ..artifacts import read_dataset, refuse_terminal
    from ..fitting import fit as run_fit
    from ..fitting import load_fit_config, resolve
    from ..model import write_model
    from ..provenance import make_provenance, sha256_file
    from ._progress import progress_bar

    refuse_terminal(output)
    given = {"layer": layer, "rho": rho, "eps": eps, "width": width, "depth": depth,
             "activation": activation, "steps": steps, "weight_decay": weight_decay,
             "lipschitz": lipschitz, "output_norm": output_norm, "seed": seed, "device": device,
             "resume": resume}
    options = load_fit_config(config) if config else {}
    method = method or options.pop("method", None)
    backend = backend or options.pop("backend", None)
    options.update({k: v for k, v in given.items() if v is not None})
    method, owner = resolve(method, backend)
    ds, digest = read_dataset(data)
    inputs = {data or "-": digest}
    if config:
        inputs[config] = sha256_file(config)
    with progress_bar(f"fit {method}") as update:
        rec = run_fit(ds, method, owner, options, update)
    used = dict(rec.config)
    prov = make_provenance("fit", {"method": method, "backend": owner, **options, **used},
                           used.get("seed"), inputs, {owner: _plugin_version(owner)})
    where = write_model(output, rec, prov)
    cert = rec.certificate.upper
    stderr.print(f"{owner}/{method}: certified Lipschitz "
                 f"{'none' if cert is None else f'{cert:.6g}'} (L_data {ds.lipschitz_data:.6g})"
                 f"{' [interrupted]' if rec.status != 'complete' else ''}; wrote {where}", markup=False)


def _plugin_version(name: str) -> str:
    from ..backend import discover

    info = discover().get(name)
    return info.version if info else "?"
