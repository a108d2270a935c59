"""The package's shape: no import cycles (function-local imports included), imports only down
the layers, backends through lipfit.plugin only, no torch in the core, option names declared
once, and the public API visible to dir() and type checkers."""

from __future__ import annotations

import ast
from dataclasses import dataclass
import importlib
import inspect
from pathlib import Path

import numpy as np
import pytest

import lipfit
from lipfit import plugin

from tests.helpers import ROOT

CORE = ROOT / "lipfit"

#: low to high: a module may import its own layer and those below it
LAYERS = [
    ["lipfit._version", "lipfit.errors", "lipfit.document"],
    ["lipfit.domain", "lipfit.metric"],
    ["lipfit.exact"],
    ["lipfit.files", "lipfit.runtime"],
    ["lipfit.systems"],
    ["lipfit.data"],
    ["lipfit.fitting"],
    ["lipfit.certify"],
    ["lipfit.bounds"],
    ["lipfit.predict"],
    ["lipfit.dynamics", "lipfit.design"],
    ["lipfit.export"],
    ["lipfit.render"],
    ["lipfit.fitted", "lipfit.api"],
    ["lipfit.sweep"],
    ["lipfit.sklearn", "lipfit.stages", "lipfit.plugin"],
    ["lipfit.cli", "lipfit.__main__", "lipfit"],
]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth, except under ``if TYPE_CHECKING:``."""
    out: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            return
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return out


def _targets(module: str, is_package: bool, node: ast.Import | ast.ImportFrom, known: set[str]) -> set[str]:
    """The lipfit modules an import statement loads (a ``from pkg import submodule`` names it)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = module.split(".") if is_package else module.split(".")[:-1]
        if node.level:
            base = base[: len(base) - node.level + 1]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in known else prefix for a in node.names]
    out = set()
    for name in names:
        while name and name not in known and "." in name:
            name = name.rsplit(".", 1)[0]
        if name in known:
            out.add(name)
    return out


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in CORE.rglob("*.py")}
    known = set(files)
    graph = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text())
        edges = set()
        for node in _runtime_imports(tree):
            edges |= _targets(name, path.name == "__init__.py", node, known)
        graph[name] = edges - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def _layer(module: str) -> int:
    best = None
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if module == prefix or (prefix != "lipfit" and module.startswith(prefix + ".")):
                best = i
    assert best is not None, f"{module} is in no layer of tests/project/test_architecture.py's LAYERS"
    return best


def test_the_graph_sees_function_local_imports():
    graph = _graph()
    # lipfit.cli.commands_model imports the fit stage inside its command function only
    assert "lipfit.fitting.stage" in graph["lipfit.cli.commands_model"]
    assert len(graph) > 60


def test_no_import_cycles_including_function_local_imports():
    assert _cycles(_graph()) == []


def test_imports_only_go_down_the_layers():
    up = [f"{m} -> {t}" for m, ts in _graph().items() for t in ts if _layer(t) > _layer(m)]
    assert up == []


def test_core_modules_import_lipfit_at_module_level_only():
    """Function-local imports of lipfit modules are for start-up time only: the CLI's commands
    (so ``lipfit --help`` imports no stage) and the package's lazy attributes."""
    local = []
    for path in CORE.rglob("*.py"):
        name = _module_name(path)
        if name.startswith("lipfit.cli") or name == "lipfit":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                local += [f"{name}:{sub.lineno}" for sub in ast.walk(node)
                          if isinstance(sub, ast.ImportFrom) and (sub.module or "").startswith("lipfit")]
    assert local == []


def test_no_torch_in_the_core():
    bad = [f"{_module_name(p)}:{n.lineno}" for p in CORE.rglob("*.py") for n in _runtime_imports(ast.parse(p.read_text()))
           if any(name == "torch" or name.startswith("torch.")
                  for name in ([a.name for a in n.names] if isinstance(n, ast.Import) else [n.module or ""]))]
    assert bad == []


@pytest.mark.parametrize("package", ["plugins/lipnet/lipfit_lipnet", "plugins/extension/lipfit_extension",
                                     "examples/plugin/lipfit_affine"])
def test_backends_import_only_the_plugin_sdk_and_the_public_api(package):
    allowed = {"lipfit.plugin", "lipfit"}
    bad = []
    for path in (ROOT / package).rglob("*.py"):
        for node in _runtime_imports(ast.parse(path.read_text())):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            for mod in mods:
                if getattr(node, "level", 0) == 0 and (mod == "lipfit" or mod.startswith("lipfit.")) and mod not in allowed:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {mod}")
                if mod == "lipfit" and isinstance(node, ast.ImportFrom):
                    bad += [f"{path.relative_to(ROOT)}:{node.lineno} lipfit.{a.name}" for a in node.names
                            if a.name not in lipfit.__all__]
    assert bad == []


def test_the_plugin_sdk_names_resolve():
    sdk = importlib.import_module("lipfit.plugin")
    missing = [name for name in sdk.__all__ if not hasattr(sdk, name)]
    assert missing == [] and len(sdk.__all__) >= 25


def test_the_public_api_is_visible_to_dir_and_resolves():
    shown = dir(lipfit)
    for name in lipfit.__all__:
        assert name in shown and getattr(lipfit, name) is not None
    assert lipfit.LipfitError is importlib.import_module("lipfit.errors").LipfitError
    assert lipfit.fit is importlib.import_module("lipfit.api").fit
    assert (CORE / "py.typed").is_file()
    init = ast.parse((CORE / "__init__.py").read_text())
    static = {a.asname or a.name for n in ast.walk(init) if isinstance(n, ast.If) for s in n.body
              if isinstance(s, ast.ImportFrom) for a in s.names}
    assert static == set(lipfit.__all__) - {"__version__"}, "the TYPE_CHECKING re-exports match __all__"


