"""Replanner: the planning problem of a running mission, solved by the native planner over the learned front.

Pure. Given the model (a replica) and the problem an analyzer raised, it decides where the new plan starts:

- ``new-mission``: at the mission's start waypoint;
- ``blocked-edge``: back at the waypoint the robot came from (the edge ahead is now blocked);
- ``energy`` (and ``drift``): at the waypoint the robot is driving to (or stands at).

On ``drift`` (level d) it first re-learns the power model from the offline measurements and what the battery has
shown (:func:`relearn`) and plans over the new front, which the plan carries to the model.

A lead-in ``MoveAbsH`` takes the robot there first; its time and energy, costed as a planned Move (the turn from the
robot's yaw onto its heading, then the drive, at the current configuration's power), are taken off the charge the
plan starts with. If the robot's configuration is not on the front (the default one, at the start of a level-c
mission), the plan starts in the front's most energy-efficient configuration and the graph begins with that
``SetConfig``.

When no plan keeps the floor and the robot is not at a station, it plans a rescue (docs/adaptation.md, "The
rescue"): the way to the station it can reach losing the least charge below the floor (down to empty at the most;
turning back along the edge it is on counts), a charge there, and the rest of the mission with the floor. The plan
says so (:class:`~arcus.runtime.messages.Rescue`); it gives up only when no station can be reached, and the reason says
so.

Every power is planned times the energy margin, at the larger of its learned value and what the battery has shown
that configuration draw: exactly what the energy predictor checks, so a fresh plan never trips it (the two cannot
disagree into a loop of replans). Charge stops carry a reserve (see ``_with_reserve``). The search is bounded by
expansions, not wall time, so replay gives the same plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from arcus.runtime.domain.envmap import EnvMap, Waypoint
from arcus.runtime.domain.power import PolynomialModel
from arcus.runtime.errors import InputError
from arcus.runtime.messages import FrontEntry, LearningState, PlanStep, Problem, Rescue
from arcus.runtime.model.knowledge import Knowledge, apply
from arcus.runtime.model.progress import progress
from arcus.runtime.planning.instructions import Instruction
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.plan import Plan, plan_instructions
from arcus.runtime.planning.problem import (
    MWH_PER_JOULE,
    FrontConfig,
    OperationsView,
    PlanningProblem,
    PowerView,
    build_problem,
    turn_time,
)
from arcus.runtime.planning.reactive import plan_reactive
from arcus.runtime.planning.steps import plan_steps
from arcus.runtime.settings import PlannerSettings

__all__ = ["Replan", "Replanner", "front_entries", "relearn"]

_AT_WAYPOINT_M = 0.3  # closer than this, the robot is at the waypoint: no lead-in move
_RESCUE_TOL_MWH = 1.0  # a rescue's least dip below the floor is found to within this


def _lowest(plan: Plan, charge: float) -> float:
    """The lowest charge ``plan`` expects before it first charges (from ``charge``)."""
    lowest = charge
    for step in plan.steps:
        if step.kind == "charge":
            break
        lowest = min(lowest, step.charge_after)
    return lowest


@dataclass(frozen=True)
class Replan:
    """The planner's answer: ``status`` ok, bounded (best so far or reactive) or infeasible (``reason``)."""

    status: str
    reason: str = ""
    instructions: tuple[Instruction, ...] = ()
    steps: tuple[PlanStep, ...] = ()
    origin: str = ""
    time_s: float | None = None
    energy_mwh: float | None = None
    front: tuple[FrontEntry, ...] = ()  # the re-learned front, after a drift
    expansions: int = 0  # labels the search expanded (the planning cost, for a stated model of planning time)
    rescue: Rescue | None = None  # no plan keeps the floor: this one goes below it to a station


def relearn(learning: LearningState, observed: tuple[tuple[int, float], ...]) -> tuple[FrontEntry, ...]:
    """Re-fit the power model on the offline measurements plus the observed ones; return the new exact front.

    An observation is a measurement of the true model like any other (the latest per configuration replaces an
    offline one of the same configuration). The speed model is kept. Deterministic for the learning's seed.
    """
    from arcus.runtime.learning import learner, pareto_front

    points = dict(zip(learning.configs, learning.power_w, strict=True))
    points.update(dict(observed))
    configs = np.array(sorted(points), dtype=np.int64)
    watts = np.array([points[c] for c in configs.tolist()], dtype=np.float64)
    power = learner(learning.learner).fit(configs, watts, tuple(learning.options), learning.seed)
    front = pareto_front(power, PolynomialModel.from_json(learning.speed_model, "learning.speed_model"))
    return front_entries(front.configs.tolist(), front.power.tolist(), front.speed.tolist())


