"""ChargeTactic: the reactive baseline's charge stop (levels a, b): to the nearest station, charge full, go on."""

from __future__ import annotations

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.messages import Instruction
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.planning.instructions import format_graph
from arcus.runtime.planning.reactive import nearest_station
from arcus.tactics.mission import route_instructions, route_path
from arcus.tactics.run_graph import RunGraphTactic

__all__ = ["ChargeTactic", "charge_stop"]


def charge_stop(
    env: EnvMap, model: Knowledge, *, threshold_mwh: float, capacity_mwh: float, speed: float
) -> tuple[list[Instruction], str] | None:
    """After a task, below ``threshold_mwh``: the way to the nearest station (fewest hops), a full charge there and
    the rest of the mission, with the waypoint it starts from; None when no stop is called for or none can be made.
    """
    mission = model.mission
    remaining = list(mission.targets[mission.next_task :])
    if not remaining or model.robot.charge_mwh >= threshold_mwh:
        return None
    here = mission.targets[mission.next_task - 1]
    to_station = nearest_station(env, here)
    if to_station is None:
        return None
    station = to_station[-1]
    onward = route_path(env.without_edges(mission.blocked), station, remaining)
    if onward is None:
        return None
    instructions = route_instructions(env, to_station, speed) if len(to_station) > 1 else []
    instructions.append(Instruction("Charge", (capacity_mwh,)))
    instructions += route_instructions(env, onward, speed)
    return instructions, here


class ChargeTactic(RunGraphTactic):
    """Run a charge stop as ``graph_id``; reported as the run-graph it is (its ``name``)."""

    def __init__(self, graph_id: str, instructions: list[Instruction], origin: str) -> None:
        super().__init__(graph_id, format_graph(instructions))
        self.instructions = instructions
        self.origin = origin
