"""What each instruction of a graph does, as the model records it: where it ends and in which configuration."""

from __future__ import annotations

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.messages import Instruction, PlanStep

__all__ = ["plan_steps"]


def plan_steps(env: EnvMap, instructions: list[Instruction], origin: str, config: int) -> list[PlanStep]:
    """Return what each instruction does: where it ends (the waypoint a MoveAbsH drives to) and in which config."""
    steps = []
    here = origin
    for ins in instructions:
        if ins.op == "MoveAbsH":
            here = env.nearest_waypoint(ins.args[0], ins.args[1])[0]
            steps.append(PlanStep(kind="move", to=here, config=config))
        elif ins.op == "SetConfig":
            config = int(ins.args[0])
            steps.append(PlanStep(kind="config", to=here, config=config))
        else:
            steps.append(PlanStep(kind="charge", to=here, config=config))
    return steps