def front_entries(configs: list[int], power: list[float], speed: list[float]) -> tuple[FrontEntry, ...]:
    """The front as the planner takes it: one configuration per distinct (power, speed), the lowest id.

    Options the models do not use make many configurations tie exactly; they are interchangeable to the planner, and
    keeping one each keeps planning fast.
    """
    seen: dict[tuple[float, float], int] = {}
    for c, p, v in zip(configs, power, speed, strict=True):
        key = (max(0.0, float(p)), float(v))
        if v > 0 and (key not in seen or c < seen[key]):
            seen[key] = int(c)
    return tuple(FrontEntry(config=c, power_w=p, speed=v) for (p, v), c in seen.items())


@dataclass(frozen=True)
class _Start:
    """Where a plan starts: the lead-in there (``lead`` metres to ``wp``) and, once planned, its parts."""

    wp: Waypoint
    lead: float
    heading: float
    origin: str
    charge: float  # left after the lead-in
    lead_s: float
    parts: list[tuple[PlanningProblem, Plan]] = field(default_factory=list)
    lowest: float | None = None  # a rescue's lowest expected charge (None: the plan keeps the floor)


def _keeps_more(a: _Start, b: _Start | str) -> bool:
    """Whether plan ``a`` is the better rescue than ``b``: it keeps the floor, or dips less, or as little sooner."""
    if isinstance(b, str):
        return True
    if a.lowest is None or b.lowest is None:
        return a.lowest is None and b.lowest is not None
    if abs(a.lowest - b.lowest) > _RESCUE_TOL_MWH:
        return a.lowest > b.lowest
    return a.lead_s + sum(p.time_s for _, p in a.parts) < b.lead_s + sum(p.time_s for _, p in b.parts)


@dataclass(frozen=True)
class _Rest:
    """The rest of a mission to plan: the front, where it starts, the targets left, the robot there (charge,
    heading, configuration) and the edges believed blocked."""

    configs: tuple[FrontConfig, ...]
    start: str
    targets: tuple[str, ...]
    charge: float
    heading: float
    config: int
    blocked: tuple[tuple[str, str], ...]


def _starts(model: Knowledge, kind: str) -> tuple[str, str, tuple[str, str] | None]:
    """Where the new plan starts and the waypoint behind it (the lead-in's origin), and, for a rescue, the other
    way to start (back to where the robot came from; None when there is none)."""
    mission = model.mission
    where = progress(model)
    if kind == "new-mission" or where is None:
        return mission.start, mission.start, None
    if kind == "blocked-edge" or (kind == "fleet-blocked-edge" and _on_blocked(model, where.frm, where.to)):
        return where.frm, where.to, None  # back the way it came
    if model.last_instruction is not None and model.last_instruction.status == "succeeded":
        return where.frm, where.frm, None
    return where.to, where.frm, (where.frm, where.to)  # on to where it was going, or back where it came from


def _on_blocked(model: Knowledge, frm: str, to: str) -> bool:
    """Whether the edge the robot drives now is the one last found blocked (another robot found it: turn back)."""
    blocked = model.mission.blocked
    return bool(blocked) and blocked[-1] == (min(frm, to), max(frm, to))


