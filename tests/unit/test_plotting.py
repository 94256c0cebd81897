from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from riskmpc.plotting import (  # noqa: E402
    formation_figure_3d,
    prediction_error_figure,
    save_figure,
    trajectory_figure,
)


def _crossing() -> dict:
    times = np.linspace(0.0, 4.0, 41)
    s = times / 4.0
    positions = {
        "a": np.column_stack([-4.0 + 8.0 * s, 0.5 * np.sin(np.pi * s), np.ones_like(s)]),
        "b": np.column_stack([4.0 - 8.0 * s, -0.5 * np.sin(np.pi * s), np.ones_like(s)]),
    }
    return {
        "times": times,
        "positions": positions,
        "shape_sizes": {"a": [2.0, 1.0, 10.0], "b": [2.0, 2.0, 10.0]},
        "yaws": {"a": np.full(41, np.pi / 2), "b": np.full(41, np.pi / 6)},
        "goals": {"a": [4.0, 0.0, 1.0], "b": [-4.0, 0.0, 1.0]},
    }


def test_trajectory_figure_draws_one_path_line_per_agent_with_the_data() -> None:
    data = _crossing()
    fig = trajectory_figure(**data, title="crossing", n_snapshots=5)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    for agent, path in data["positions"].items():
        lines = [line for line in ax.get_lines() if line.get_label() == agent]
        assert len(lines) == 1
        np.testing.assert_allclose(lines[0].get_xydata(), path[:, :2])
    legend_labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend_labels[:2] == ["a", "b"]


def test_trajectory_figure_snapshots_are_rotated_rectangles() -> None:
    data = _crossing()
    fig = trajectory_figure(**data, n_snapshots=5)
    patches = [p for p in fig.axes[0].patches if isinstance(p, Polygon)]
    assert len(patches) == 2 * 5
    # Agent a's first snapshot: 2 x 1 rectangle at (-4, 0) turned by 90 degrees -> it spans
    # 1 m in x and 2 m in y. Corners worked out by hand.
    corners = patches[0].get_xy()[:4]
    expected = {(-4.5, -1.0), (-3.5, -1.0), (-3.5, 1.0), (-4.5, 1.0)}
    assert {tuple(np.round(c, 9) + 0.0) for c in corners} == expected
    # Agent b's first snapshot: 2 x 2 square at (4, 0) turned by +30 degrees (counter-
    # clockwise): corners centre +- u +- v with u = (cos 30, sin 30), v = (-sin 30, cos 30).
    u = np.array([np.sqrt(3) / 2, 0.5])
    v = np.array([-0.5, np.sqrt(3) / 2])
    expected_b = [np.array([4.0, 0.0]) + su * u + sv * v for su in (-1, 1) for sv in (-1, 1)]
    corners_b = patches[5].get_xy()[:4]
    assert {tuple(np.round(c, 9)) for c in corners_b} == {tuple(np.round(c, 9)) for c in expected_b}
    # Opacity increases with time for each agent.
    alphas = [p.get_alpha() for p in patches[:5]]
    assert all(x < y for x, y in zip(alphas, alphas[1:], strict=False))


def test_trajectory_figure_annotates_closest_approach() -> None:
    data = _crossing()
    fig = trajectory_figure(**data)
    ax = fig.axes[0]
    pa, pb = data["positions"]["a"], data["positions"]["b"]
    # Brute force over all instants.
    distances = [np.sqrt(np.sum((pa[i] - pb[i]) ** 2)) for i in range(len(pa))]
    index = int(np.argmin(distances))
    assert index == 20  # the paths cross at t = 2 s, where both are at x = 0
    texts = [t.get_text() for t in ax.texts if t.get_text().startswith("closest")]
    assert len(texts) == 1
    assert f"{distances[index]:.2f} m" in texts[0]
    assert "a–b" in texts[0] and "2.0 s" in texts[0]
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 1
    np.testing.assert_allclose(dashed[0].get_xydata(), [pa[index, :2], pb[index, :2]])


def test_trajectory_figure_rejects_missing_agent_data() -> None:
    data = _crossing()
    data["yaws"] = {"a": data["yaws"]["a"]}
    with pytest.raises(ValueError, match="yaws"):
        trajectory_figure(**data)
    data = _crossing()
    data["positions"]["a"] = data["positions"]["a"][:-1]
    with pytest.raises(ValueError, match="positions"):
        trajectory_figure(**data)
    with pytest.raises(ValueError, match="n_snapshots"):
        trajectory_figure(**_crossing(), n_snapshots=0)


def test_formation_figure_3d_draws_each_path() -> None:
    times = np.linspace(0.0, 2.0, 11)
    positions = {
        f"d{i}": np.column_stack([times * i, np.full(11, float(i)), 1.0 + 0.1 * times])
        for i in range(6)
    }
    goals = {agent: path[-1] for agent, path in positions.items()}
    fig = formation_figure_3d(times, positions, goals, title="swap")
    ax = fig.axes[0]
    assert ax.name == "3d"
    for agent, path in positions.items():
        lines = [line for line in ax.get_lines() if line.get_label() == agent]
        assert len(lines) == 1
        x, y, z = lines[0].get_data_3d()
        np.testing.assert_allclose(np.column_stack([x, y, z]), path)


