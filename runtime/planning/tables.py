"""The planning problem compiled to index tables: what the native planner searches and PRISM emits.

Waypoints, headings and configurations become integers. A heading is the direction of an edge (or the robot's
start heading); the robot's heading at a waypoint is the direction of the edge it arrived on.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from arcus.runtime.planning.problem import PlanningProblem

__all__ = ["Tables", "compile_problem"]


@dataclass(frozen=True)
class Tables:
    """Index tables of one problem.

    Attributes:
        nodes: waypoint ids, sorted; a waypoint's index is its position here.
        out: per node, the usable edges leaving it as (to, length m, heading index), sorted by ``to``.
        headings: heading values (rad); ``start_heading`` indexes the robot's.
        arrive: per node, the heading indices the robot can have there (incoming edges, and the start heading
            at the start).
        turn: ``turn[h][g]``, seconds to turn from heading h to heading g.
        station: per node, whether it is a charging station.
        targets: target node indices in order.
        dist: all-pairs shortest distances (m), ``inf`` where unreachable.
        remaining: ``remaining[n][i]``, the shortest distance from node n through targets i, i+1, ... (m).
        turning: ``turning[(n, h, i)]``, the least turning time (s) any walk needs to visit targets i, i+1, ...
            from node n facing heading h (a lower bound used by the native planner).
    """

    nodes: tuple[str, ...]
    out: tuple[tuple[tuple[int, float, int], ...], ...]
    headings: tuple[float, ...]
    start_heading: int
    arrive: tuple[tuple[int, ...], ...]
    turn: tuple[tuple[float, ...], ...]
    station: tuple[bool, ...]
    start: int
    targets: tuple[int, ...]
    dist: tuple[tuple[float, ...], ...]
    remaining: tuple[tuple[float, ...], ...]
    turning: dict[tuple[int, int, int], float]

    def advance(self, index: int, node: int) -> int:
        """Return the next target index after arriving at ``node`` with ``index`` targets done."""
        while index < len(self.targets) and self.targets[index] == node:
            index += 1
        return index


def _heading_index(headings: list[float], value: float) -> int:
    for k, h in enumerate(headings):
        if abs(h - value) < 1e-12:
            return k
    headings.append(value)
    return len(headings) - 1


def compile_problem(problem: PlanningProblem) -> Tables:
    """Return the index tables of ``problem``."""
    env = problem.map
    nodes = tuple(sorted(env.waypoints))
    index = {n: k for k, n in enumerate(nodes)}
    headings: list[float] = []
    out: list[list[tuple[int, float, int]]] = [[] for _ in nodes]
    arrive: list[set[int]] = [set() for _ in nodes]
    for a in nodes:
        for b in env.neighbours(a):
            h = _heading_index(headings, env.heading(a, b))
            out[index[a]].append((index[b], env.length(a, b), h))
            arrive[index[b]].add(h)
    start = index[problem.start]
    start_heading = _heading_index(headings, problem.heading)
    arrive[start].add(start_heading)
    turn = tuple(tuple(problem.turn_time(h, g) for g in headings) for h in headings)
    n = len(nodes)
    dist = [[math.inf] * n for _ in range(n)]
    for src in range(n):
        row = dist[src]
        row[src] = 0.0
        queue = [(0.0, src)]
        while queue:
            d, u = heapq.heappop(queue)
            if d > row[u]:
                continue
            for v, length, _ in out[u]:
                if d + length < row[v]:
                    row[v] = d + length
                    heapq.heappush(queue, (d + length, v))
    targets = tuple(index[t] for t in problem.targets)
    suffix = [0.0] * (len(targets) + 1)
    for i in range(len(targets) - 2, -1, -1):
        suffix[i] = dist[targets[i]][targets[i + 1]] + suffix[i + 1]
    remaining = tuple(tuple([dist[u][targets[i]] + suffix[i] for i in range(len(targets))] + [0.0]) for u in range(n))
    stations = problem.is_station
    turning = _least_turning(out, arrive, turn, targets)
    return Tables(
        nodes=nodes,
        out=tuple(tuple(o) for o in out),
        headings=tuple(headings),
        start_heading=start_heading,
        arrive=tuple(tuple(sorted(a)) for a in arrive),
        turn=turn,
        station=tuple(n_ in stations for n_ in nodes),
        start=start,
        targets=targets,
        dist=tuple(tuple(r) for r in dist),
        remaining=remaining,
        turning=turning,
    )


def _advance(targets: tuple[int, ...], index: int, node: int) -> int:
    while index < len(targets) and targets[index] == node:
        index += 1
    return index


def _least_turning(
    out: list[list[tuple[int, float, int]]],
    arrive: list[set[int]],
    turn: tuple[tuple[float, ...], ...],
    targets: tuple[int, ...],
) -> dict[tuple[int, int, int], float]:
    """Backward Dijkstra over (node, heading, next target) with turning time as the only cost."""
    n_targets = len(targets)
    states = [(n, h, i) for n in range(len(out)) for h in arrive[n] for i in range(n_targets + 1)]
    back: dict[tuple[int, int, int], list[tuple[tuple[int, int, int], float]]] = {s: [] for s in states}
    for a, h, i in states:
        if i == n_targets:
            continue
        for b, _, g in out[a]:
            back[(b, g, _advance(targets, i, b))].append(((a, h, i), turn[h][g]))
    best = {s: (0.0 if s[2] == n_targets else math.inf) for s in states}
    queue = [(0.0, s) for s in states if s[2] == n_targets]
    heapq.heapify(queue)
    while queue:
        d, s = heapq.heappop(queue)
        if d > best[s]:
            continue
        for prev, cost in back[s]:
            if d + cost < best[prev]:
                best[prev] = d + cost
                heapq.heappush(queue, (d + cost, prev))
    return best