class Replanner:
    """Plans the rest of a mission from the model."""

    def __init__(self, env: EnvMap, settings: PlannerSettings, capacity_mwh: float, charge_rate: float) -> None:
        self._env = env
        self._s = settings
        self._power = PowerView(capacity=capacity_mwh, floor=settings.floor_mwh)
        self._ops = OperationsView(
            omega=settings.omega_rad_s, reconf_time=settings.reconf_time_s, charge_rate=charge_rate
        )

    def _with_reserve(self, ins: Instruction) -> Instruction:
        """Charge stops top up the planned energy times the margin squared (capped at capacity).

        The native plan charges exactly what the rest needs under the learned model; the energy predictor asks for
        ``need x margin`` above the floor, so a stop sized exactly would trigger it on the first shortfall.
        """
        if ins.op != "Charge":
            return ins
        floor = self._s.floor_mwh
        until = floor + (ins.args[0] - floor) * self._s.energy_margin**2
        return Instruction("Charge", (min(self._power.capacity, until),))

    def plan(self, model: Knowledge, problem: Problem) -> Replan:
        """Return the new plan for ``problem`` (on the model with the problem's own operations applied)."""
        for operation in problem.operations:
            model = apply(model, operation, problem.sim_time)
        if problem.kind == "stuck":
            return Replan("infeasible", f"stuck: {problem.detail}")
        relearned: tuple[FrontEntry, ...] = ()
        if problem.kind == "drift" and model.mission.learning is not None:
            relearned = relearn(model.mission.learning, model.mission.observed)
            model = replace(model, mission=replace(model.mission, front=relearned))
        mission = model.mission
        if mission.plans >= self._s.max_replans:
            return Replan("infeasible", f"gave up after {mission.plans} plans")
        if not mission.front:
            return Replan("infeasible", "no learned front to plan over")
        margin = self._s.energy_margin
        power_of = mission.corrected_power()
        configs = tuple(
            FrontConfig(id=i, power_w=margin * power_of[e.config], speed=e.speed, bitmask=e.config)
            for i, e in enumerate(mission.front)
        )
        current = {c.bitmask: c for c in configs}.get(model.robot.config)
        start_cfg = current or min(configs, key=lambda c: (c.power_w / c.speed, c.id))
        lead_cfg = current or start_cfg
        chosen = self._choose(model, problem.kind, configs=configs, config=start_cfg.id, lead_cfg=lead_cfg)
        if isinstance(chosen, str):
            return Replan("infeasible", chosen)
        instructions: list[Instruction] = []
        if chosen.lead > _AT_WAYPOINT_M:
            wp = chosen.wp
            instructions.append(Instruction("MoveAbsH", (wp.x, wp.y, lead_cfg.speed, round(chosen.heading, 4))))
        if current is None:
            instructions.append(Instruction("SetConfig", (float(start_cfg.bitmask),)))
        for part_problem, part_plan in chosen.parts:
            instructions += [self._with_reserve(ins) for ins in plan_instructions(part_problem, part_plan)]
        return self._answer(chosen, instructions, model.robot.config, relearned)

    def _choose(
        self, model: Knowledge, kind: str, *, configs: tuple[FrontConfig, ...], config: int, lead_cfg: FrontConfig
    ) -> _Start | str:
        """The plan from where the problem's kind says to start or, when it keeps no floor, the better rescue of
        that and turning back; or why there is none."""
        start, behind, back = _starts(model, kind)
        chosen = self._plan_from(model, start, behind, configs=configs, config=config, lead_cfg=lead_cfg)
        if back is not None and (isinstance(chosen, str) or (chosen.lowest is not None and chosen.parts)):
            # No plan ahead keeps the floor: turning back may reach a station keeping more charge (or the floor).
            # (Not when the lead-in ahead reaches the last target: the mission ends there.)
            turned = self._plan_from(model, *back, configs=configs, config=config, lead_cfg=lead_cfg)
            if not isinstance(turned, str) and turned.charge >= 0 and _keeps_more(turned, chosen):
                chosen = turned
        return chosen

    def _plan_from(
        self,
        model: Knowledge,
        start: str,
        behind: str,
        *,
        configs: tuple[FrontConfig, ...],
        config: int,
        lead_cfg: FrontConfig,
    ) -> _Start | str:
        """The plan from ``start`` after the lead-in there, or why there is none."""
        mission = model.mission
        targets = mission.targets[mission.next_task :]
        at = self._lead_in(model, start, behind, lead_cfg)
        # A lead-in that takes the charge below the floor is the first part of a rescue.
        dip = at.charge if at.charge < self._power.floor else None
        if not any(t != start for t in targets):  # the lead-in reaches the last target: nothing left to plan
            return replace(at, lowest=dip)
        rest = _Rest(configs, start, targets, max(at.charge, 0.0), at.heading, config, mission.blocked)
        found = self._plan_parts(rest)
        if isinstance(found, str):
            return found
        parts, lowest = found
        if dip is not None:
            lowest = dip if lowest is None else min(lowest, dip)
        return replace(at, parts=parts, lowest=lowest)

    def _answer(
        self, chosen: _Start, instructions: list[Instruction], config: int, relearned: tuple[FrontEntry, ...]
    ) -> Replan:
        """The replan of the chosen plan: its steps (from the robot's ``config``), rescue, status and totals."""
        steps = plan_steps(self._env, instructions, chosen.origin, config)
        rescue = None
        charging = next((i for i, step in enumerate(steps) if step.kind == "charge"), None)
        lowest = chosen.lowest
        if lowest is not None and charging is not None:
            rescue = Rescue(
                station=steps[charging].to,
                charge_step=charging,
                lowest_mwh=max(lowest, 0.0),
                below_floor_mwh=max(self._power.floor - lowest, 0.0),
            )
        plans = [part_plan for _, part_plan in chosen.parts]
        status = "bounded" if any(p.bounded for p in plans) else "ok"
        return Replan(
            status,
            next((p.fallback for p in plans if p.fallback), ""),
            tuple(instructions),
            tuple(steps),
            chosen.origin,
            sum(p.time_s for p in plans),
            sum(p.energy_mwh for p in plans),
            relearned,
            sum(int(p.stats.get("expansions", 0)) for p in plans),
            rescue,
        )

    def _lead_in(self, model: Knowledge, start: str, behind: str, lead_cfg: FrontConfig) -> _Start:
        """The lead-in move from the robot to ``start`` (none when it is there): heading, origin, charge left.

        Costed as a planned Move is: the turn from the robot's yaw onto the lead-in's heading (a turn back is up to
        pi / omega s), then the drive, both at the configuration's power.
        """
        wp = self._env.waypoints[start]
        x, y, yaw = model.robot.x, model.robot.y, model.robot.yaw
        lead = math.hypot(wp.x - x, wp.y - y)
        moving = lead > _AT_WAYPOINT_M
        heading = math.atan2(wp.y - y, wp.x - x) if moving else yaw
        seconds = turn_time(yaw, heading, self._ops.omega) + lead / lead_cfg.speed
        return _Start(
            wp=wp,
            lead=lead,
            heading=heading,
            origin=behind if moving else start,
            charge=model.robot.charge_mwh - lead_cfg.power_w * seconds * MWH_PER_JOULE,
            lead_s=seconds,
        )

    def _plan_parts(self, rest: _Rest) -> tuple[list[tuple[PlanningProblem, Plan]], float | None] | str:
        """Plan the rest of the mission from ``start``: one optimal plan, or the rescue (two parts, and the lowest
        charge the first expects) when no plan keeps the floor; the reason when there is neither."""
        # Obstacles come and go (RoboTest keeps one at a time): when every edge found blocked together leaves no
        # way, plan again believing only the latest.
        blocked = rest.blocked
        attempts = [blocked] + ([blocked[-1:]] if len(blocked) > 1 else [])
        why_not = ""
        for believed in attempts:
            try:
                planning, plan = self._solve(replace(rest, blocked=believed))
            except InputError as exc:
                return exc.message
            if plan.status == "ok":
                return [(planning, plan)], None
            if rest.start in self._env.stations:
                continue  # a plan from a station may charge there first: a rescue could do no more
            rescued = self._rescue(replace(rest, blocked=believed))
            if not isinstance(rescued, str):
                return rescued
            why_not = rescued
        return f"{plan.reason}; {why_not}" if why_not else plan.reason

    def _rescue(self, rest: _Rest) -> tuple[list[tuple[PlanningProblem, Plan]], float] | str:
        """No plan keeps the floor, away from a station: the floor is a margin, not the end of the battery.

        Drive to the station that can be reached losing the least charge below the floor (down to empty at the
        most; to within ``_RESCUE_TOL_MWH``), charge there, and plan the rest from there with the floor; of stations
        that dip equally, the one whose two parts finish soonest. Returns the two parts and the lowest charge the
        first expects, or why there is no rescue.
        """
        env = self._env.without_edges(rest.blocked)
        charge = rest.charge
        per_metre = min(c.power_w / c.speed for c in rest.configs) * MWH_PER_JOULE  # the least energy a metre can take
        near: list[tuple[float, str]] = []  # (metres, station): the shortest way there, nearest first
        for station in env.stations:
            path = env.shortest_path(rest.start, station)
            if path is not None:
                near.append((env.path_length(path), station))
        near.sort()
        found: list[tuple[float, float, int, list[tuple[PlanningProblem, Plan]]]] = []  # (lowest, time, rank, parts)
        cannot_finish = ""
        for rank, (metres, station) in enumerate(near):
            best = max((f[0] for f in found), default=-math.inf)
            if charge - metres * per_metre < best - _RESCUE_TOL_MWH:
                break  # this station and those further cannot dip less than the best found
            reached = self._least_dip(rest, station)
            if reached is None:
                continue
            leg, first, lowest = reached
            last = first.steps[-1]
            used = sum(1 for step in first.steps if step.kind == "reconfigure")
            try:
                after = replace(
                    rest, start=station, charge=last.charge_after, heading=last.heading_after, config=last.config
                )
                then, second = self._solve(after, reconfs=max(self._s.reconfigurations - used, 0))
            except InputError as exc:
                cannot_finish = cannot_finish or f"a rescue charging at {station} cannot finish either: {exc.message}"
                continue
            if second.status != "ok":
                cannot_finish = cannot_finish or f"a rescue charging at {station} cannot finish either: {second.reason}"
                continue
            found.append((lowest, first.time_s + second.time_s, rank, [(leg, first), (then, second)]))
        if found:
            best = max(f[0] for f in found)
            chosen = min((f for f in found if f[0] >= best - _RESCUE_TOL_MWH), key=lambda f: (f[1], f[2]))
            return chosen[3], chosen[0]
        if cannot_finish:
            return cannot_finish
        if not near:
            return "no rescue: no charging station can be reached on the map"
        metres, nearest = near[0]
        return (
            f"no rescue: no charging station can be reached on the {charge:.1f} mWh left, even down to empty "
            f"(the nearest, {nearest}, is {metres:.1f} m away)"
        )

    def _least_dip(self, rest: _Rest, station: str) -> tuple[PlanningProblem, Plan, float] | None:
        """The way to ``station`` that keeps the most charge, with the lowest charge it expects; None when it cannot
        be reached even down to empty.

        The highest floor the planner still reaches the station under, found by bisection to within
        ``_RESCUE_TOL_MWH`` (each plan found lifts the lower end to the lowest charge it expects); of the plans under
        that floor, the fastest.
        """

        to_station = replace(rest, targets=(station,))
        charge = rest.charge

        def reach(floor: float) -> tuple[PlanningProblem, Plan, float] | None:
            power = PowerView(capacity=self._power.capacity, floor=floor)
            try:
                leg, plan = self._solve(to_station, power=power)
            except InputError:
                return None
            if plan.status != "ok" or not plan.steps:
                return None
            return leg, plan, _lowest(plan, charge)

        best = reach(0.0)
        if best is None:
            return None
        high = min(self._power.floor, charge)  # no better than the floor itself (no dip at all)
        probe = high
        while high - best[2] > _RESCUE_TOL_MWH:
            found = reach(probe)
            if found is None:
                high = probe
            else:
                best = found
            probe = (best[2] + high) / 2
        return best

    def _solve(
        self, rest: _Rest, *, reconfs: int | None = None, power: PowerView | None = None
    ) -> tuple[PlanningProblem, Plan]:
        """Build the problem (the planner's own reconfiguration budget and power view unless given) and plan it
        natively, the reactive plan as the fallback. Raises InputError when there is no such problem."""
        planning = build_problem(
            self._env, rest.configs, rest.start, rest.targets, rest.charge, heading=rest.heading, config=rest.config,
            reconfs=self._s.reconfigurations if reconfs is None else reconfs, blocked=rest.blocked,
            operations=self._ops, power=self._power if power is None else power,
        )  # fmt: skip
        return planning, plan_native(planning, max_expansions=self._s.max_expansions, fallback=plan_reactive)
