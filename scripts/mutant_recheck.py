"""Run surviving mutants again against the tests of this tree, one at a time.

A full `mutmut run` takes hours; after new tests, this re-checks only the survivors it listed.
For each mutant name it asks mutmut (in the folder of that run) for the mutant's diff, applies
it to this tree's source, runs the given tests (`pytest -x`), restores the file and prints
`NAME killed|SURVIVED|UNAPPLIED`. It first runs the tests on the unmutated source and stops if
they fail (a test that fails on a loaded machine would report every mutant killed).

    python scripts/mutant_recheck.py --run /tmp/mut --names survivors.txt tests/unit/test_qp.py

Do not edit or commit the source while it runs: each mutant is in the tree while its tests run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def mutated(source: str, hunk: list[str]) -> str | None:
    """`source` with one mutant's hunk applied, or None if it cannot be placed uniquely.

    mutmut prints a method's body one indentation level out, so the hunk is tried as given and
    indented by one and two levels; a one-line change is placed by its stripped text.
    """
    old = "\n".join(line[1:] for line in hunk if not line.startswith("+"))
    new = "\n".join(line[1:] for line in hunk if not line.startswith("-"))
    for pad in ("", "    ", "        "):

        def indent(text: str, pad: str = pad) -> str:
            return "\n".join(pad + x if x.strip() else x for x in text.split("\n"))

        if source.count(indent(old)) == 1:
            return source.replace(indent(old), indent(new))
    minus = [line[1:] for line in hunk if line.startswith("-")]
    plus = [line[1:] for line in hunk if line.startswith("+")]
    if len(minus) != 1 or len(plus) > 1:
        return None
    lines = source.split("\n")
    hits = [i for i, x in enumerate(lines) if x.strip() == minus[0].strip()]
    context = [line[1:].strip() for line in hunk if line.startswith(" ") and line[1:].strip()]
    if len(hits) > 1 and context:
        near = [i for i in hits if context[0] in "\n".join(lines[max(0, i - 4) : i + 5])]
        hits = near
    if len(hits) != 1:
        return None
    i = hits[0]
    pad = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
    lines[i : i + 1] = [pad + plus[0].lstrip()] if plus else []
    return "\n".join(lines)


def _failed(tests: list[str]) -> bool:
    """Whether `pytest -x` over the given tests fails, on the source as it is now."""
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
        cwd=ROOT,
        capture_output=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    return done.returncode != 0


def main() -> None:
    """Re-check every listed mutant (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="folder of the mutmut run")
    parser.add_argument("--names", type=Path, required=True, help="file of mutant names")
    parser.add_argument("tests", nargs="+", help="pytest arguments: the tests to run")
    args = parser.parse_args()
    mutmut = Path(sys.executable).with_name("mutmut")
    # A test that fails without any mutant would report every mutant killed.
    if _failed(args.tests):
        sys.exit("the tests fail on the unmutated source: fix them first")
    for name in filter(None, (n.strip() for n in args.names.read_text().splitlines())):
        shown = subprocess.run(
            [str(mutmut), "show", name], cwd=args.run, capture_output=True, text=True, timeout=300
        ).stdout.splitlines()
        heads = [i for i, line in enumerate(shown) if line.startswith("@@")]
        paths = [line[4:] for line in shown if line.startswith("--- ")]
        path = ROOT / paths[0] if paths else None
        text = mutated(path.read_text(), shown[heads[0] + 1 :]) if path and heads else None
        if path is None or text is None:
            print(name, "UNAPPLIED", flush=True)
            continue
        with tempfile.NamedTemporaryFile(delete=False) as kept:
            shutil.copy(path, kept.name)
        try:
            path.write_text(text)
            print(name, "killed" if _failed(args.tests) else "SURVIVED", flush=True)
        finally:
            shutil.copy(kept.name, path)
            os.unlink(kept.name)


if __name__ == "__main__":
    main()
