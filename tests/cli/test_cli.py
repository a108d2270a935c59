import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import BOX, ROOT, sha


def test_sample_then_info_json(cli, tmp_path):
    out = tmp_path / "data.h5"
    r = cli("sample", "--domain", str(BOX), "--grid", "3", "--n", "500", "--seed", "0", "-o", str(out))
    assert r.exit_code == 0, r.stderr
    r = cli("info", str(out), "--json")
    assert r.exit_code == 0
    info = json.loads(r.stdout)
    assert info["dataset"]["n"] == 527 and info["dataset"]["lipschitz_data_exact"]
    assert 3.9 < info["dataset"]["lipschitz_data"] < 5.0
    assert info["provenance"]["seed"] == 0 and str(BOX) in info["provenance"]["inputs"]
    assert info["provenance"]["options"]["grid"] == 3


def test_seed_is_drawn_and_recorded(cli, tmp_path):
    out = tmp_path / "d.h5"
    assert cli("sample", "--generator", "sine", "--n", "10", "-o", str(out)).exit_code == 0
    seed = json.loads(cli("info", str(out), "--json").stdout)["provenance"]["seed"]
    again = tmp_path / "e.h5"
    assert cli("sample", "--generator", "sine", "--n", "10", "--seed", str(seed), "-o", str(again)).exit_code == 0
    from lipfit.data.dataset import read_dataset
    assert (read_dataset(str(out))[0].x == read_dataset(str(again))[0].x).all()


def test_version_and_backends(cli):
    r = cli("--version")
    assert r.exit_code == 0 and r.stdout.startswith("lipfit ")
    r = cli("backends", "--json")
    names = {b["name"]: b for b in json.loads(r.stdout)}
    assert {"extension", "lipnet", "mlp", "affine"} <= set(names)
    assert names["extension"]["methods"] == ["kirszbraun", "mcshane", "midpoint", "smooth", "whitney"]
    assert "sandwich" in names["lipnet"]["layers"]
    assert set(names["lipnet"]) == {"name", "distribution", "version", "methods", "layers"}


@pytest.mark.parametrize(
    "args, code, needle",
    [
        (["sample", "--generator", "nope", "--n", "5"], 2, "valid choices"),
        (["sample", "--domain", str(BOX), "--n", "5", "--scheme", "lhs"], 2, "maximin"),
        (["sample", "--domain", str(BOX)], 2, "nothing to sample"),
        (["sample", "--domain", "missing.yaml", "--n", "5"], 1, "cannot read"),
        (["sample", "--domain", str(BOX), "--n", "-3"], 2, "--n"),
        (["sample", "--domain", str(BOX), "--grid", "1"], 2, "--grid"),
        (["info", "missing.h5"], 1, "no such file"),
        (["fit", "missing.h5", "--method", "nope"], 2, "valid choices"),
    ],
)
def test_errors_are_one_line_without_traceback(cli, tmp_path, args, code, needle):
    r = cli(*args, "-o", str(tmp_path / "o.h5")) if args[0] == "sample" else cli(*args)
    assert r.exit_code == code, r.stderr
    assert r.stderr.startswith("error: ") and "Traceback" not in r.stderr
    assert needle in r.stderr
    assert not (tmp_path / "o.h5").exists()


def test_bad_yaml_leaves_input_untouched(cli, tmp_path):
    bad = tmp_path / "box.yaml"
    bad.write_text("bounds:\n  x1: [2, -2]\n")
    before = sha(bad)
    r = cli("sample", "--domain", str(bad), "--generator", "sine", "--n", "4", "-o", str(tmp_path / "o.h5"))
    assert r.exit_code == 1 and "bounds.x1" in r.stderr
    assert sha(bad) == before and not (tmp_path / "o.h5").exists()


def test_refuses_to_write_hdf5_to_a_terminal(monkeypatch):
    from lipfit.errors import UsageError
    from lipfit.files.hdf5 import check_output

    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    with pytest.raises(UsageError, match="terminal"):
        check_output(None)


def test_every_command_has_help_with_an_example(cli):
    from lipfit.cli import app

    names = [c.name or c.callback.__name__ for c in app.registered_commands]
    assert {"sample", "fit", "certify", "simulate", "bound", "predict", "info", "backends"} <= set(names)
    for name in names:
        r = cli(name, "--help")
        assert r.exit_code == 0 and "Example" in r.stdout and "lipfit " + name in r.stdout


