"""Trajectory figures: top view with shapes (paper Fig. 3) and 3-D formation paths (Fig. 6).

Figures are built from plain arrays with `matplotlib.figure.Figure` (no pyplot state), so
they render headless and can be remade from saved runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import cast

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from riskmpc.types import FloatArray

__all__ = ["formation_figure_3d", "trajectory_figure"]

_SNAPSHOT_ALPHA_RANGE = (0.12, 0.6)  # faint for the first snapshot, strongest for the last
# With more agents than these, time labels go on a few agents only, and the legend lists none.
_LABELLED_AGENTS = 8
_LISTED_AGENTS = 16
_OBSTACLE_COLOUR = (0.35, 0.35, 0.35, 0.55)


def _agent_colours(n: int) -> list[tuple[float, float, float, float]]:
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "turbo"]
    if n <= 10:
        return [cmap(i) for i in range(n)]
    return [cmap(x) for x in np.linspace(0.05, 0.95, n)]


def _check_times(times: object) -> FloatArray:
    array = np.asarray(times, dtype=np.float64)
    if array.ndim != 1 or array.size < 1 or not np.all(np.isfinite(array)):
        raise ValueError(f"times must be a finite 1-D array with n >= 1 entries, got {array.shape}")
    return array


def _check_per_agent(
    values: Mapping[str, object], agents: list[str], shape: tuple[int, ...], name: str
) -> dict[str, FloatArray]:
    missing = [a for a in agents if a not in values]
    if missing:
        raise ValueError(
            f"{name} must have an entry for every agent in positions; missing {missing}"
        )
    checked: dict[str, FloatArray] = {}
    for agent in agents:
        array = np.asarray(values[agent], dtype=np.float64)
        if array.shape != shape:
            raise ValueError(f"{name}[{agent!r}] must have shape {shape}, got {array.shape}")
        checked[agent] = array
    return checked


def _check_positions(times: FloatArray, positions: Mapping[str, object]) -> dict[str, FloatArray]:
    if len(positions) < 1:
        raise ValueError("positions must contain at least one agent")
    return _check_per_agent(positions, list(positions), (times.size, 3), "positions")


def _rectangle_corners(centre: FloatArray, size_xy: FloatArray, yaw: float) -> FloatArray:
    """Corners (4, 2) of a size_xy rectangle centred at centre[:2], rotated by yaw (rad)."""
    half = 0.5 * size_xy
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * half
    c, s = np.cos(yaw), np.sin(yaw)
    rotation = np.array([[c, -s], [s, c]])
    return local @ rotation.T + centre[:2]


def _closest_approach(positions: dict[str, FloatArray]) -> tuple[str, str, int, float] | None:
    """Pair, time index and distance of the smallest centre-to-centre (3-D) distance."""
    agents = list(positions)
    best: tuple[str, str, int, float] | None = None
    for i, a in enumerate(agents):
        for b in agents[i + 1 :]:
            distances = np.linalg.norm(positions[a] - positions[b], axis=1)
            index = int(np.argmin(distances))
            if best is None or distances[index] < best[3]:
                best = (a, b, index, float(distances[index]))
    return best


def _draw_snapshots(
    ax: Axes,
    times: FloatArray,
    path: FloatArray,
    size_xy: FloatArray,
    yaw: FloatArray,
    colour: tuple[float, float, float, float],
    n_snapshots: int,
    labelled: bool = True,
) -> None:
    indices = np.unique(np.linspace(0, times.size - 1, n_snapshots).round().astype(int))
    alphas = np.linspace(*_SNAPSHOT_ALPHA_RANGE, indices.size)
    for index, alpha in zip(indices, alphas, strict=True):
        corners = _rectangle_corners(path[index], size_xy, float(yaw[index]))
        ax.add_patch(
            Polygon(corners, closed=True, facecolor=colour, edgecolor=colour, alpha=float(alpha))
        )
        if not labelled:
            continue
        ax.annotate(
            f"{times[index]:.1f} s",
            xy=(path[index, 0], path[index, 1]),
            xytext=(0, 7),  # above the centre, clear of the path line and start marker
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=7,
            color="black",
        )


def _obstacle_corners(obstacle: Mapping[str, object]) -> FloatArray:
    """Footprint corners (4, 2) of a static box {center, size, yaw} (a scenario's obstacle)."""
    centre = np.asarray(obstacle["center"], float)
    size = np.asarray(obstacle["size"], float)
    return _rectangle_corners(centre, size[:2], float(cast(float, obstacle.get("yaw", 0.0))))


def trajectory_figure(
    times: FloatArray,
    positions: Mapping[str, FloatArray],
    shape_sizes: Mapping[str, FloatArray],
    yaws: Mapping[str, FloatArray],
    goals: Mapping[str, FloatArray],
    title: str = "",
    n_snapshots: int = 6,
    obstacles: Sequence[Mapping[str, object]] = (),
) -> Figure:
    """Top view (x-y) of the agents' paths with their shapes at a few instants (paper Fig. 3).

    Each agent gets one path line (labelled with its id), its rectangular cross-section
    (size[:2] rotated by yaw) at `n_snapshots` evenly spaced times with increasing opacity
    and time labels, a start marker (o) and a goal marker (x). The closest centre-to-centre
    approach over all pairs (3-D distance) is drawn as a dashed line and annotated. Static
    obstacles are grey footprints. With more than 8 agents only a few carry time labels (the
    snapshots are at the same instants for all), and with more than 16 the legend lists no
    agents (colour runs with the agent's index).

    Args:
        times: Sample times, shape (n,), seconds.
        positions: Agent id -> centre positions, shape (n, 3), metres.
        shape_sizes: Agent id -> box size (x, y, z), shape (3,), metres.
        yaws: Agent id -> yaw angle, shape (n,), radians.
        goals: Agent id -> goal position, shape (3,), metres.
        title: Axes title.
        n_snapshots: Number of shape snapshots per agent, >= 1.
        obstacles: Static boxes ({"center", "size", "yaw"}, as in a scenario), drawn grey.

    Returns:
        The figure (one axes).
    """
    t = _check_times(times)
    paths = _check_positions(t, positions)
    agents = list(paths)
    sizes = _check_per_agent(shape_sizes, agents, (3,), "shape_sizes")
    yaw = _check_per_agent(yaws, agents, (t.size,), "yaws")
    goal = _check_per_agent(goals, agents, (3,), "goals")
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int) or n_snapshots < 1:
        raise ValueError(f"n_snapshots must be an integer >= 1, got {n_snapshots!r}")

    many = len(agents) > _LISTED_AGENTS
    fig = Figure(figsize=(7.6, 7.0) if many else (6.4, 6.0), layout="constrained")
    ax = fig.add_subplot()
    for obstacle in obstacles:
        ax.add_patch(Polygon(_obstacle_corners(obstacle), closed=True, color=_OBSTACLE_COLOUR))
    every = max(1, -(-len(agents) // _LABELLED_AGENTS))  # ceil: at most 8 labelled agents
    width = 1.0 if many else 1.8
    handles: list[Artist] = []  # lines, and the obstacles' Polygon
    for k, (agent, colour) in enumerate(zip(agents, _agent_colours(len(agents)), strict=True)):
        path = paths[agent]
        (line,) = ax.plot(path[:, 0], path[:, 1], color=colour, linewidth=width, label=agent)
        if not many:
            handles.append(line)
        _draw_snapshots(
            ax, t, path, sizes[agent][:2], yaw[agent], colour, n_snapshots, k % every == 0
        )
        ax.plot(path[0, 0], path[0, 1], marker="o", color=colour, linestyle="none")
        ax.plot(goal[agent][0], goal[agent][1], marker="x", markersize=9, mew=2, color=colour)
    if many:
        handles.append(
            Line2D(
                [], [], color="grey", label=f"{len(agents)} agents, coloured a1 … a{len(agents)}"
            )
        )
    if len(obstacles):
        handles.append(
            Polygon(np.zeros((3, 2)), color=_OBSTACLE_COLOUR, label=f"{len(obstacles)} obstacles")
        )

    handles.append(Line2D([], [], marker="o", color="grey", linestyle="none", label="start"))
    handles.append(Line2D([], [], marker="x", color="grey", linestyle="none", mew=2, label="goal"))
    closest = _closest_approach(paths)
    if closest is not None:
        a, b, index, distance = closest
        pa, pb = paths[a][index], paths[b][index]
        ax.plot([pa[0], pb[0]], [pa[1], pb[1]], color="black", linestyle="--", linewidth=1.0)
        ax.annotate(
            f"closest: {a}–{b}\n{distance:.2f} m at {t[index]:.1f} s",
            xy=(0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])),
            xytext=(12, 12),
            textcoords="offset points",
            fontsize=8,
            bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8, "linewidth": 0},
            arrowprops={"arrowstyle": "-", "color": "black", "linewidth": 0.6},
        )
        handles.append(Line2D([], [], color="black", linestyle="--", label="closest approach"))

    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(handles=handles, loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def _box_faces(obstacle: Mapping[str, object]) -> FloatArray:
    """The six faces (6, 4, 3) of a static box {center, size, yaw}."""
    centre = np.asarray(obstacle["center"], float)
    size = np.asarray(obstacle["size"], float)
    foot = _obstacle_corners(obstacle)
    low, high = centre[2] - size[2] / 2, centre[2] + size[2] / 2
    bottom = np.c_[foot, np.full(4, low)]
    top = np.c_[foot, np.full(4, high)]
    sides = [np.array([bottom[k], bottom[(k + 1) % 4], top[(k + 1) % 4], top[k]]) for k in range(4)]
    return np.array([bottom, top, *sides])


def formation_figure_3d(
    times: FloatArray,
    positions: Mapping[str, FloatArray],
    goals: Mapping[str, FloatArray],
    title: str = "",
    obstacles: Sequence[Mapping[str, object]] = (),
) -> Figure:
    """3-D paths of many agents, e.g. a formation swap (paper Fig. 6).

    Args:
        times: Sample times, shape (n,), seconds.
        positions: Agent id -> positions, shape (n, 3), metres.
        goals: Agent id -> goal position, shape (3,), metres.
        title: Axes title.
        obstacles: Static boxes ({"center", "size", "yaw"}), drawn as grey boxes.

    Returns:
        The figure (one 3-D axes, box aspect equal to the data's extent).
    """
    t = _check_times(times)
    paths = _check_positions(t, positions)
    agents = list(paths)
    goal = _check_per_agent(goals, agents, (3,), "goals")

    many = len(agents) > _LISTED_AGENTS
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    for obstacle in obstacles:
        ax.add_collection3d(Poly3DCollection(_box_faces(obstacle), color=_OBSTACLE_COLOUR))
    for agent, colour in zip(agents, _agent_colours(len(agents)), strict=True):
        path = paths[agent]
        ax.plot(
            path[:, 0],
            path[:, 1],
            path[:, 2],
            color=colour,
            linewidth=1.0 if many else 1.6,
            label=None if many else agent,
        )
        ax.plot([path[0, 0]], [path[0, 1]], [path[0, 2]], marker="o", color=colour)
        g = goal[agent]
        ax.plot([g[0]], [g[1]], [g[2]], marker="x", markersize=8, mew=2, color=colour)

    every = np.concatenate([np.vstack(list(paths.values())), np.vstack(list(goal.values()))])
    if len(obstacles):
        # Obstacles widen the box sideways only: their height would flatten the robots' space.
        level = float(every[:, 2].mean())
        footprints = np.vstack([_obstacle_corners(o) for o in obstacles])
        every = np.concatenate([every, np.c_[footprints, np.full(len(footprints), level)]])
    extent = np.ptp(every, axis=0)
    # Equal box aspect keeps distances comparable; a floor avoids a flat, degenerate box.
    # zoom < 1 leaves room for the z label, which a 3-D axes otherwise clips.
    ax.set_box_aspect(np.maximum(extent, 0.05 * max(float(extent.max()), 1.0)), zoom=0.85)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if many:
        ax.plot([], [], color="grey", label=f"{len(agents)} agents")
    ax.legend(loc="upper left", fontsize=8, title=f"t = {t[0]:.1f}–{t[-1]:.1f} s")
    if title:
        ax.set_title(title)
    return fig
