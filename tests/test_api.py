"""The Python API does the same work as the command line."""

import json
import subprocess
import sys

import numpy as np

import lipfit

from .conftest import BOX


def test_every_export_resolves():
    for name in lipfit.__all__:
        assert getattr(lipfit, name) is not None


def test_api_matches_cli(cli, tmp_path):
    ds = lipfit.sample(lipfit.plan_sample(lipfit.load_domain(BOX), None, False, 3, 40, "sobol", None, 5))
    out = tmp_path / "d.h5"
    r = cli("sample", "--domain", str(BOX), "--grid", "3", "--n", "40", "--scheme", "sobol", "--seed", "5", "-o", str(out))
    assert r.exit_code == 0
    cli_ds, _ = lipfit.read_dataset(str(out))
    np.testing.assert_array_equal(ds.x, cli_ds.x)
    assert ds.lipschitz_data == cli_ds.lipschitz_data
    row = lipfit.certify_record(lipfit.fit(ds, "kirszbraun"), effort="quick")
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
    code = ("from lipfit.systems import registered_systems; import numpy as np; "
            "s = registered_systems()['cubic']; print(s(np.array([[2.0]]))[0, 0])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "8.0", r.stderr
    r = subprocess.run([sys.executable, "-m", "lipfit", "sample", "--generator", "cubic", "--domain", str(BOX), "--n", "3",
                        "-o", str(out)], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
