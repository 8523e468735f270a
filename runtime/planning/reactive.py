"""The reactive planner: what CP1's baselines did, and the native planner's fallback.

Stay in the current configuration and follow the shortest path to each target in turn; after each task, when
the charge is below 10 % of capacity, go to the nearest charging station (fewest hops; ties by distance, then
name), charge fully, and continue. It does not look ahead, so it may run the battery below the floor: the plan
then comes back ``infeasible`` saying where, and still carries its actions (baselines run them anyway).
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import replace

from arcus.runtime.domain.envmap import EnvMap
from arcus.runtime.planning.plan import Action, Charge, Move, Plan, elapsed_s, evaluate, infeasible
from arcus.runtime.planning.problem import PlanningProblem
from arcus.runtime.ports import Clock

__all__ = ["LOW_BATTERY_FRACTION", "nearest_station", "plan_reactive"]

#: After a task, below this fraction of capacity the reactive robot goes to charge.
LOW_BATTERY_FRACTION = 0.10


def nearest_station(env: EnvMap, here: str) -> list[str] | None:
    """Return the fewest-hop path from ``here`` to a charging station (ties: shorter, then name), or None."""
    if not env.stations:
        return None
    parents: dict[str, str | None] = {here: None}
    frontier = deque([here])
    while frontier:
        node = frontier.popleft()
        for nxt in env.neighbours(node):
            if nxt not in parents:
                parents[nxt] = node
                frontier.append(nxt)
    hops: dict[str, list[str]] = {}
    for station in env.stations:
        if station not in parents:
            continue
        path = [station]
        while parents[path[-1]] is not None:
            parent = parents[path[-1]]
            assert parent is not None
            path.append(parent)
        hops[station] = path[::-1]
    if not hops:
        return None
    return min(hops.values(), key=lambda p: (len(p), env.path_length(p), p[-1]))


def plan_reactive(problem: PlanningProblem, clock: Clock | None = None) -> Plan:
    """Return the reactive plan, evaluated on the problem's cost model (``infeasible`` below the floor).

    ``clock`` measures ``planning_time_s``; without one it is not measured (0).
    """
    started = 0.0 if clock is None else clock.monotonic_s()
    env = problem.map
    config = problem.configs[problem.config]
    here, heading, charge = problem.start, problem.heading, problem.charge
    actions: list[Action] = []

    def drive(path: list[str]) -> None:
        nonlocal here, heading, charge
        for a, b in itertools.pairwise(path):
            to = env.heading(a, b)
            seconds = problem.turn_time(heading, to) + env.length(a, b) / config.speed
            charge -= problem.energy(config.drain * seconds)
            actions.append(Move(a, b))
            here, heading = b, to

    for k, target in enumerate(problem.targets):
        path = env.shortest_path(here, target)
        if path is None:
            return infeasible(f"target {target} cannot be reached from {here}: no path on the map", "reactive")
        drive(path)
        last = k == len(problem.targets) - 1
        if not last and charge < LOW_BATTERY_FRACTION * problem.capacity:
            to_station = nearest_station(env, here)
            if to_station is not None:
                drive(to_station)
                actions.append(Charge(problem.capacity))
                charge = problem.capacity
    plan = evaluate(problem, actions, "reactive")
    if plan.status != "ok":
        plan = replace(plan, actions=tuple(actions))
    return replace(plan, planning_time_s=elapsed_s(clock, started))