def _errors() -> np.ndarray:
    # 4 records, T = 3; NaN where the record has no error for that step.
    e = np.array(
        [
            [[0.1, 0.0, 0.0], [0.2, -0.1, 0.0], [np.nan] * 3],
            [[0.3, 0.2, 0.0], [np.nan] * 3, [np.nan] * 3],
            [[0.0, -0.2, 0.0], [0.4, 0.1, 0.0], [0.6, 0.3, 0.0]],
            [[0.2, 0.1, 0.0], [0.6, 0.3, 0.0], [1.0, -0.2, 0.0]],
        ]
    )
    return e


def _line(ax, label: str):
    (line,) = [line for line in ax.get_lines() if line.get_label() == label]
    return line


def test_error_figure_mean_lines_match_nan_aware_mean() -> None:
    errors = _errors()
    fig = prediction_error_figure(errors, dt=0.1, title="crossing")
    ax_comp, ax_norm = fig.axes[:2]
    # Hand-computed means over the finite records of each step.
    np.testing.assert_allclose(_line(ax_comp, "x").get_xydata()[:, 1], [0.15, 0.4, 0.8])
    np.testing.assert_allclose(_line(ax_comp, "y").get_xydata()[:, 1], [0.025, 0.1, 0.05])
    np.testing.assert_allclose(_line(ax_comp, "x").get_xydata()[:, 0], [1, 2, 3])
    # The norm, independently: per record hypot, then the mean over finite ones.
    norms = np.hypot(errors[..., 0], errors[..., 1])
    expected_norm = [np.mean(col[np.isfinite(col)]) for col in norms.T]
    np.testing.assert_allclose(_line(ax_norm, "norm").get_xydata()[:, 1], expected_norm)
    # Planar data: no z line.
    assert [t.get_text() for t in ax_comp.get_legend().get_texts()] == ["x", "y"]


def test_error_figure_band_is_mean_plus_minus_population_std() -> None:
    errors = _errors()
    fig = prediction_error_figure(errors, dt=0.1)
    (band,) = fig.axes[0].collections[:1]  # the x component's band
    vertices = band.get_paths()[0].vertices
    at_step_3 = np.unique(np.round(vertices[np.isclose(vertices[:, 0], 3.0), 1], 12))
    # Step 3, x: values 0.6 and 1.0 -> mean 0.8, population std 0.2.
    np.testing.assert_allclose(at_step_3, [0.6, 1.0])


def test_error_figure_shows_z_when_not_flat_and_handles_empty_steps() -> None:
    errors = _errors()
    errors[2, 0, 2] = 0.5
    errors[:, 2, :] = np.nan  # no record for l = 3: NaN mean, no warning
    fig = prediction_error_figure(errors, dt=0.1)
    ax_comp = fig.axes[0]
    assert [t.get_text() for t in ax_comp.get_legend().get_texts()] == ["x", "y", "z"]
    z_mean = _line(ax_comp, "z").get_xydata()[:, 1]
    np.testing.assert_allclose(z_mean[:2], [0.125, 0.0])
    assert np.isnan(z_mean[2])


def test_error_figure_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="errors"):
        prediction_error_figure(np.zeros((4, 3, 2)), dt=0.1)
    with pytest.raises(ValueError, match="errors"):
        prediction_error_figure(np.full((2, 3, 3), np.nan), dt=0.1)
    with pytest.raises(ValueError, match="dt"):
        prediction_error_figure(_errors(), dt=0.0)


def test_save_figure_writes_non_empty_files(tmp_path: Path) -> None:
    fig = prediction_error_figure(_errors(), dt=0.1)
    written = save_figure(fig, tmp_path / "sub" / "errors.run1")
    assert written == [tmp_path / "sub" / "errors.run1.png", tmp_path / "sub" / "errors.run1.svg"]
    png = written[0].read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000
    assert b"<svg" in written[1].read_bytes()
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == [
        "errors.run1.png",
        "errors.run1.svg",
    ]


def test_save_figure_trajectory_png(tmp_path: Path) -> None:
    (path,) = save_figure(trajectory_figure(**_crossing()), tmp_path / "traj", formats=("png",))
    assert path.stat().st_size > 1000


def test_save_figure_rejects_unknown_format(tmp_path: Path) -> None:
    fig = prediction_error_figure(_errors(), dt=0.1)
    with pytest.raises(ValueError, match="formats"):
        save_figure(fig, tmp_path / "x", formats=("bmp3",))
    with pytest.raises(ValueError, match="formats"):
        save_figure(fig, tmp_path / "x", formats="png")


def test_trajectory_figure_picks_the_closest_pair_among_three() -> None:
    times = np.array([0.0, 1.0, 2.0])
    positions = {
        "a": np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        "b": np.array([[5.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]]),  # nearest a: 3 m
        "c": np.array([[9.0, 9.0, 0.0], [4.0, 0.5, 0.0], [9.0, 0.0, 0.0]]),  # nearest b: 1.12 m
    }
    agents = list(positions)
    fig = trajectory_figure(
        times,
        positions,
        shape_sizes={a: [1.0, 1.0, 1.0] for a in agents},
        yaws={a: np.zeros(3) for a in agents},
        goals={a: [0.0, 0.0, 0.0] for a in agents},
    )
    (text,) = [t.get_text() for t in fig.axes[0].texts if t.get_text().startswith("closest")]
    # b-c at t = 1 s: sqrt(1^2 + 0.5^2) = 1.118 m beats a-b (3 m) and a-c.
    assert "b–c" in text and "1.12 m" in text and "1.0 s" in text
