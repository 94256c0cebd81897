"""The package's layers, read from its imports, checked against the declared order and drawn.

`python scripts/layer_map.py` writes docs/figures/layers.svg and .png; `--check` only checks.
A *room* is a subpackage of riskmpc or a module at its root. Every import between two rooms
must go down `LAYERS` (or stay inside one layer without a cycle); tests/unit/test_layers.py
runs the check. Imports under `if TYPE_CHECKING:` count too: they are arrows of the design.
"""

from __future__ import annotations

import argparse
import ast
import sys
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "riskmpc"

# Bottom first. Each entry: (layer name, its rooms).
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("foundation", ("types", "atomic", "lifetime", "config", "memory", "generators")),
    ("mathematics and models", ("geometry", "risk", "dynamics", "prediction", "solvers")),
    ("constraints and plants", ("constraints", "sim")),
    ("controllers and wire", ("control", "calibrated", "wire")),
    ("agent", ("agent",)),
    ("builder", ("runner",)),
    ("ROS 2 face", ("ros2",)),
    ("runtimes", ("runtime",)),
    ("records and ROS 1", ("records", "ros1")),
    ("pipeline and benchmarks", ("pipeline", "bench")),
    ("experiments and figures", ("experiments", "plotting")),
    ("command line", ("cli",)),
]


def room_of(module: str) -> str:
    """The room of a dotted module name inside riskmpc ("" for the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(path: Path) -> set[str]:
    """The riskmpc modules a source file imports (absolute and relative imports)."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("riskmpc"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            if name.startswith("riskmpc"):
                found.add(name)
                found.update(f"{name}.{a.name}" for a in node.names)
    return found


def room_graph() -> dict[str, set[str]]:
    """Room -> the rooms it imports (the package's own __init__ left out: it only re-exports)."""
    rooms = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    rooms |= {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    graph: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        here = room_of(_module_name(path))
        if not here:
            continue
        graph.setdefault(here, set())
        for target in _imported(path):
            there = room_of(target)
            if there and there != here and there in rooms:
                graph[here].add(there)
    return graph


def problems(graph: dict[str, set[str]]) -> list[str]:
    """Every way the graph breaks the declared layering: unknown rooms, arrows up, cycles."""
    layer = {room: i for i, (_, rooms) in enumerate(LAYERS) for room in rooms}
    found = [f"{room}: in no layer of LAYERS" for room in sorted(graph) if room not in layer]
    for room, targets in sorted(graph.items()):
        for target in sorted(targets):
            if room in layer and target in layer and layer[target] > layer[room]:
                found.append(f"{room} -> {target}: an arrow up ({LAYERS[layer[target]][0]})")
    try:
        TopologicalSorter(graph).prepare()
    except CycleError as exc:
        found.append(f"an import cycle: {' -> '.join(exc.args[1])}")
    return found


def _reaches(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), list(graph.get(start, ()))
    while todo:
        room = todo.pop()
        if room not in seen:
            seen.add(room)
            todo.extend(graph.get(room, ()))
    return seen


def reduced(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The transitive reduction of an acyclic graph: an arrow a -> b only where no other path
    leads from a to b (what the figure draws; the check uses every arrow)."""
    return {
        room: {t for t in targets if not any(t in _reaches(graph, o) for o in targets - {t})}
        for room, targets in graph.items()
    }


def draw(graph: dict[str, set[str]], out: Path) -> list[Path]:
    """Draw the layers bottom-up, each room a box, each import not implied by others an
    arrow; the files written."""
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch

    from riskmpc.plotting import save_figure

    fig = Figure(figsize=(9, 7.5), layout="constrained")
    ax = fig.add_subplot()
    where: dict[str, tuple[float, float]] = {}
    for i, (name, rooms) in enumerate(LAYERS):
        ax.text(-0.2, i, name, ha="right", va="center", fontsize=8, color="0.35")
        for j, room in enumerate(rooms):
            x = (j + 0.5) * 6.0 / len(rooms)
            where[room] = (x, i)
            ax.text(
                x,
                i,
                room,
                ha="center",
                va="center",
                fontsize=9,
                bbox={"boxstyle": "round", "fc": "#e8f0fb", "ec": "#4a6fa5"},
            )
    for room, targets in reduced(graph).items():
        for target in targets:
            arrow = FancyArrowPatch(
                where[room],
                where[target],
                arrowstyle="-|>",
                mutation_scale=7,
                color="0.6",
                lw=0.5,
                connectionstyle="arc3,rad=0.08",
                shrinkA=9,
                shrinkB=9,
            )
            ax.add_patch(arrow)
    ax.set_xlim(-2.3, 6.1)
    ax.set_ylim(-0.7, len(LAYERS) - 0.3)
    ax.set_axis_off()
    ax.set_title(
        "riskmpc's layers: an arrow imports (arrows implied by a longer path are left out)",
        fontsize=10,
    )
    return save_figure(fig, out)


def main() -> int:
    """The command line (see the module docstring); the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check the layering")
    args = parser.parse_args()
    graph = room_graph()
    found = problems(graph)
    for line in found:
        print(line, file=sys.stderr)
    if not args.check and not found:
        for path in draw(graph, ROOT / "docs" / "figures" / "layers"):
            print(f"wrote {path.relative_to(ROOT)}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
