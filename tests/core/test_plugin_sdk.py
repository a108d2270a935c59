"""The plugin SDK: lipfit.plugin's base classes, the checks at loading, and the guide's backend
(docs/plugins.md) installed through entry points and run end to end through the CLI."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import lipfit
from lipfit import plugin
from lipfit.errors import LipfitError
from lipfit.fitting.backend import load_backend, register_backend, unregister_backend

from tests.helpers import BOX, ROOT

GUIDE = ROOT / "docs" / "plugins.md"


def _guide_blocks() -> tuple[str, str]:
    """The guide's entry-point tables (TOML) and its complete backend (Python)."""
    text = GUIDE.read_text()
    toml = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    code = re.search(r"## A complete backend.*?```python\n(.*?)```", text, re.S).group(1)
    return toml, code


def _install(site: Path, package: str, code: str, toml: str) -> None:
    """Install a one-module distribution into ``site`` as pip would (a dist-info with its entry
    points), from the pyproject tables ``toml``."""
    (site / package).mkdir(parents=True)
    (site / package / "__init__.py").write_text(code)
    info = site / f"{package}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package.replace('_', '-')}\nVersion: 1.0\n")
    groups = tomllib.loads(toml)["project"]["entry-points"]
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n" for group, eps in groups.items()))


def test_the_guides_backend_is_short():
    _, code = _guide_blocks()
    assert len(code.strip().splitlines()) <= 40


