"""The Python API does the same work as the command line."""

import json
import subprocess
import sys

import numpy as np

import lipfit
import lipfit.stages

from tests.helpers import BOX


def test_every_export_resolves():
    for name in lipfit.__all__:
        assert getattr(lipfit, name) is not None


def test_api_matches_cli(cli, tmp_path):
    ds = lipfit.sample(lipfit.stages.plan_sample(lipfit.stages.load_domain(BOX), None, False, 3, 40, "sobol", None, 5))
    out = tmp_path / "d.h5"
    r = cli("sample", "--domain", str(BOX), "--grid", "3", "--n", "40", "--scheme", "sobol", "--seed", "5", "-o", str(out))
    assert r.exit_code == 0
    cli_ds, _ = lipfit.stages.read_dataset(str(out))
    np.testing.assert_array_equal(ds.x, cli_ds.x)
    assert ds.lipschitz_data == cli_ds.lipschitz_data
    row = lipfit.fit(ds, "kirszbraun").certify(effort="quick")
    assert row["lipschitz"]["certified_upper"] == ds.lipschitz_data


def test_import_lipfit_is_light():
    code = "import sys, lipfit; print('numpy' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def _fake_distribution(tmp_path, group: str, name: str, value: str):
    dist = tmp_path / "fakeplugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{group}]\n{name} = {value}\n")
    return tmp_path


def test_broken_plugin_warns_and_the_rest_work(tmp_path):
    path = _fake_distribution(tmp_path, "lipfit.backends", "broken", "no_such_module_xyz:BACKEND")
    env = {"PYTHONPATH": str(path), "PATH": "", "COLUMNS": "200"}
    import os

    env = {**os.environ, **env}
    r = subprocess.run([sys.executable, "-m", "lipfit", "backends", "--check", "--json"], capture_output=True,
                       text=True, env=env)
    assert r.returncode == 0, r.stderr
    rows = {b["name"]: b for b in json.loads(r.stdout)}
    assert rows["broken"]["ok"] is False and rows["extension"]["ok"] is True
    assert "broken" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "lipfit", "fit", "--backend", "broken"], capture_output=True,
                       text=True, env=env, input="")
    assert r.returncode != 0 and r.stderr.startswith("error:")


