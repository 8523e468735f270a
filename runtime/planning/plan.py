"""Plans: the actions a planner chose, their evaluation on the problem's cost model, legs and instructions.

Every planner returns actions (:class:`Move`, :class:`Reconfigure`, :class:`Charge`); :func:`evaluate` replays
them on the problem with one cost model, so the native planner, the Storm backend and the reactive planner are
timed and checked by the same code:

- ``Move(a, b)``: turn from the current heading to the heading of a-b (``|angle| / omega`` s), then drive
  ``length / speed`` s; the battery drains at the configuration's power for both.
- ``Reconfigure(c)``: ``reconf_time`` s at configuration ``c``'s power; uses one of the K reconfigurations.
- ``Charge(until)``: at a station, ``(until - charge) / charge_rate`` s, no drain.

With a battery quantum each action's energy is rounded up to a multiple of it (what the PRISM model does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from arcus.runtime.planning.instructions import Instruction, format_graph
from arcus.runtime.planning.problem import PlanningProblem
from arcus.runtime.ports import Clock

__all__ = [
    "Action",
    "Charge",
    "ChargeStop",
    "Leg",
    "Move",
    "Plan",
    "Reconfigure",
    "StepRecord",
    "elapsed_s",
    "evaluate",
    "infeasible",
    "plan_instructions",
    "plan_to_json",
]

_EPS = 1e-6


@dataclass(frozen=True, slots=True)
class Move:
    """Drive along the edge ``frm``-``to`` in the current configuration."""

    frm: str
    to: str


@dataclass(frozen=True, slots=True)
class Reconfigure:
    """Switch to the front's configuration at index ``config``."""

    config: int


@dataclass(frozen=True, slots=True)
class Charge:
    """Charge at the current station until the battery holds ``until`` mWh."""

    until: float


Action = Move | Reconfigure | Charge


@dataclass(frozen=True, slots=True)
class StepRecord:
    """One action as evaluated: where, in which configuration (front id), when, and what it cost."""

    kind: Literal["move", "reconfigure", "charge"]
    at: str
    to: str
    config: int
    start_s: float
    duration_s: float
    energy_mwh: float
    charge_after: float
    heading_after: float


@dataclass(frozen=True, slots=True)
class ChargeStop:
    """Charging at a station from one level to another (mWh), taking ``duration_s``."""

    at: str
    frm: float
    to: float
    duration_s: float


@dataclass(frozen=True, slots=True)
class Leg:
    """The part of a plan that ends at one target: its path, configurations (front ids) and charge stops."""

    target: str
    path: tuple[str, ...]
    configs: tuple[int, ...]
    charges: tuple[ChargeStop, ...]
    time_s: float
    energy_mwh: float


@dataclass(frozen=True)
class Plan:
    """A planner's answer. ``status`` is ``"ok"`` or ``"infeasible"`` (then ``reason`` says why).

    Attributes:
        optimal: the plan is proven time-optimal on the problem (on its battery quantum, if any).
        bounded: the planning bound was hit; the answer is the best found so far or the reactive fallback.
        fallback: ``""``, ``"best_so_far"`` or ``"reactive"``.
    """

    status: Literal["ok", "infeasible"]
    time_s: float
    energy_mwh: float
    actions: tuple[Action, ...] = ()
    steps: tuple[StepRecord, ...] = ()
    legs: tuple[Leg, ...] = ()
    reason: str = ""
    backend: str = ""
    optimal: bool = False
    bounded: bool = False
    fallback: str = ""
    planning_time_s: float = 0.0
    stats: dict[str, float] = field(default_factory=dict)


def elapsed_s(clock: Clock | None, started: float) -> float:
    """Seconds since ``started`` on ``clock``: a planner's planning time (0 when it is not measured)."""
    return 0.0 if clock is None else clock.monotonic_s() - started


def infeasible(reason: str, backend: str, **extra: Any) -> Plan:
    """Return the ``infeasible`` answer with its reason."""
    return Plan("infeasible", float("inf"), float("inf"), reason=reason, backend=backend, **extra)


