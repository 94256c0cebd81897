"""`riskmpc render`: a run directory becomes a GIF with one frame per recorded instant."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from riskmpc.config import load_scenario
from riskmpc.record import save_run
from riskmpc.runner import run_scenario
from riskmpc.sim.metrics import summarize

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
