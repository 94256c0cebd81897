"""Commands every plant accepts: finite, of the model's size, within its bounds up to 1 %."""

from __future__ import annotations

import numpy as np
import pytest

from riskmpc.dynamics import FIREFLY, Quadrotor
from riskmpc.sim.monitor import CommandError, checked_commands

DYN = Quadrotor(FIREFLY)


def test_a_command_just_beyond_a_bound_is_clipped_to_it():
    top = DYN.u_ub[0]
    got = checked_commands(DYN, ["a1"], {"a1": np.array([top * 1.005, 0.0, 0.0, -0.301])})
    np.testing.assert_array_equal(got["a1"], [top, 0.0, 0.0, -0.3])


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (np.array([np.nan, 0.0, 0.0, 0.0]), "not finite"),
        (np.array([10.0, 0.0, 0.0]), "4 elements"),
        (np.array([10.0, 0.0, 0.0, 0.31]), r"out of range in \['moment_z'\]"),
    ],
)
def test_a_bad_command_is_refused_naming_the_agent(command, message):
    with pytest.raises(CommandError, match=f"agent 'a2': .*{message}"):
        checked_commands(DYN, ["a1", "a2"], {"a1": DYN.hover_input(), "a2": command})
    with pytest.raises(CommandError, match="agent 'a2': no command"):
        checked_commands(DYN, ["a1", "a2"], {"a1": DYN.hover_input()})


def test_the_lowest_altitude_counts_every_plant_sample_not_only_control_instants():
    from riskmpc.config import AgentConfig, SimConfig
    from riskmpc.sim.monitor import RunMonitor

    agents = [
        AgentConfig(id="a1", start=(0.0, 0.0, 1.0), goal=(5.0, 0.0, 1.0)),
        AgentConfig(id="a2", start=(0.0, 9.0, 2.0), goal=(5.0, 9.0, 2.0)),
    ]
    monitor = RunMonitor(DYN, agents, SimConfig())
    states = {a.id: DYN.hover_state(np.array(a.start), 0.0) for a in agents}
    monitor.reset(states)
    dip = np.repeat(states["a1"][None], 101, axis=0)
    dip[50, 2] = 0.37  # between two control instants: both ends stay at 1 m
    monitor.update(
        {"a1": dip, "a2": np.repeat(states["a2"][None], 101, axis=0)}, np.linspace(0.0, 0.1, 101)
    )
    assert monitor.report()["min_altitude_plant_m"] == 0.37