def _advance(targets: Sequence[str], index: int, node: str) -> int:
    while index < len(targets) and targets[index] == node:
        index += 1
    return index


@dataclass
class _At:
    """Where a replay of actions is: waypoint, heading, charge, configuration, reconfigurations left."""

    here: str
    heading: float
    charge: float
    config: int
    reconfs_left: int


_Kind = Literal["move", "reconfigure", "charge"]


def _take(problem: PlanningProblem, at: _At, action: Action) -> tuple[_Kind, float, float] | str:
    """Take ``action`` from ``at`` (which it moves on): its kind, duration and energy, or why it cannot be taken."""
    env, configs = problem.map, problem.configs
    if isinstance(action, Move):
        if action.frm != at.here:
            return f"the robot is at {at.here}, not {action.frm}"
        if (min(action.frm, action.to), max(action.frm, action.to)) not in env.edges:
            return f"there is no usable edge {action.frm}-{action.to}"
        c = configs[at.config]
        to_heading = env.heading(action.frm, action.to)
        duration = problem.turn_time(at.heading, to_heading) + env.length(action.frm, action.to) / c.speed
        at.here, at.heading = action.to, to_heading
        return "move", duration, problem.energy(c.drain * duration)
    if isinstance(action, Reconfigure):
        if at.reconfs_left <= 0:
            return f"no reconfigurations left (K={problem.reconfs})"
        if not 0 <= action.config < len(configs):
            return f"no configuration at index {action.config}"
        at.reconfs_left -= 1
        at.config = action.config
        duration = problem.reconf_time
        return "reconfigure", duration, problem.energy(configs[at.config].drain * duration)
    if at.here not in problem.is_station:
        return f"{at.here} is not a charging station"
    if action.until > problem.capacity + _EPS or action.until < at.charge - _EPS:
        return f"cannot charge from {at.charge:.1f} to {action.until:.1f} mWh (capacity {problem.capacity:.1f})"
    duration = (action.until - at.charge) / problem.charge_rate
    at.charge = action.until
    return "charge", duration, 0.0


def _leg(problem: PlanningProblem, target: str, part: Sequence[StepRecord], here: str, config: int) -> Leg:
    """The leg to ``target`` made of the steps ``part`` (none: the robot stands at it, ``here``, in ``config``)."""
    path = [part[0].at] if part else [here]
    path += [s.to for s in part if s.kind == "move"]
    used: list[int] = []
    for s in part:
        if not used or used[-1] != s.config:
            used.append(s.config)
    charges = tuple(
        ChargeStop(s.at, s.charge_after - s.duration_s * problem.charge_rate, s.charge_after, s.duration_s)
        for s in part
        if s.kind == "charge"
    )
    return Leg(
        target,
        tuple(path),
        tuple(used) or (problem.configs[config].id,),
        charges,
        sum(s.duration_s for s in part),
        sum(s.energy_mwh for s in part),
    )