def test_help_is_fast_and_imports_no_torch_or_scipy():
    code = ("import sys, time; t=time.perf_counter(); from lipfit.cli import app; "
            "from typer.main import get_command; get_command(app); "
            "print(time.perf_counter()-t, 'torch' in sys.modules, 'scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[1:] == ["False", "False"]
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "lipfit", "--help"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "torch" not in r.stderr and "scipy" not in r.stderr


def test_commands_reference_is_in_sync():
    from lipfit.cli.reference import render_reference

    page = (ROOT / "docs" / "commands.md").read_text()
    assert page == render_reference(), "docs/commands.md is stale: python -m lipfit.cli.reference > docs/commands.md"
    for name in ("sample", "fit", "certify", "simulate", "bound", "predict", "info", "backends"):
        assert f"## lipfit {name}\n" in page


def test_shell_completion_completes_commands_and_options():
    """Typer's completion (``lipfit --install-completion``): the shell asks lipfit itself, through
    the ``_LIPFIT_COMPLETE`` protocol, for the words that fit; no torch or scipy is imported."""
    from tests.helpers import lipfit_script

    def complete(words: str, cword: int) -> list[str]:
        env = {**os.environ, "_LIPFIT_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": str(cword)}
        r = subprocess.run([lipfit_script()], capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    assert complete("lipfit ce", 1) == ["certify"]
    assert set(complete("lipfit s", 1)) == {"sample", "simulate", "sweep"}
    assert "--method" in complete("lipfit fit --me", 2)
    help_text = subprocess.run([lipfit_script(), "--help"], capture_output=True, text=True).stdout
    assert "--install-completion" in help_text


def test_user_generator_in_bound_and_certify(cli, tmp_path):
    """A dataset of a user's file.py:function: `bound --check` and `certify` take --generator."""
    (tmp_path / "mine.py").write_text("import numpy as np\n\ndef field(x):\n"
                                      "    return np.stack([x[:, 1], -0.5 * x[:, 0]], axis=1)\n")
    (tmp_path / "box.yaml").write_text("bounds:\n  a: [-1, 1]\n  b: [-1, 1]\n")
    gen = f"{tmp_path / 'mine.py'}:field"
    data, model = tmp_path / "d.h5", tmp_path / "m.h5"
    assert cli("sample", "--domain", str(tmp_path / "box.yaml"), "--generator", gen, "--grid", "5", "--seed", "0",
               "-o", str(data)).exit_code == 0
    assert cli("fit", str(data), "--method", "midpoint", "-o", str(model)).exit_code == 0
    r = cli("bound", str(model), "--check", "--lg", "1", "--json")
    assert r.exit_code != 0 and "--generator" in r.output
    r = cli("bound", str(model), "--check", "--lg", "1", "--generator", gen, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    # l_g = 1 is a true constant of the field (its Jacobian has norm 1): the bound must hold
    assert doc["check"]["observed_sup_error"] <= doc["sup_error_bound_best"]
    r = cli("certify", str(model), "--generator", gen, "--effort", "quick", "--json")
    assert r.exit_code == 0, r.output
    truth = json.loads(r.stdout)["truth"]
    assert truth["observed_sup_error"] == doc["check"]["observed_sup_error"]  # the same search, same seed
    assert "not certified" in truth["label"]


def test_help_shows_flags_as_flags(cli):
    for command in ("predict", "bound", "certify", "simulate"):
        r = cli(command, "--help")
        assert r.exit_code == 0 and "<bool>" not in r.stdout, command
    assert "--no-check" not in cli("bound", "--help").stdout


def test_predict_to_stdout_with_dash(cli, tmp_path, paper_data):
    model = tmp_path / "m.h5"
    assert cli("fit", str(paper_data), "--method", "mcshane", "-o", str(model)).exit_code == 0
    np.savetxt(tmp_path / "p.csv", np.zeros((2, 3)), delimiter=",", header="x1,x2,x3", comments="")
    dash = cli("predict", str(model), str(tmp_path / "p.csv"), "-o", "-")
    plain = cli("predict", str(model), str(tmp_path / "p.csv"))
    assert dash.exit_code == 0 and dash.stdout == plain.stdout
    assert dash.stdout.count("\n") == 3 and "\r" not in dash.stdout


def test_trajectories_and_predictions_open_in_xarray(cli, tmp_path, paper_data):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    model, traj, pred = tmp_path / "m.h5", tmp_path / "t.h5", tmp_path / "p.h5"
    assert cli("fit", str(paper_data), "--method", "mcshane", "-o", str(model)).exit_code == 0
    assert cli("simulate", str(model), "--n", "4", "--t-final", "0.3", "-o", str(traj)).exit_code == 0
    with xr.open_dataset(traj, engine="h5netcdf") as ds:
        assert ds["model"].dims == ("time", "trajectory", "state")
        assert list(ds["state"].values) == ["x1", "x2", "x3"]
        assert ds.sizes["trajectory"] == 4
        np.testing.assert_array_equal(ds["time"].values, ds["t"].values)
        assert ds.attrs["format"] == "lipfit.trajectories"
    with xr.open_dataset(traj, engine="h5netcdf", group="error") as err:
        assert err["mse"].dims == ("time",)
    np.savetxt(tmp_path / "p.csv", np.zeros((3, 3)), delimiter=",", header="x1,x2,x3", comments="")
    assert cli("predict", str(model), str(tmp_path / "p.csv"), "--with-bound", "--lg", "9", "-o", str(pred)).exit_code == 0
    with xr.open_dataset(pred, engine="h5netcdf") as ds:
        assert ds["y"].dims == ("point", "output") and ds["bound"].dims == ("point",)
    assert cli("info", str(traj)).exit_code == 0  # lipfit still reads its own file
