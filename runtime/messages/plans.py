"""Plans and their parts (instructions, steps, rescues, the learned front); the planner's answer; tactic outcomes."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar, Literal

from pydantic import Field

from arcus.runtime.messages.base import Frozen, Message

__all__ = [
    "FrontEntry",
    "Instruction",
    "InstructionOp",
    "LearningState",
    "PlanMessage",
    "PlanStep",
    "ProblemKind",
    "Rescue",
    "TacticOutcome",
]


class FrontEntry(Frozen):
    """One configuration of the learned front: its id (bitmask), predicted power and speed."""

    config: int = Field(ge=0)
    power_w: float = Field(ge=0.0, allow_inf_nan=False)
    speed: float = Field(gt=0.0, allow_inf_nan=False)


InstructionOp = Literal["MoveAbsH", "SetConfig", "Charge"]


class Instruction(Frozen):
    """One instruction of a graph: ``MoveAbsH`` (x, y, speed, theta), ``SetConfig`` (id) or ``Charge`` (until mWh).

    The one form an instruction takes from the planner to the robot's edge, where CP1's text form is written from
    it (``runtime/planning/instructions.py``) and parsed back to it in the robot. Built positionally, as the planners
    do: ``Instruction("Charge", (32560.0,))``.
    """

    op: InstructionOp
    args: tuple[float, ...]

    def __init__(self, op: InstructionOp | None = None, args: Sequence[float] | None = None, **data: Any) -> None:
        # Pydantic calls this when it decodes a plan, too: what is missing or extra stays its ValidationError.
        given = {name: value for name, value in (("op", op), ("args", args)) if value is not None}
        super().__init__(**given, **data)


class PlanStep(Frozen):
    """What one instruction of a graph does: drive to ``to``, switch to ``config``, or charge (at ``to``)."""

    kind: Literal["move", "config", "charge"]
    to: str = Field(description="the waypoint the robot is at when the instruction ends")
    config: int = Field(ge=0, description="the configuration the instruction runs in (after it, for config)")


class Rescue(Frozen):
    """A plan that lets the charge fall below the floor to reach a station, because no plan keeps the floor.

    The floor is a margin, not the end of the battery (docs/adaptation.md, "The rescue"): the plan drives to the
    station it can reach losing the least charge below the floor, charges there, and plans the rest with the floor.
    """

    station: str = Field(description="the charging station the plan charges at first")
    charge_step: int = Field(ge=0, description="the index, in the plan's steps, of that charge")
    lowest_mwh: float = Field(ge=0.0, description="the lowest charge the plan expects before it (at planned power)")
    below_floor_mwh: float = Field(ge=0.0, description="how far below the floor that is")


class LearningState(Frozen):
    """What level d needs to re-learn online: the learner, its offline measurements, and the speed model."""

    learner: str
    seed: int
    options: list[str]
    configs: list[int]
    power_w: list[float]
    speed_model: dict[str, Any] = Field(description="the learned speed model (Arcus JSON form)")


ProblemKind = Literal["new-mission", "blocked-edge", "fleet-blocked-edge", "energy", "stuck", "drift"]


class PlanMessage(Message):
    """The planner's answer to a problem: a graph to run, or why there is none."""

    SCHEMA: ClassVar[str] = "arcus.Plan"
    trigger: ProblemKind
    for_graph: str = Field(description="the plan this one replaces")
    graph_id: str
    status: Literal["ok", "bounded", "infeasible", "unchanged"] = Field(
        description="unchanged: the new plan is the one running; nothing is sent to the robot"
    )
    reason: str = ""
    instructions: list[Instruction] = Field(
        default_factory=list, description="the graph to run, typed (the executor sends these)"
    )
    graph: str = Field(default="", description="the same graph in CP1's text form, for people to read")
    steps: list[PlanStep] = Field(default_factory=list)
    origin: str = ""
    front: list[FrontEntry] = Field(default_factory=list, description="level d: the front re-learned for this plan")
    rescue: Rescue | None = Field(
        default=None, description="no plan keeps the floor: this one goes below it to a station (how far, where)"
    )
    time_s: float | None = None
    energy_mwh: float | None = None
    expansions: int = Field(default=0, ge=0, description="labels the planner's search expanded")
    planning_wall_s: float = Field(ge=0.0, description="a metric, never read by a decision")
    problem_sim_time: float
    problem_seen_wall_ns: int = 0


class TacticOutcome(Message):
    """How a tactic ended, and how long the adaptation took from problem to running graph."""

    SCHEMA: ClassVar[str] = "arcus.TacticOutcome"
    tactic: str
    graph_id: str
    outcome: Literal["done", "failed", "timed-out"]
    reason: str = ""
    trigger: str = ""
    reaction_sim_s: float | None = None
    reaction_wall_s: float | None = None
    planning_wall_s: float | None = None
    configs_used: list[int] = Field(default_factory=list)
    reconfigurations: int = 0
    rescue: Rescue | None = Field(default=None, description="the plan enacted was a rescue (docs/adaptation.md)")
