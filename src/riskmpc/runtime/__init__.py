"""Runtimes that carry observations and commands between the agents and the plant.

`lockstep` runs every agent and the plant in this process, synchronously; `launch` (the zenoh
runtime) puts the world and every agent in its own OS process, talking over Eclipse Zenoh.
Both return a `result.RunResult`. The Zenoh modules need the `runtime` extra and are imported
only when used.
"""

__all__: list[str] = []
