"""MkDocs hooks: the pages generated at build time (mkdocs.yml `hooks:`).

- `index.md`: README.md, with its links into docs/ made relative to the site.
- `reference/scenario.md`: every scenario setting, from the pydantic models (type, default,
  bounds, description), so the reference cannot drift from what `riskmpc run` validates.
- `reference/cli.md`: every command's `--help`, from the typer app.

Links from the hand-written pages to files outside docs/ (the README, sources, tests) are
turned into plain text on the site, where those files are not served.
"""

from __future__ import annotations

import re
import types
import typing
from pathlib import Path

import typer
from click import Context
from mkdocs.structure.files import File, Files
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from riskmpc.cli import app
from riskmpc.config import ScenarioConfig

ROOT = Path(__file__).resolve().parents[1]
_OUTSIDE = re.compile(r"\[([^\]]+)\]\(\.\./(?!README\.md)[^)]*\)")
_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")
_README = re.compile(r"\]\(\.\./README\.md(#[^)]*)?\)")
_BOUNDS = {
    "gt": ">",
    "ge": ">=",
    "lt": "<",
    "le": "<=",
    "min_length": "length >=",
    "max_length": "length <=",
    "pattern": "matches",
}


def on_files(files: Files, config) -> Files:
    """MkDocs hook: add the generated pages (home, scenario and CLI references)."""
    for path, content in (
        ("index.md", readme_page()),
        ("reference/scenario.md", scenario_reference()),
        ("reference/cli.md", cli_reference()),
    ):
        files.append(File.generated(config, path, content=content))
    return files


def on_page_markdown(markdown: str, page, config, files) -> str:
    """MkDocs hook: point README links at the site's pages."""
    markdown = _README.sub(lambda m: f"](index.md{m.group(1) or ''})", markdown)
    return _OUTSIDE.sub(lambda m: m.group(1), markdown)


def readme_page() -> str:
    """README.md as the site's home: links into docs/ made relative to it, the rest plain."""

    def link(match: re.Match) -> str:
        bang, text, target = match.groups()
        if target.startswith(("http://", "https://", "#")):
            return match.group(0)
        if target.startswith("docs/"):
            return f"{bang}[{text}]({target.removeprefix('docs/')})"
        return text

    return _LINK.sub(link, (ROOT / "README.md").read_text())


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return " \\| ".join(repr(a) for a in typing.get_args(annotation))
    if origin in (typing.Union, types.UnionType):
        return " \\| ".join(_type_name(a) for a in typing.get_args(annotation))
    if origin is not None:
        args = ", ".join(_type_name(a) for a in typing.get_args(annotation))
        return f"{getattr(origin, '__name__', str(origin))}[{args}]"
    if annotation is type(None):
        return "null"
    return getattr(annotation, "__name__", str(annotation))


def _default(field) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
        return "(section defaults)" if isinstance(value, BaseModel) else f"`{value!r}`"
    if field.default is PydanticUndefined:
        return "required"
    value = getattr(field.default, "value", field.default)
    return f"`{value!r}`"


def _bounds(field) -> str:
    found = []
    for item in field.metadata:
        for name, symbol in _BOUNDS.items():
            value = getattr(item, name, None)
            if value is not None:
                found.append(f"{symbol} {value}")
    return ", ".join(found)


def _section(model: type[BaseModel], path: str, out: list[str]) -> None:
    nested = []
    out += [f"## `{path}`" if path else "## Top level", "", (model.__doc__ or "").strip(), ""]
    out += ["| field | type | default | bounds | description |", "|---|---|---|---|---|"]
    for name, field in model.model_fields.items():
        annotation = field.annotation
        inner = typing.get_args(annotation)[0] if typing.get_origin(annotation) is list else None
        kind = _type_name(annotation)
        for candidate in (annotation, inner):
            if isinstance(candidate, type) and issubclass(candidate, BaseModel):
                sub_path = f"{path}.{name}" if path else name
                nested.append((candidate, sub_path))
                kind = f"[{kind}](#{sub_path.replace('.', '')})"
        description = (field.description or "").replace("|", "\\|").replace("\n", " ")
        out.append(f"| `{name}` | {kind} | {_default(field)} | {_bounds(field)} | {description} |")
    out.append("")
    for sub, sub_path in nested:
        _section(sub, sub_path, out)


def scenario_reference() -> str:
    """The scenario file reference page, from the settings' schema."""
    out = [
        "# Scenario reference",
        "",
        "Every setting of a scenario file, generated from the pydantic models that "
        "`riskmpc run` validates it with (`riskmpc.config`). `riskmpc schema` writes the same "
        "as a JSON Schema for editors. A field left out takes its default; `--set "
        "section.field=value` overrides any of them on the command line.",
        "",
    ]
    _section(ScenarioConfig, "", out)
    return "\n".join(out)


def cli_reference() -> str:
    """The command-line reference page, from the commands' help."""
    command = typer.main.get_command(app)
    out = ["# Command-line reference", "", "Every command's `--help`, generated from the app.", ""]
    root = Context(command, info_name="riskmpc")
    out += ["```text", command.get_help(root), "```", ""]
    for name in command.list_commands(root):
        sub = command.get_command(root, name)
        out += [f"## `riskmpc {name}`", "", "```text"]
        out += [sub.get_help(Context(sub, info_name=f"riskmpc {name}", parent=root)), "```", ""]
        if hasattr(sub, "list_commands"):
            inner_ctx = Context(sub, info_name=f"riskmpc {name}", parent=root)
            for inner in sub.list_commands(inner_ctx):
                leaf = sub.get_command(inner_ctx, inner)
                ctx = Context(leaf, info_name=f"riskmpc {name} {inner}", parent=inner_ctx)
                out += [f"### `riskmpc {name} {inner}`", "", "```text", leaf.get_help(ctx), "```"]
                out.append("")
    return "\n".join(out)
