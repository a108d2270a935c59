"""docs/architecture.md stays true: every module, file and folder it names exists, and its tree
of packages and modules is the package's own (``python tests/project/test_docs.py`` rewrites it)."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # a script too (it rewrites the tree): no package imports

ARCH = ROOT / "docs" / "architecture.md"

# where a module name may live: a path from the root or from lipfit/, or a bare plugin module
MODULE_DIRS = [ROOT, ROOT / "lipfit", ROOT / "lipfit" / "cli", ROOT / "plugins" / "lipnet" / "lipfit_lipnet",
               ROOT / "plugins" / "extension" / "lipfit_extension"]
TREE_START, TREE_END = "<!-- tree: python tests/project/test_docs.py writes it -->", "<!-- /tree -->"


def _names(text: str) -> set[str]:
    return set(re.findall(r"[\w./*-]+\.py\b|\b(?:plugins|examples|docs|tests)/[\w./-]+", text))


def _summary(path: Path) -> str:
    """A module's docstring's first sentence (its statement of what it is)."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    first = " ".join(doc.strip().split("\n\n")[0].split())
    return re.split(r"\.\s+(?=[A-Z`:])", first)[0].rstrip(".") if first else ""


def render_tree() -> str:
    """lipfit's packages and modules, each with its docstring's first line."""
    core = ROOT / "lipfit"
    lines = ["```", "lipfit/"]
    modules = sorted(p for p in core.glob("*.py") if p.name not in ("__init__.py", "__main__.py", "_version.py"))
    packages = sorted(p for p in core.iterdir() if (p / "__init__.py").is_file())
    for m in modules:
        lines.append(f"  {m.name:<26}{_summary(m)}")
    for pkg in packages:
        lines.append(f"  {pkg.name + '/':<26}{_summary(pkg / '__init__.py')}")
        for m in sorted(pkg.glob("*.py")):
            if m.name != "__init__.py":
                lines.append(f"    {m.name:<24}{_summary(m)}")
    return "\n".join(lines + ["```"])


def _tree_block(text: str) -> str:
    return text.split(TREE_START, 1)[1].split(TREE_END, 1)[0].strip()


def _prose() -> str:
    """The page without its tree (which has a test of its own)."""
    page = ARCH.read_text()
    return page.replace(_tree_block(page), "")


def test_architecture_names_only_modules_that_exist():
    text = _prose()
    names = _names(text)
    assert len(names) > 20, "the page should name the modules it describes"
    missing = []
    for name in sorted(names):
        if "*" in name:  # a pattern such as lipfit/cli/commands_*.py
            if not list(ROOT.glob(name)):
                missing.append(name)
        elif not any((d / name).exists() for d in MODULE_DIRS):
            missing.append(name)
    assert not missing, f"docs/architecture.md names what does not exist: {missing}"


def test_architecture_shows_the_tree_as_it_is():
    assert _tree_block(ARCH.read_text()) == render_tree(), \
        "docs/architecture.md's tree is stale: python tests/project/test_docs.py rewrites it"


def test_every_module_says_what_it_is():
    core = ROOT / "lipfit"
    silent = [str(p.relative_to(core)) for p in core.rglob("*.py")
              if p.name not in ("__main__.py", "_version.py") and not _summary(p)]
    assert silent == []


def test_dotted_module_names_resolve():
    import importlib

    text = _prose()
    dotted = set(re.findall(r"`((?:lipfit|lipfit_lipnet|lipfit_extension)(?:\.\w+)+)`", text))
    groups = {"lipfit.backends", "lipfit.methods", "lipfit.layers", "lipfit.systems"}  # entry-point groups
    assert groups <= dotted
    for name in sorted(dotted - (groups - {"lipfit.systems"})):
        try:
            importlib.import_module(name)
        except ModuleNotFoundError:  # a module's attribute (`lipfit.plugin.Backend`)
            module, _, attr = name.rpartition(".")
            assert hasattr(importlib.import_module(module), attr), name


def test_readme_python_example_runs(monkeypatch, capsys, tmp_path):
    """The README's Python block runs as written, in a directory laid out like the repository's
    root (it writes model.h5 there)."""
    import shutil

    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README should show the Python API"
    shutil.copytree(ROOT / "examples", tmp_path / "examples", ignore=shutil.ignore_patterns("out*", "*.h5"))
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "certified_upper" in out and "Model(backend='extension', method='midpoint'" in out
    assert (tmp_path / "model.h5").exists()


if __name__ == "__main__":  # rewrite the tree in docs/architecture.md
    page = ARCH.read_text()
    head, rest = page.split(TREE_START, 1)
    ARCH.write_text(head + TREE_START + "\n" + render_tree() + "\n" + TREE_END + rest.split(TREE_END, 1)[1])
