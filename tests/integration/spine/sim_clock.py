"""Waiting on the robot's sim clock over the bus: tests wait for sim-time conditions, never wall-clock sleeps."""

from __future__ import annotations

import asyncio

from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings
from arcus.runtime.messages import Clock, Keys, decode


async def until_sim_time(network: ZenohSettings, keys: Keys, sim_time: float, timeout: float = 60) -> None:
    """Return once the robot's clock (``sim/clock`` of ``keys``' run) has passed ``sim_time``; ``timeout`` wall
    seconds bound the whole wait, the session's opening included."""
    async with asyncio.timeout(timeout):
        async with ZenohBus(keys, network) as bus, bus.subscribe(keys.key("sim", "clock")) as clock:
            async for sample in clock:
                if decode(Clock, sample.payload, sample.key).sim_time >= sim_time:
                    return
