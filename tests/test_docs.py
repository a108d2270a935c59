"""docs/architecture.md stays true: every module, file and folder it names exists."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARCH = ROOT / "docs" / "architecture.md"

# where a bare module name (`sampling.py`) may live
MODULE_DIRS = [ROOT / "lipfit", ROOT / "lipfit" / "cli", ROOT / "plugins" / "lipnet" / "lipfit_lipnet",
               ROOT / "plugins" / "extension" / "lipfit_extension"]


def _names(text: str) -> set[str]:
    return set(re.findall(r"[\w./*-]+\.py\b|\b(?:plugins|examples|docs|tests)/[\w./-]+", text))


def test_architecture_names_only_modules_that_exist():
    text = ARCH.read_text()
    names = _names(text)
    assert len(names) > 20, "the page should name the modules it describes"
    missing = []
    for name in sorted(names):
        if "*" in name:  # a pattern such as lipfit/cli/commands_*.py
            if not list(ROOT.glob(name)):
                missing.append(name)
        elif "/" in name:
            if not (ROOT / name).exists():
                missing.append(name)
        elif not any((d / name).exists() for d in MODULE_DIRS):
            missing.append(name)
    assert not missing, f"docs/architecture.md names what does not exist: {missing}"


def test_architecture_names_every_core_module():
    text = ARCH.read_text()
    core = {p.name for p in (ROOT / "lipfit").glob("*.py") if not p.name.startswith("_")}
    unnamed = sorted(m for m in core if not re.search(rf"(?<![\w/]){re.escape(m)}\b", text))
    assert not unnamed, f"core modules missing from docs/architecture.md: {unnamed}"


def test_dotted_module_names_resolve():
    import importlib

    text = ARCH.read_text()
    dotted = set(re.findall(r"`((?:lipfit|lipfit_lipnet|lipfit_extension)(?:\.\w+)+)`", text))
    groups = {"lipfit.backends", "lipfit.methods", "lipfit.layers", "lipfit.systems"}  # entry-point groups
    assert groups <= dotted
    for name in sorted(dotted - (groups - {"lipfit.systems"})):
        importlib.import_module(name)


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
