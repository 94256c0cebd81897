"""The lockstep runtime: in one process, observe (with noise) -> agents step -> plant steps ->
record, every agent solving synchronously."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Mapping

from riskmpc.agent import Agent, Observation, Sighting
from riskmpc.config import ScenarioConfig
from riskmpc.prediction import Noise, NoNoise, SharedPlan
from riskmpc.runner import build_agents, make_dynamics, make_plant
from riskmpc.runtime.result import PeriodHook, Rollout, RunResult, describe
from riskmpc.sim.plant import Plant
from riskmpc.types import ExitStatus, FloatArray, Setting

__all__ = ["run_closed_loop", "run_scenario"]


def _observe(
    k: int,
    me: str,
    states: Mapping[str, FloatArray],
    sim: Plant,
    plans: Mapping[str, SharedPlan],
    setting: Setting,
    noise: Noise,
) -> Observation:
    shared = setting is Setting.DISTRIBUTED
    sightings = (
        Sighting(a.id, states[a.id], a.shape_size, plans.get(a.id) if shared else None)
        for a in sim.agents
        if a.id != me
    )
    return Observation.perceived(k, states[me].copy(), sightings, sim.dynamics, noise)


def run_closed_loop(
    sim: Plant,
    agents: Mapping[str, Agent],
    setting: Setting,
    observation_noise: Mapping[str, Noise] | None = None,
    seed: int = 0,
    on_step: Callable[[int, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    on_period: PeriodHook | None = None,
) -> Rollout:
    """Run until every agent is at its goal, a collision, the time limit, or an exception.

    An exception in a period ends the run with exit status ERROR and `Rollout.error` set; the
    periods before it are kept whole (no agent has a step more than the others). When `stop()`
    turns true (checked after every period; `riskmpc run` sets it on SIGINT or SIGTERM), the run
    ends there with exit status INTERRUPTED.

    All agents solve synchronously: at step k each receives the plans its neighbours broadcast
    at step k-1 (distributed setting), as in the paper's ROS setup.

    Args:
        sim: The simulator (reset here).
        agents: One Agent per simulated robot id.
        setting: Distributed (plans are shared) or decentralized (no communication).
        observation_noise: Per agent, noise on what it perceives of the others (NoNoise default).
        seed: Passed to `sim.reset`.
        on_step: Called with (step, time) after every period (progress bars).
        stop: Asked after every period whether to end the run there (see above).
        on_period: Called after every period with (k, t_k, the states at t_k, the steps taken
            there), e.g. `riskmpc.records.journal.Journal.period`.
    """
    noise = {a: (observation_noise or {}).get(a, NoNoise()) for a in agents}
    states = sim.reset(seed=seed)
    rollout = Rollout(times=[sim.time], states={a: [states[a].copy()] for a in agents})
    rollout.steps = {a: [] for a in agents}
    plans: dict[str, SharedPlan] = {}
    k, status = 0, ExitStatus.RUNNING
    try:
        while True:
            outputs = {
                a: agent.step(_observe(k, a, states, sim, plans, setting, noise[a]))
                for a, agent in agents.items()
            }
            if on_period is not None:
                on_period(k, rollout.times[k], states, outputs)
            states, status, info = sim.step({a: out.result.command for a, out in outputs.items()})
            plans = {a: out.plan for a, out in outputs.items()}
            for a, out in outputs.items():
                rollout.steps[a].append(out)
                rollout.states[a].append(states[a].copy())
            rollout.times.append(info.time)
            # What the run keeps grows with every period; left to the cyclic collector, its
            # full passes over it would land inside the agents' timed periods (100 ms with a
            # swarm). Frozen, the kept objects are no longer traversed.
            gc.freeze()
            k += 1
            if on_step is not None:
                on_step(k, info.time)
            if status.is_terminal:
                break
            if stop is not None and stop():
                status = ExitStatus.INTERRUPTED
                rollout.error = "stopped by SIGINT or SIGTERM"
                break
    # A bug must not lose the run: everything up to the last whole period is kept, and the
    # status says why it ended. KeyboardInterrupt and SystemExit still stop it at once.
    except Exception as exc:
        status = ExitStatus.ERROR
        rollout.error = f"{type(exc).__name__}: {exc}"

    finally:
        gc.unfreeze()  # what the run leaves behind may be collected again
    rollout.exit_status = status
    rollout.pairs = dict(sim.pairs)
    rollout.goal_times = dict(sim.goal_times)
    rollout.path_length = dict(sim.path_length)
    # `report` is optional beyond the Plant contract: only physics plants have more to say.
    report = getattr(sim, "report", None)
    rollout.plant_report = report() if callable(report) else {}
    return rollout


def run_scenario(
    scenario: ScenarioConfig,
    on_step: Callable[[int, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    on_period: PeriodHook | None = None,
) -> RunResult:
    """Build everything a scenario describes and run it in closed loop (`stop`, `on_period`:
    `run_closed_loop`'s)."""
    start = time.perf_counter()
    dynamics = make_dynamics(scenario.model)
    agents, observation_noise = build_agents(scenario, dynamics)
    sim = make_plant(scenario, dynamics)
    rollout = run_closed_loop(
        sim,
        agents,
        scenario.prediction.setting,
        observation_noise,
        seed=scenario.seed,
        on_step=on_step,
        stop=stop,
        on_period=on_period,
    )
    describe(rollout, scenario)
    return RunResult(scenario, rollout, agents, time.perf_counter() - start)
