"""`riskmpc render`: a run directory becomes a GIF with one frame per recorded instant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import require
from riskmpc.config import load_scenario
from riskmpc.records.metrics import summarize
from riskmpc.records.run_dir import save_run
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


@pytest.mark.mujoco
def test_a_numerical_run_renders_with_its_plans(tmp_path):
    from PIL import Image

    from riskmpc.sim.mujoco_render import render_run

    scenario = load_scenario(CROSSING, {"mpc.horizon": 10, "risk.n_samples": 3, "sim.t_final": 0.3})
    result = run_scenario(scenario)
    save_run(tmp_path, scenario, result.rollout, result.controllers, summarize(result.rollout))

    def frame(name: str) -> np.ndarray:
        try:
            path = render_run(tmp_path, tmp_path / name, width=320, height=180)
        except RuntimeError as exc:  # no OpenGL context on this machine (MUJOCO_GL)
            pytest.skip(f"offscreen rendering unavailable: {exc}")
        with Image.open(path) as gif:
            assert gif.size == (320, 180)
            assert gif.n_frames == len(result.rollout.times)  # 0, 0.1, 0.2, 0.3 s
            gif.seek(1)
            return np.asarray(gif.convert("RGB")).astype(int)

    with_plans = frame("with.gif")
    for audit in tmp_path.glob("audit_*.npz"):
        audit.unlink()
    without = frame("without.gif")
    # The plans (drawn from the audit record) are the only difference between the two frames.
    changed = np.abs(with_plans - without).max(axis=-1) > 40
    assert changed.sum() > 20
    np.testing.assert_array_equal(frame("again.gif"), without)  # deterministic


@pytest.mark.mujoco
def test_an_mp4_holds_the_same_frames_as_the_gif(tmp_path):
    import imageio.v2 as imageio
    from PIL import Image

    from riskmpc.sim.mujoco_render import render_run

    scenario = load_scenario(CROSSING, {"mpc.horizon": 10, "risk.n_samples": 3, "sim.t_final": 0.3})
    result = run_scenario(scenario)
    save_run(tmp_path, scenario, result.rollout, result.controllers, summarize(result.rollout))
    try:
        gif = render_run(tmp_path, tmp_path / "run.gif", width=320, height=180)
    except RuntimeError as exc:  # no OpenGL context on this machine (MUJOCO_GL)
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    video = render_run(tmp_path, tmp_path / "run.mp4", width=320, height=180)
    with imageio.get_reader(video) as reader:
        assert reader.get_meta_data()["fps"] == pytest.approx(10.0)
        frames = [np.asarray(f, int) for f in reader]
    assert len(frames) == len(result.rollout.times)
    with Image.open(gif) as g:
        g.seek(2)
        expected = np.asarray(g.convert("RGB"), int)
    # H.264 is lossy: the same picture up to compression noise.
    assert frames[2].shape == expected.shape
    assert np.mean(np.abs(frames[2] - expected)) < 6.0


def test_render_refuses_an_unknown_video_format(tmp_path):
    require("mujoco")
    from riskmpc.sim.mujoco_render import render_run

    with pytest.raises(ValueError, match=r"out: run.avi must end in one of \['.gif', '.mp4'\]"):
        render_run(tmp_path, tmp_path / "run.avi")