def test_the_public_surface_is_four_modules_and_the_rest_is_internal():
    """lipfit, lipfit.plugin, lipfit.stages and lipfit.sklearn declare their names; every internal
    package exports none, and lipfit 0.2's module paths and top-level record functions are gone."""
    for public in ("lipfit.plugin", "lipfit.stages", "lipfit.sklearn"):
        module = importlib.import_module(public)
        assert module.__all__ and all(hasattr(module, n) for n in module.__all__), public
    internal = sorted(_module_name(p.parent) for p in CORE.glob("*/__init__.py"))
    assert len(internal) >= 14
    for name in internal:
        assert importlib.import_module(name).__all__ == [], name
    stages = importlib.import_module("lipfit.stages")
    with pytest.raises(AttributeError, match="in lipfit.stages"):
        getattr(lipfit, stages.__all__[0])
    for old in ("lipfit.model", "lipfit.rigor", "lipfit._compat"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(old)


def test_fit_options_are_declared_once():
    from lipfit.cli.commands_model import fit as fit_command
    from lipfit.fitting.options import CLI_OPTIONS, ESTIMATOR_OPTIONS, FIT_OPTIONS

    params = set(inspect.signature(fit_command).parameters)
    assert params - set(CLI_OPTIONS) == {"data", "method", "backend", "config", "output"}
    assert set(CLI_OPTIONS) <= params
    sklearn = pytest.importorskip("lipfit.sklearn")
    estimator = set(inspect.signature(sklearn.LipschitzRegressor.__init__).parameters)
    assert set(ESTIMATOR_OPTIONS) <= estimator and sklearn._FIT_OPTIONS == ESTIMATOR_OPTIONS
    for name in ("lipnet", "mlp", "extension"):
        from lipfit.fitting.backend import load_backend

        try:
            impl = load_backend(name)
        except lipfit.LipfitError:  # torch missing: the torch backends are not installed
            continue
        shared = set(impl.options) & set(FIT_OPTIONS)
        assert shared, name


def test_the_core_names_no_backend_method_in_its_search_and_certify_code():
    """--eps auto, --lipschitz auto and certify's setup label come from the backends'
    declarations; the core keeps only the documented default method of `lipfit fit`."""
    methods = {"lipnet", "mlp", "extension", "p1", "p2", "p3", "mcshane", "whitney", "midpoint", "kirszbraun"}
    found = []
    for rel in ("fitting/autotune.py", "fitting/stage.py", "certify/stage.py", "predict/stage.py"):
        tree = ast.parse((CORE / rel).read_text())
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                      and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        found += [f"{rel}:{n.lineno} {n.value}" for n in ast.walk(tree) if isinstance(n, ast.Constant)
                  and n.value in methods and id(n) not in docstrings]
    assert found == ["fitting/stage.py:%d p1" % _line_of("fitting/stage.py", 'DEFAULT_METHOD = "p1"')]


def _line_of(rel: str, text: str) -> int:
    return next(i for i, line in enumerate((CORE / rel).read_text().splitlines(), 1) if text in line)


class _ThirdParty(plugin.Backend):
    """A backend outside lipfit: the midpoint extension under another name, declaring its own
    tuning and setup label through lipfit.plugin only."""

    name, version, methods = "thirdparty", "1.0", ("mid2",)

    @dataclass(frozen=True)
    class Options(plugin.FitOptions):
        eps: float | str | None = plugin.option("Tolerance.")
        lipschitz: float | str | None = plugin.option("Lipschitz constant.")

    def __init__(self, tuning: bool):
        self.tuning = {"mid2": plugin.Tuning("mid2", lipschitz=True)} if tuning else {}

    def fit(self, ds, method, options, progress):
        from dataclasses import replace

        from lipfit.fitting.backend import load_backend

        rec = load_backend("extension").fit(ds, "midpoint", options, progress)
        return replace(rec, backend=self.name, method=method)

    def load(self, rec):
        from dataclasses import replace

        from lipfit.fitting.backend import load_backend

        return load_backend("extension").load(replace(rec, backend="extension", method="midpoint"))

    def setup_label(self, rec):
        return f"third party eps={rec.config.get('eps', 0):.3g}"


@pytest.mark.parametrize("declared", [True, False])
def test_a_third_party_backend_gets_eps_auto_and_its_certify_label_by_declaring_them(declared):
    from lipfit.fitting.backend import register_backend, unregister_backend

    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (60, 2))
    data = lipfit.from_arrays(x, np.sin(x @ [1.0, 2.0]) + rng.uniform(-0.05, 0.05, 60), noise_bound=0.05)
    register_backend(_ThirdParty(declared))
    try:
        if not declared:
            with pytest.raises(lipfit.UsageError, match="method 'mid2' has none"):
                lipfit.fit(data, method="mid2", eps="auto", seed=0)
            return
        model = lipfit.fit(data, method="mid2", eps="auto", seed=0)
        auto = model.record.config["auto"]
        assert auto["scored_by"] == "mid2" and auto["chosen"] == model.record.config["eps"] > 0
        assert model.certify()["setup"] == f"third party eps={auto['chosen']:.3g}"
    finally:
        unregister_backend("thirdparty")
