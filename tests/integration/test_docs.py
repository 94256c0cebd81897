"""The documentation site builds with --strict, its generated references are complete, and the
Python examples in README.md and docs/ run as shown."""

from __future__ import annotations

import html
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from conftest import require
from riskmpc.cli import app
from riskmpc.config import scenario_json_schema

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    require("mkdocs")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"},
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return out


def _text(page: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))


def test_every_scenario_setting_is_in_the_reference_with_its_default(site):
    """Walked through the JSON Schema (pydantic's own export, not the page generator): every
    section's every field appears in that section's table, with its default where it has one."""
    schema = scenario_json_schema()
    page = (site / "reference" / "scenario" / "index.html").read_text()
    sections = re.split(r"<h2 id=", page)
    checked = 0
    refs = {
        key: prop.get("$ref") or prop.get("items", {}).get("$ref")
        for key, prop in schema["properties"].items()
    }
    for name, ref in [("", None)] + [(key, ref) for key, ref in refs.items() if ref]:
        definition = schema if ref is None else schema["$defs"][ref.rsplit("/", 1)[1]]
        table = next(s for s in sections if s.startswith(f'"{name or "top-level"}"'))
        rows = {
            m.group(1): html.unescape(m.group(2))
            for m in re.finditer(r"<tr>\s*<td><code>(\w+)</code></td>(.*?)</tr>", table, re.S)
        }
        for field, prop in definition["properties"].items():
            assert field in rows, f"{name or 'top level'}.{field} missing from the reference"
            default = prop.get("default")
            if isinstance(default, (int, float, str)) and not isinstance(default, bool):
                assert repr(default) in rows[field], (name, field, default, rows[field][:200])
            checked += 1
    assert checked > 50  # the sections were found at all


def test_every_command_and_option_is_in_the_cli_reference(site):
    text = _text(site / "reference" / "cli" / "index.html")
    command = typer.main.get_command(app)
    for name, sub in command.commands.items():
        assert f"riskmpc {name}" in text
        leaves = getattr(sub, "commands", {name: sub}).values()
        for leaf in leaves:
            for param in leaf.params:
                for flag in param.opts:
                    if flag.startswith("--"):
                        assert flag in text, f"riskmpc {name}: {flag} missing"


def test_the_home_page_is_the_readme_and_its_figure_is_served(site):
    text = _text(site / "index.html")
    first = next(
        line
        for line in (ROOT / "README.md").read_text().splitlines()
        if line.startswith("riskmpc is")
    )
    assert first in text
    assert (site / "figures" / "crossing.png").is_file()
    assert 'src="figures/crossing.png"' in (site / "index.html").read_text()


def _python_blocks() -> list[str]:
    blocks = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        blocks += re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    return sorted(set(blocks))


@pytest.mark.slow
@pytest.mark.parametrize("code", _python_blocks(), ids=lambda c: c.splitlines()[-1][:40])
def test_the_python_examples_run_as_shown(code, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    exec(compile(code, "<docs>", "exec"), {})
    assert capsys.readouterr().out.strip()


def test_the_published_tables_are_what_the_committed_data_gives():
    """Every generated table in README.md and docs/ (scripts/published_tables.py) equals its
    rendering from docs/data: a number edited by hand, or data without its table, fails."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "published_tables.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def test_the_committed_results_come_from_clean_source_trees():
    """Every experiment.json and summary.json under docs/data names a commit, not a tree with
    uncommitted changes (`versions.riskmpc_source` ending in +dirty)."""
    import json

    records = [*ROOT.glob("docs/data/**/experiment.json"), *ROOT.glob("docs/data/**/summary.json")]
    assert len(records) > 50
    dirty = [
        str(path.relative_to(ROOT))
        for path in records
        if str(json.loads(path.read_text()).get("versions", {}).get("riskmpc_source", "")).endswith(
            "+dirty"
        )
    ]
    assert dirty == []
