"""The release: one version per distribution, the same for the core and both plugins and the
CHANGELOG's latest release; wheels that install into a fresh venv and run the pipeline."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import tomllib

import pytest

from tests.helpers import ROOT

DISTRIBUTIONS = {".": "lipfit/_version.py", "plugins/extension": "lipfit_extension/__init__.py",
                 "plugins/lipnet": "lipfit_lipnet/__init__.py"}


def _version(path) -> str:
    """The literal ``__version__`` of a module, read without importing it (as setuptools does)."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__version__" for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{path} has no __version__")


def test_each_distribution_takes_its_version_from_its_package_and_they_agree():
    versions = set()
    for folder, module in DISTRIBUTIONS.items():
        meta = tomllib.loads((ROOT / folder / "pyproject.toml").read_text())["project"]
        assert "version" not in meta and "version" in meta["dynamic"], folder  # one place: the package
        assert meta["name"].startswith("lipfit-certified"), meta["name"]
        versions.add(_version(ROOT / folder / module))
        if folder != ".":
            assert any(d.startswith("lipfit-certified>=") for d in meta["dependencies"]), meta["dependencies"]
    assert len(versions) == 1, versions
    released = re.findall(r"^## \[(\d+\.\d+\.\d+)\]", (ROOT / "CHANGELOG.md").read_text(), flags=re.M)
    assert released[0] == versions.pop()


@pytest.mark.slow
def test_the_built_wheels_install_into_a_fresh_venv_and_run_the_pipeline(tmp_path):
    """``make wheels``' builds, installed with pip into a new venv (dependencies from the package
    index; torch the pinned CPU build), run sample | fit | certify through a shell pipeline."""
    dist = tmp_path / "dist"
    for folder in DISTRIBUTIONS:
        subprocess.run([sys.executable, "-m", "build", "-q", "--no-isolation", "--wheel", "-o", str(dist),
                        str(ROOT / folder)], check=True, capture_output=True)
    wheels = sorted(dist.glob("*.whl"))
    assert [w.name.split("-")[0] for w in wheels] == ["lipfit_certified", "lipfit_certified_extension",
                                                      "lipfit_certified_lipnet"]
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "torch==2.13.0", *map(str, wheels)], check=True)
    r = subprocess.run(f"{venv}/bin/lipfit sample --n 60 --generator paper | {venv}/bin/lipfit fit - --method p1 "
                       f"--layer sandwich --width 8 --depth 2 --steps 30 | {venv}/bin/lipfit certify - --json",
                       shell=True, cwd=tmp_path, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin",
                                                                                       "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr
    assert '"certified_upper"' in r.stdout and '"method": "p1"' in r.stdout
    files = subprocess.run([str(venv / "bin" / "python"), "-c", "import lipfit; print(lipfit.__file__)"],
                           cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    assert str(venv) in files  # the installed wheel's code, not the checkout's