def test_third_party_system(tmp_path):
    mod = tmp_path / "my_systems.py"
    mod.write_text("import numpy as np\ndef cubic(x):\n    return x[:, :1] ** 3\n")
    path = _fake_distribution(tmp_path, "lipfit.systems", "cubic", "my_systems:cubic")
    import os

    env = {**os.environ, "PYTHONPATH": str(path)}
    out = tmp_path / "c.h5"
    code = ("from lipfit.systems.registry import registered_systems; import numpy as np; "
            "s = registered_systems()['cubic']; print(s(np.array([[2.0]]))[0, 0])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "8.0", r.stderr
    r = subprocess.run([sys.executable, "-m", "lipfit", "sample", "--generator", "cubic", "--domain", str(BOX), "--n", "3",
                        "-o", str(out)], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr


# --- the keyword API -------------------------------------------------------------------------
import pytest  # noqa: E402

from lipfit.errors import LipfitError, UsageError  # noqa: E402


def test_keyword_sample_equals_the_command(cli, tmp_path):
    ds = lipfit.sample(str(BOX), n=40, grid=3, scheme="sobol", seed=5)
    out = tmp_path / "d.h5"
    assert cli("sample", "--domain", str(BOX), "--grid", "3", "--n", "40", "--scheme", "sobol", "--seed", "5",
               "-o", str(out)).exit_code == 0
    cli_ds = lipfit.load(str(out))
    assert isinstance(cli_ds, lipfit.Dataset)
    np.testing.assert_array_equal(ds.x, cli_ds.x)
    np.testing.assert_array_equal(ds.y, cli_ds.y)
    assert ds.provenance["seed"] == 5 and ds.provenance["command"] == "sample"
    # a Box works as the domain, and the generator's default domain when none is given
    assert lipfit.sample(ds.box, generator="paper", n=7, seed=1).n_points == 7
    assert lipfit.sample(generator="pendulum", n=5, seed=1).n_in == 2


@pytest.mark.parametrize("call, message", [
    (lambda: lipfit.sample(str(BOX), n=-1, seed=0), "--n must be >= 0"),
    (lambda: lipfit.sample(str(BOX), n=5, scheme="random", seed=0), "unknown scheme 'random'"),
    (lambda: lipfit.sample(str(BOX), seed=0), "nothing to sample"),
])
def test_keyword_sample_errors_are_the_cli_messages(call, message, cli):
    with pytest.raises(UsageError) as exc:
        call()
    assert message in str(exc.value)


def test_fit_predict_certify_bound_match_the_commands(cli, tmp_path, paper_data):
    ds = lipfit.load(str(paper_data))
    model = lipfit.fit(ds, method="midpoint", lipschitz=6.0)
    assert isinstance(model, lipfit.Model) and model.method == "midpoint"
    path = tmp_path / "m.h5"
    assert cli("fit", str(paper_data), "--method", "midpoint", "--lipschitz", "6", "-o", str(path)).exit_code == 0
    pts = np.array([[0.5, -3.0, 1.0], [1.9, 9.0, -1.5]])
    np.savetxt(tmp_path / "p.csv", pts, delimiter=",", header="x1,x2,x3", comments="")
    r = cli("predict", str(path), str(tmp_path / "p.csv"), "--with-bound", "--lg", "6", "-o", "-")
    assert r.exit_code == 0 and "\r" not in r.stdout
    rows = np.loadtxt(r.stdout.splitlines()[1:], delimiter=",")
    y, bar, certified = model.predict(pts, return_bound=True, lg=6.0)
    np.testing.assert_array_equal(rows[:, 3:6], y)
    np.testing.assert_array_equal(rows[:, 6], bar)
    np.testing.assert_array_equal(rows[:, 7].astype(bool), certified)
    np.testing.assert_array_equal(model.predict(pts), lipfit.load(str(path)).predict(pts))
    assert model.predict(pts[0]).shape == (1, 3)  # one point as a 1-D array
    row = model.certify(effort="quick")
    r = cli("certify", str(path), "--effort", "quick", "--json")
    cli_row = json.loads(r.stdout)
    assert row["lipschitz"] == cli_row["lipschitz"] and row["train"] == cli_row["train"]
    assert model.certified_lipschitz == row["lipschitz"]["certified_upper"]
    doc = model.bound(target=5.0)
    cli_doc = json.loads(cli("bound", str(path), "--plan", "--target", "5", "--json").stdout)
    assert doc["sup_error_bound_best"] == cli_doc["sup_error_bound_best"] and doc["plan"] == cli_doc["plan"]
    sim = model.simulate(n=3, t_final=0.5)
    assert sim.model.shape[1:] == (3, 3)
    saved = model.save(str(tmp_path / "again.h5"))
    again = lipfit.load(saved)
    assert again.certified_lipschitz == model.certified_lipschitz
    assert again.provenance["command"] == "fit"


def test_fit_errors_are_the_cli_messages(paper_data):
    ds = lipfit.load(str(paper_data))
    with pytest.raises(UsageError, match="option --layer does not apply to method 'midpoint'"):
        lipfit.fit(ds, method="midpoint", layer="sandwich")
    with pytest.raises(UsageError, match="unknown method 'p4'"):
        lipfit.fit(ds, method="p4")
    with pytest.raises(UsageError, match="--lipschitz 0.1 is below"):
        lipfit.fit(ds, method="mcshane", lipschitz=0.1)
    model = lipfit.fit(str(paper_data), method="mcshane")  # a file path works too
    with pytest.raises(LipfitError, match="2 columns, the model takes 3 inputs"):
        model.predict(np.zeros((4, 2)))
    with pytest.raises(LipfitError, match="non-empty and finite"):
        model.predict(np.array([[np.nan, 0, 0]]))
    with pytest.raises(UsageError, match="return_bound=True"):
        model.predict(np.zeros((1, 3)), lg=2.0)


def test_from_arrays_checks_and_certifies(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (50, 2))
    y = np.sin(x[:, 0]) * np.cos(x[:, 1])
    ds = lipfit.from_arrays(x, y, noise_bound=0.0, input_names=("a", "b"))
    assert ds.input_names == ("a", "b") and ds.domain_source == "bounding box of the data"
    assert ds.noise_source == "given"
    brute = max(abs(y[i] - y[j]) / np.linalg.norm(x[i] - x[j]) for i in range(50) for j in range(i))
    assert ds.lipschitz_data == pytest.approx(brute, rel=1e-12)
    same = lipfit.Dataset.from_arrays(x, y, domain={"bounds": {"a": [-1, 1], "b": [-1, 1]}})
    assert same.box.lower == (-1.0, -1.0) and same.noise_source == "defaulted"
    saved = ds.save(str(tmp_path / "d.h5"))
    assert lipfit.load(saved).lipschitz_data == ds.lipschitz_data
    with pytest.raises(LipfitError, match="NaN or inf"):
        lipfit.from_arrays(np.array([[0.0, np.nan]]), [1.0])
    with pytest.raises(LipfitError, match="50 input rows but 49 output rows"):
        lipfit.from_arrays(x, y[:-1])
    with pytest.raises(LipfitError, match="outside the domain"):
        lipfit.from_arrays(x, y, domain={"bounds": {"a": [0, 1], "b": [0, 1]}})
    with pytest.raises(UsageError, match="domain must be"):
        lipfit.from_arrays(x, y, domain=3)


def test_load_refuses_other_files(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(LipfitError):
        lipfit.load(str(bad))