def test_the_guides_backend_installs_and_runs_through_the_cli(tmp_path):
    toml, code = _guide_blocks()
    site = tmp_path / "site"
    _install(site, "lipfit_nearest", code, toml)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
               OMP_NUM_THREADS="1")

    def run(*args: str) -> subprocess.CompletedProcess:
        r = subprocess.run([sys.executable, "-m", "lipfit", *args], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 0, (args, r.stderr)
        return r

    rows = json.loads(run("backends", "--json", "--check").stdout)
    assert {"name": "nearest", "distribution": "lipfit-nearest", "version": "1.0", "methods": ["nn"],
            "layers": [], "ok": True} in rows
    run("sample", "--n", "60", "--domain", str(BOX), "--seed", "0", "-o", "data.h5")
    run("fit", "data.h5", "--method", "nn", "-o", "nn.h5")
    cert = json.loads(run("certify", "nn.h5", "--json").stdout)
    assert cert["lipschitz"]["certified_upper"] is None
    np.savetxt(tmp_path / "q.csv", np.array([[0.1, 0.2, 0.3], [1.0, -3.0, 0.5]]), delimiter=",",
               header="x1,x2,x3", comments="")
    run("predict", "nn.h5", "q.csv", "--with-bound", "--lg", "50", "-o", "p.csv")
    table = np.genfromtxt(tmp_path / "p.csv", delimiter=",", names=True)
    data = lipfit.load(tmp_path / "data.h5")
    q = np.array([[0.1, 0.2, 0.3], [1.0, -3.0, 0.5]])
    nearest = np.argmin(np.linalg.norm(q[:, None] - data.x[None], axis=2), axis=1)
    assert np.array_equal(np.column_stack([table[f"y{k}"] for k in (1, 2, 3)]), data.y[nearest])
    assert np.all(table["bound"] > 0) and np.all(table["certified"] == 1)


def test_a_metadata_method_list_that_differs_is_refused(tmp_path, monkeypatch):
    toml, code = _guide_blocks()
    site = tmp_path / "site"
    _install(site, "lipfit_nearest", code, toml.replace('"nearest.nn"', '"nearest.nn2"'))
    monkeypatch.syspath_prepend(str(site))
    with pytest.raises(LipfitError, match=r"backend 'nearest' has methods \(nn\).*lists \(nn2\)"):
        load_backend("nearest")


class _Complete(plugin.Backend):
    name, version, methods = "complete", "1.0", ("complete_m",)

    def fit(self, dataset, method, options, progress):
        from dataclasses import replace

        rec = load_backend("extension").fit(dataset, "midpoint", options, progress)
        return replace(rec, backend=self.name, method=method)

    def load(self, record):
        from dataclasses import replace

        return load_backend("extension").load(replace(record, backend="extension", method="midpoint"))


class _NoLoad(plugin.Backend):
    name, version, methods = "noload", "1.0", ("noload_m",)

    def fit(self, dataset, method, options, progress):
        raise AssertionError


class _NoMethods(_Complete):
    name = "nomethods"
    methods = ()


class _Plain:
    name, version, methods = "plain", "1.0", ("plain_m",)

    def fit(self, *args):
        raise AssertionError

    def load(self, record):
        raise AssertionError


@pytest.mark.parametrize("obj,message", [
    (_NoLoad, "backend 'noload' lacks required method(s): load"),
    (_NoMethods(), "backend 'nomethods': attribute 'methods' should be a non-empty tuple of str"),
    (_Plain(), "does not subclass lipfit.plugin.Backend"),
], ids=["no-load", "no-methods", "not-a-subclass"])
def test_an_incomplete_backend_is_refused_at_registration_naming_what_it_lacks(obj, message):
    with pytest.raises(LipfitError, match=re.escape(message)):
        register_backend(obj)


def test_the_optional_hooks_have_their_documented_defaults():
    register_backend(_Complete)
    try:
        backend = load_backend("complete")
        assert backend.layers == () and backend.options == frozenset() and backend.tuning_for("complete_m") is None
        assert backend.metrics == {} and backend.per_sample_eps is False

        class Bare(plugin.Predictor):
            n_in = n_out = 1

            @property
            def certified_lipschitz(self):
                return 2.0

            def predict(self, x):
                return np.asarray(x)[:, :1]

        pred = Bare()
        x = np.zeros((3, 1))
        assert pred.jacobian(x) is None and pred.evaluation_error(x[0], x[0]) is None
        assert pred.certificates() == [] and pred.band_bound(x, 1.0) is None and pred.export_graph() is None
        assert pred.metric == plugin.EUCLIDEAN
    finally:
        unregister_backend("complete")


def test_a_loader_returning_something_else_than_a_predictor_is_refused():
    from lipfit.fitting.backend import load_predictor

    class Wrong(_Complete):
        name, methods = "wrong", ("wrong_m",)

        def load(self, record):
            return object()

    register_backend(Wrong())
    try:
        x = np.random.default_rng(0).uniform(-1, 1, (20, 2))
        model = lipfit.fit(lipfit.from_arrays(x, x[:, :1]), method="wrong_m")
        with pytest.raises(LipfitError, match="backend 'wrong' loaded a object, which does not subclass"):
            load_predictor(model.record)
    finally:
        unregister_backend("wrong")


def test_options_are_checked_by_name_and_type_before_any_work_and_arrive_typed():
    from dataclasses import dataclass

    seen = []

    class Typed(_Complete):
        name, methods = "typed", ("typed_m",)

        @dataclass(frozen=True)
        class Options(plugin.FitOptions):
            count: int | None = plugin.option("How many.")
            scale: float | None = plugin.option("How much.")

        def fit(self, dataset, method, options, progress):
            seen.append(options)
            return super().fit(dataset, method, {}, progress)

    register_backend(Typed())
    try:
        x = np.random.default_rng(0).uniform(-1, 1, (20, 2))
        data = lipfit.from_arrays(x, x[:, :1])
        with pytest.raises(lipfit.UsageError, match=r"option --count of method 'typed_m' \(backend typed\) must be an "
                                                    r"integer, got '3'"):
            lipfit.fit(data, method="typed_m", count="3")
        with pytest.raises(lipfit.UsageError, match=r"option --cuont does not apply .* it takes --count, --scale"):
            lipfit.fit(data, method="typed_m", cuont=3)
        with pytest.raises(lipfit.UsageError, match="must be a number, got True"):
            lipfit.fit(data, method="typed_m", scale=True)
        assert seen == []  # refused before the backend was called
        lipfit.fit(data, method="typed_m", count=3, scale=2)
        (options,) = seen
        assert isinstance(options, Typed.Options) and options.count == 3 and options.scale == 2
        assert dict(options) == {"count": 3, "scale": 2} and "count" in options and options.get("other", 7) == 7
    finally:
        unregister_backend("typed")


def test_declaring_options_as_a_set_of_names_is_refused():
    with pytest.raises(TypeError, match="declare the fit options as an Options dataclass"):
        class Old(plugin.Backend):  # noqa: F841
            name, version, methods = "old", "1.0", ("old_m",)
            options = frozenset({"eps"})
