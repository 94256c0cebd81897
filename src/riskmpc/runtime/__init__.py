"""Runtimes that carry observations and commands between agents and the plant.

`lockstep` is the in-process loop (`riskmpc.sim.loop`); `zenoh` puts the world and every agent
in its own OS process, talking over Eclipse Zenoh (`launch.run_zenoh`). The Zenoh modules need
the `runtime` extra and are imported only when used.
"""

__all__: list[str] = []