def evaluate(problem: PlanningProblem, actions: Sequence[Action], backend: str = "") -> Plan:
    """Replay ``actions`` on the problem's cost model and return the plan, or ``infeasible`` with the reason.

    A plan is feasible when every action is allowed where it is taken, the charge never falls below the floor,
    no more than ``reconfs`` reconfigurations are made and every target is visited in order.
    """
    at = _At(problem.start, problem.heading, problem.charge, problem.config, problem.reconfs)
    targets = problem.targets
    clock = 0.0
    drained = 0.0
    progress = _advance(targets, 0, at.here)
    steps: list[StepRecord] = []
    legs: list[Leg] = []
    leg_start = 0
    if at.charge < problem.floor - _EPS and not (actions and isinstance(actions[0], Charge)):
        return infeasible(f"the start charge {at.charge:.1f} mWh is below the floor {problem.floor:.1f} mWh", backend)

    def close_leg(upto: int) -> None:
        nonlocal leg_start
        legs.append(_leg(problem, targets[len(legs)], steps[leg_start:upto], at.here, at.config))
        leg_start = upto

    for _ in range(progress):
        close_leg(0)
    for k, action in enumerate(actions):
        where = f"action {k} ({action})"
        if progress == len(targets):
            return infeasible(f"{where}: the mission was already complete", backend)
        taken = _take(problem, at, action)
        if isinstance(taken, str):
            return infeasible(f"{where}: {taken}", backend)
        kind, duration, energy = taken
        at.charge -= energy
        if at.charge < problem.floor - _EPS:
            return infeasible(
                f"{where}: the charge would fall to {at.charge:.1f} mWh, below the floor {problem.floor:.1f} mWh",
                backend,
            )
        at_from = steps[-1].to if steps else problem.start
        config_id = problem.configs[at.config].id
        steps.append(StepRecord(kind, at_from, at.here, config_id, clock, duration, energy, at.charge, at.heading))
        clock += duration
        drained += energy
        before = progress
        if kind == "move":
            progress = _advance(targets, progress, at.here)
        for _ in range(progress - before):
            close_leg(len(steps))
    if progress < len(targets):
        return infeasible(
            f"the plan ends at {at.here} with {len(targets) - progress} target(s) not visited "
            f"(next {targets[progress]})",
            backend,
        )
    return Plan("ok", clock, drained, tuple(actions), tuple(steps), tuple(legs), backend=backend)


def plan_instructions(problem: PlanningProblem, plan: Plan) -> list[Instruction]:
    """Return the plan as instructions: ``SetConfig``, ``MoveAbsH`` and ``Charge`` in CP1's form.

    Each ``MoveAbsH`` drives to its waypoint at the configuration's speed and then faces the heading of the
    next move (CP1's convention), or keeps its own heading when it is the last.
    """
    out: list[Instruction] = []
    moves = [s for s in plan.steps if s.kind == "move"]
    next_heading = {
        id(m): (moves[i + 1].heading_after if i + 1 < len(moves) else m.heading_after) for i, m in enumerate(moves)
    }
    speed = problem.configs[problem.config].speed
    by_id = {c.id: c for c in problem.configs}
    for step in plan.steps:
        if step.kind == "reconfigure":
            speed = by_id[step.config].speed
            out.append(Instruction("SetConfig", (float(by_id[step.config].bitmask),)))
        elif step.kind == "charge":
            out.append(Instruction("Charge", (step.charge_after,)))
        else:
            w = problem.map.waypoints[step.to]
            out.append(Instruction("MoveAbsH", (w.x, w.y, speed, next_heading[id(step)])))
    return out


def plan_to_json(problem: PlanningProblem, plan: Plan) -> dict[str, Any]:
    """Return the plan as the CLI's ``--json`` object."""
    ok = plan.status == "ok"
    instructions = plan_instructions(problem, plan) if ok else []
    return {
        "status": plan.status,
        "time_s": plan.time_s if ok else None,
        "energy_mwh": plan.energy_mwh if ok else None,
        "legs": [
            {
                "target": leg.target,
                "path": list(leg.path),
                "configs": list(leg.configs),
                "charges": [
                    {"at": c.at, "from_mwh": c.frm, "to_mwh": c.to, "duration_s": c.duration_s} for c in leg.charges
                ],
                "time_s": leg.time_s,
                "energy_mwh": leg.energy_mwh,
            }
            for leg in plan.legs
        ],
        "instructions": [{"op": i.op, "args": list(i.args)} for i in instructions],
        "graph": format_graph(instructions) if ok else None,
        "reason": plan.reason,
        "backend": plan.backend,
        "optimal": plan.optimal,
        "bounded": plan.bounded,
        "fallback": plan.fallback,
        "planning_time_s": plan.planning_time_s,
        "final_charge_mwh": plan.steps[-1].charge_after if ok and plan.steps else (problem.charge if ok else None),
        "stats": dict(plan.stats),
    }
