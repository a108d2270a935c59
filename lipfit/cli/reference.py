"""The commands' reference in Markdown, generated from the CLI itself (docs/commands.md).

    python -m lipfit.cli.reference > docs/commands.md

A test checks that the committed file equals this output, so the page never drifts from `--help`.
"""

from __future__ import annotations

from typing import Any


def _default(param: Any) -> str:
    value = param.default
    if value is None or callable(value) or getattr(param, "required", False):
        return ""
    if getattr(param, "is_flag", False):
        return "off" if not value else "on"
    return f"`{value}`"


def _names(param: Any) -> str:
    if param.param_type_name == "argument":
        return f"`{param.name.upper()}`"
    names = ", ".join(f"`{o}`" for o in [*param.opts, *param.secondary_opts])
    return names


def _type(param: Any) -> str:
    annotation = getattr(getattr(param, "type_descriptor", None), "annotation", None)
    return getattr(annotation, "__name__", str(annotation)) if annotation is not None else ""


def render_reference() -> str:
    """Markdown for every command: summary, usage, arguments and options, example."""
    from typer.main import get_command

    from lipfit.cli import app

    group = get_command(app)
    lines = ["# Command reference", "",
             "Generated from the CLI by `python -m lipfit.cli.reference` (a test keeps it in sync).", "",
             "Exit codes: 0 success, 1 bad data or a failed run, 2 usage error, 130 interrupted.", ""]
    for name, cmd in group.commands.items():
        if cmd.hidden:
            continue
        lines += [f"## lipfit {name}", "", (cmd.help or "").strip().split("\n\n")[0], ""]
        pieces = [p.name.upper() for p in cmd.params if p.param_type_name == "argument"]
        lines += ["```", f"lipfit {name} [OPTIONS] {' '.join(pieces)}".rstrip(), "```", ""]
        rows = [p for p in cmd.params if p.name != "help"]
        if rows:
            lines += ["| argument / option | type | default | description |", "|---|---|---|---|"]
            for p in rows:
                kind = "flag" if getattr(p, "is_flag", False) else _type(p)
                text = (getattr(p, "help", None) or "").replace("|", "\\|")
                lines.append(f"| {_names(p)} | {kind} | {_default(p)} | {text} |")
            lines.append("")
        if cmd.epilog:
            lines += [cmd.epilog.replace("Example:  ", "Example: `") + "`", ""]
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":
    print(render_reference(), end="")
