"""The native planner's quick incumbent: a valid plan along shortest paths, charging lazily what it needs.

:func:`plan_greedy` tries a few single-configuration plans (the start configuration, and one reconfiguration at the
start to the fastest, the most frugal per metre, or the fastest once energy is priced at the charging rate), each
following the shortest path to every target and charging exactly what is missing at the last station passed.
:mod:`arcus.runtime.planning.native` starts its search with the best one's time as its bound. :func:`top_up` snaps a
charge level to the problem's quantum grid; the native planner's plans use it too. Pure.
"""

from __future__ import annotations

import itertools

from arcus.runtime.planning.plan import Action, Charge, Move, Plan, Reconfigure, evaluate
from arcus.runtime.planning.problem import PlanningProblem

__all__ = ["plan_greedy", "top_up"]

_EPS = 1e-9  # the native planner's tolerance on charge and time


def plan_greedy(problem: PlanningProblem) -> Plan | None:
    """Return a quick valid plan, or None: the best of a few single-configuration plans along shortest paths.

    Candidates: the start configuration throughout and, with K >= 1, one reconfiguration at the start to the
    fastest configuration, to the one with the least energy per metre, or to the one with the least time per
    metre once energy is priced at the charging rate. Each follows the shortest path to every target and
    charges lazily (exactly what is missing, at the last station passed, as the native planner does); one that
    would cross the floor with no slack to draw from is dropped. The native planner starts from the best as its
    incumbent, so a bounded search returns at least this.
    """
    configs = problem.configs
    r = problem.charge_rate
    candidates = [problem.config]
    if problem.reconfs > 0 and len(configs) > 1:
        scores = [
            [1.0 / c.speed for c in configs],
            [c.drain / c.speed for c in configs],
            [(1.0 + c.drain / r) / c.speed for c in configs],
        ]
        for score in scores:
            best = min(range(len(configs)), key=lambda c: (score[c], c))
            if best not in candidates:
                candidates.append(best)
    route: list[Action] = []
    here = problem.start
    for target in problem.targets:
        path = problem.map.shortest_path(here, target)
        if path is None:
            return None
        route += [Move(a, b) for a, b in itertools.pairwise(path)]
        here = target
    found: Plan | None = None
    for cfg in candidates:
        head: list[Action] = [] if cfg == problem.config else [Reconfigure(cfg)]
        actions = _lazy_charges(problem, [*head, *route])
        if actions is None:
            continue
        plan = evaluate(problem, actions, "native")
        if plan.status == "ok" and (found is None or plan.time_s < found.time_s - _EPS):
            found = plan
    return found


def _lazy_charges(problem: PlanningProblem, actions: list[Action]) -> list[Action] | None:
    """Insert the charges ``actions`` need (lazily, at the last station passed), or None when none suffice."""
    env, configs, stations = problem.map, problem.configs, problem.is_station
    floor, cap = problem.floor, problem.capacity
    q, here, heading, cfg = problem.charge, problem.start, problem.heading, problem.config
    slack = cap - q if here in stations else 0.0
    last: int | None = -1 if here in stations else None  # index of the action after which to charge
    level: dict[int, float] = {-1: q}  # charge on arrival at each charge point
    extra: dict[int, float] = {}
    if q < floor - _EPS:
        if last is None:
            return None
        extra[-1] = floor - q
        slack -= floor - q
        q = floor
    for i, action in enumerate(actions):
        if isinstance(action, Reconfigure):
            cfg = action.config
            e = problem.energy(configs[cfg].drain * problem.reconf_time)
        elif isinstance(action, Move):
            to_heading = env.heading(action.frm, action.to)
            seconds = problem.turn_time(heading, to_heading) + env.length(action.frm, action.to) / configs[cfg].speed
            e = problem.energy(configs[cfg].drain * seconds)
            here, heading = action.to, to_heading
        else:
            return None
        q -= e
        if q < floor - _EPS:
            draw = floor - q
            if last is None or draw > slack + _EPS:
                return None
            extra[last] = extra.get(last, 0.0) + draw
            slack -= draw
            q = floor
        if isinstance(action, Move) and here in stations:
            last, level[i], slack = i, q, cap - q
    out: list[Action] = []
    if extra.get(-1, 0.0) > 0:
        out.append(Charge(top_up(problem, level[-1] + extra[-1])))
    for i, action in enumerate(actions):
        out.append(action)
        if extra.get(i, 0.0) > 0:
            out.append(Charge(top_up(problem, level[i] + extra[i])))
    return out


def top_up(problem: PlanningProblem, level: float) -> float:
    """Snap a charge level to the quantum grid (it is on it up to rounding) and never above capacity."""
    if problem.quantum > 0:
        level = round(level / problem.quantum) * problem.quantum
    return min(level, problem.capacity)
