"""The harness's perturbation requests to the robot: an obstacle placed or removed, the battery set.

Each asks on the robot's ``perturb/<effect>`` key and returns the robot's reply (applied, or refused and why). The
spec's :class:`~arcus.runtime.harness.driver.PerturbationDriver` and ``serve-cp1``'s gates (``runtime/cp1ta/gate.py``)
send theirs through these; ``arcus perturb`` asks on its own keys instead.
"""

from __future__ import annotations

from arcus.runtime.messages import EffectReply, Message, PlaceObstacle, RemoveObstacle, SetBattery, decode
from arcus.runtime.ports import Bus

__all__ = ["place_obstacle", "remove_obstacle", "set_battery"]


async def place_obstacle(bus: Bus, x: float, y: float) -> EffectReply:
    """Ask the robot to place an obstacle at (``x``, ``y``)."""
    return await _ask(bus, "place_obstacle", PlaceObstacle(sim_time=0.0, x=x, y=y))


async def remove_obstacle(bus: Bus, obstacle_id: str) -> EffectReply:
    """Ask the robot to remove the obstacle it placed as ``obstacle_id``."""
    return await _ask(bus, "remove_obstacle", RemoveObstacle(sim_time=0.0, obstacle_id=obstacle_id))


async def set_battery(bus: Bus, charge_mwh: float) -> EffectReply:
    """Ask the robot to set its battery to ``charge_mwh``."""
    return await _ask(bus, "set_battery", SetBattery(sim_time=0.0, charge_mwh=charge_mwh))


async def _ask(bus: Bus, effect: str, request: Message) -> EffectReply:
    """The robot's reply to ``request`` on ``perturb/<effect>``.

    Raises:
        BusError: no reply came.
        InputError: the reply is not one.
    """
    sample = await bus.query(bus.keys.key("perturb", effect), request)
    return decode(EffectReply, sample.payload, sample.key)
