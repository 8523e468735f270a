"""The native planner: exact, time-optimal plans by A* label setting over (place, configuration, charge).

A label is a partial plan's end: waypoint, heading, configuration, next target, reconfigurations left, elapsed
time ``t``, charge ``q`` and *charging slack* ``s``. Charging is decided lazily: a label remembers how much
more it could have charged at the last station it passed (``s``, up to capacity), and when an action would
take the charge below the floor, exactly the missing energy is charged there, retroactively, at ``1 /
charge_rate`` s per mWh. Because every station charges at the same rate and drain does not depend on the
charge, charging only what is needed, as late as possible, loses nothing, so the search is exact on the
continuous charge (and on the quantum's grid when the problem has one).

Label A dominates label B at the same (waypoint, heading, configuration, next target) when A has at least as
many reconfigurations left, ``t_A <= t_B``, ``t_A - q_A/r <= t_B - q_B/r`` and ``q_A + s_A >= q_B + s_B``: for
every way B can continue, A can do the same at no later time. Labels are expanded in order of ``t + h`` with
an admissible ``h`` (:mod:`arcus.runtime.planning.bounds`): a Lagrangian bound that prices energy beyond the free
charge at up to ``1 / charge_rate`` s per mWh, over walks that do or do not reach a station (so detours to
charge are seen), in the label's configuration or, after one reconfiguration, move by move in the best one.
The first finished label taken is optimal.

Before the search, :func:`~arcus.runtime.planning.greedy.plan_greedy` builds a quick valid plan; its time prunes
the search (branch and bound) and it is the answer when the search finds nothing faster (then proven optimal) or is
cut short.

Reconfiguration successors are generated lazily, in order of their bound, so a front of 1,000 configurations
costs one sort per expanded label rather than 1,000 heap entries.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from arcus.runtime.planning.bounds import Bounds
from arcus.runtime.planning.greedy import plan_greedy, top_up
from arcus.runtime.planning.plan import Action, Charge, Move, Plan, Reconfigure, elapsed_s, evaluate, infeasible
from arcus.runtime.planning.problem import PlanningProblem
from arcus.runtime.planning.tables import Tables, compile_problem
from arcus.runtime.ports import Clock

__all__ = ["plan_native", "unreachable_reason"]

_EPS = 1e-9


class _Label:
    __slots__ = (
        "cfg",
        "charge_point",
        "draw",
        "h",
        "k",
        "move",
        "node",
        "parent",
        "q",
        "reconf",
        "rough",
        "s",
        "t",
        "tidx",
    )

    def __init__(  # noqa: PLR0917  (a slotted record built in the hot loop; positional for speed)
        self,
        t: float,
        q: float,
        s: float,
        node: int,
        h: int,
        cfg: int,
        k: int,
        tidx: int,
        parent: _Label | None,
        move: int,
        reconf: bool,
        draw: float,
        charge_point: bool,
    ) -> None:
        self.t, self.q, self.s = t, q, s
        self.node, self.h, self.cfg, self.k, self.tidx = node, h, cfg, k, tidx
        self.parent, self.move, self.reconf = parent, move, reconf
        self.draw, self.charge_point = draw, charge_point
        self.rough = False  # pushed with a rougher bound than Bounds.bound (tightened when it comes up)


def unreachable_reason(problem: PlanningProblem, tables: Tables) -> str:
    """Return why the targets cannot be visited in order on the usable map, or "" when they can."""
    here = tables.start
    for target in tables.targets:
        if math.isinf(tables.dist[here][target]):
            return (
                f"target {tables.nodes[target]} cannot be reached from {tables.nodes[here]}: "
                "no path on the map (blocked edges removed)"
            )
        here = target
    return ""


def plan_native(
    problem: PlanningProblem,
    *,
    max_expansions: int | None = None,
    time_limit_s: float | None = None,
    fallback: Callable[[PlanningProblem], Plan] | None = None,
    clock: Clock | None = None,
) -> Plan:
    """Return the time-optimal plan, or ``infeasible`` with the reason.

    Args:
        problem: the aggregated problem.
        max_expansions: bound on expanded labels (deterministic; use it where replay matters).
        time_limit_s: bound on wall-clock planning time (for interactive use; needs ``clock``).
        fallback: planner used when a bound is hit before any plan is found (the reactive planner by default).
        clock: measures ``planning_time_s`` and the time limit; without one, planning time is not measured (0).

    When a bound is hit the answer is flagged ``bounded``: the best plan found so far
    (``fallback="best_so_far"``, not proven optimal) or the fallback's (``fallback="reactive"``).
    """
    if time_limit_s is not None and clock is None:
        raise ValueError("a time limit needs a clock to measure it")
    started = 0.0 if clock is None else clock.monotonic_s()
    deadline = None if clock is None or time_limit_s is None else started + time_limit_s
    tables = compile_problem(problem)
    stats: dict[str, float] = {"expansions": 0, "labels": 0}

    def finish(plan: Plan) -> Plan:
        return replace(plan, planning_time_s=elapsed_s(clock, started), stats=stats)

    reason = unreachable_reason(problem, tables)
    if reason:
        return finish(infeasible(reason, "native"))
    root = _root(problem, tables)
    if isinstance(root, str):
        return finish(infeasible(root, "native"))
    greedy = plan_greedy(problem)
    search = _Search(problem, tables, stats, best_t=greedy.time_s if greedy is not None else math.inf)
    if root.tidx == len(tables.targets):
        return finish(_reconstruct(problem, root, "native", optimal=True))
    goal = search.run(root, max_expansions, _deadline_check(clock, deadline))
    if goal is not None:
        return finish(_reconstruct(problem, goal, "native", optimal=True))
    if search.hit_bound:
        return finish(_bounded(problem, search.incumbent, greedy, fallback, stats))
    if greedy is not None:  # the search proved nothing beats the greedy plan
        return finish(replace(greedy, optimal=True))
    return finish(
        infeasible(
            f"no plan keeps the charge at or above the floor {problem.floor:.1f} mWh (start charge "
            f"{problem.charge:.1f} mWh, {len(problem.map.stations)} charging station(s), "
            f"at most {problem.reconfs} reconfiguration(s))",
            "native",
        )
    )


def _deadline_check(clock: Clock | None, deadline: float | None) -> Callable[[], bool] | None:
    """A check that the wall-clock time limit has passed (None: there is none)."""
    if clock is None or deadline is None:
        return None
    return lambda: clock.monotonic_s() > deadline


def _root(problem: PlanningProblem, tables: Tables) -> _Label | str:
    """The label the search starts from (charged up to the floor first at a station), or why there is none."""
    floor, cap, r = problem.floor, problem.capacity, problem.charge_rate
    q0, s0, t0, draw0 = problem.charge, 0.0, 0.0, 0.0
    at_station = tables.station[tables.start]
    if at_station:
        s0 = cap - q0
    if q0 < floor - _EPS:
        if not at_station:
            return (
                f"the start charge {q0:.1f} mWh is below the floor {floor:.1f} mWh and "
                f"{problem.start} is not a charging station"
            )
        draw0 = floor - q0
        q0, s0, t0 = floor, s0 - draw0, draw0 / r
    return _Label(
        t0, q0, s0, tables.start, tables.start_heading, problem.config, problem.reconfs,
        tables.advance(0, tables.start), None, -1, False, draw0, at_station,
    )  # fmt: skip


def _bounded(
    problem: PlanningProblem,
    incumbent: _Label | None,
    greedy: Plan | None,
    fallback: Callable[[PlanningProblem], Plan] | None,
    stats: dict[str, float],
) -> Plan:
    """The answer when a bound cut the search short: the best plan so far, else the fallback planner's."""
    stats["bounded"] = 1
    if incumbent is not None:
        plan = _reconstruct(problem, incumbent, "native", optimal=False)
        return replace(plan, bounded=True, fallback="best_so_far")
    if greedy is not None:
        return replace(greedy, bounded=True, fallback="best_so_far")
    if fallback is None:
        from arcus.runtime.planning.reactive import plan_reactive

        fallback = plan_reactive
    plan = fallback(problem)
    if plan.status != "ok":
        plan = replace(
            plan,
            reason=f"planning bound hit before a plan was found; the reactive fallback: {plan.reason}",
        )
    return replace(plan, backend="native", bounded=True, fallback="reactive", optimal=False)


#: A heap entry: (f, -t, seq, a label to expand, or a parent's pending reconfigurations (parent, order, f values)).
_Entry = tuple[float, float, int, "_Label | None", "tuple[_Label, list[int], list[float]] | None"]


class _Search:
    """The A* label-setting search: the heap, the settled labels per state, and the best complete plan so far."""

    def __init__(self, problem: PlanningProblem, tables: Tables, stats: dict[str, float], *, best_t: float) -> None:
        self.problem = problem
        self.tables = tables
        self.stats = stats
        self.bounds = Bounds(problem, tables)
        self.index = self.bounds.index
        self.speed = [c.speed for c in problem.configs]
        self.drain = [c.drain for c in problem.configs]
        self.drain_np = np.array(self.drain)
        self.n_targets = len(tables.targets)
        self.settled: dict[tuple[int, int, int, int], list[tuple[float, float, float, int]]] = {}
        self.heap: list[_Entry] = []
        self.seq = 0
        self.incumbent: _Label | None = None
        self.best_t = best_t  # the best complete plan's time so far (the greedy plan's to begin with)
        self.hit_bound = False

    def dominated(self, lab: _Label) -> bool:
        entries = self.settled.get((lab.node, lab.h, lab.cfg, lab.tidx))
        if not entries:
            return False
        r = self.problem.charge_rate
        t, q, s, k = lab.t, lab.q, lab.s, lab.k
        pot = t - q / r
        total = q + s
        for t2, q2, s2, k2 in entries:
            if k2 >= k and t2 <= t + _EPS and t2 - q2 / r <= pot + _EPS and q2 + s2 >= total - _EPS:
                return True
        return False

    def push(self, lab: _Label, f: float) -> None:
        if f >= self.best_t - _EPS:
            return
        if self.dominated(lab):
            return
        if lab.tidx == self.n_targets:
            self.incumbent, self.best_t = lab, lab.t
        self.seq += 1
        self.stats["labels"] += 1
        heapq.heappush(self.heap, (f, -lab.t, self.seq, lab, None))

    def bound(self, lab: _Label) -> float:
        """The label's f: its time plus the admissible bound on the rest."""
        floor = self.problem.floor
        return lab.t + self.bounds.bound(self.index[(lab.node, lab.h, lab.tidx)], lab.cfg, lab.k, lab.q - floor, lab.s)

    def run(self, root: _Label, max_expansions: int | None, past_deadline: Callable[[], bool] | None) -> _Label | None:
        """Search from ``root``; return the first finished label taken (optimal), or None (see :attr:`hit_bound`)."""
        self.push(root, self.bound(root))
        heap = self.heap
        expansions = 0
        while heap:
            f, _, _, lab, gen = heapq.heappop(heap)
            if gen is not None:
                self._next_reconfiguration(gen)
                continue
            assert lab is not None
            if lab.rough:
                lab.rough = False
                tight = self.bound(lab)
                if tight > f + _EPS:
                    if tight < self.best_t - _EPS:
                        self.seq += 1
                        heapq.heappush(heap, (tight, -lab.t, self.seq, lab, None))
                    continue
            if lab.tidx == self.n_targets:
                return lab
            if self.dominated(lab):
                continue
            expansions += 1
            self.stats["expansions"] = expansions
            if (max_expansions is not None and expansions > max_expansions) or (
                past_deadline is not None and expansions % 256 == 0 and past_deadline()
            ):
                self.hit_bound = True
                return None
            self.settled.setdefault((lab.node, lab.h, lab.cfg, lab.tidx), []).append((lab.t, lab.q, lab.s, lab.k))
            self._expand_moves(lab)
            if lab.k > 0 and not lab.reconf and len(self.problem.configs) > 1:
                self._expand_reconfigurations(lab)
        return None

    def _expand_moves(self, lab: _Label) -> None:
        """Push a label per edge out of the label's waypoint (charging lazily what the move needs)."""
        problem, tables = self.problem, self.tables
        floor, cap, r, quantum, energy = (
            problem.floor,
            problem.capacity,
            problem.charge_rate,
            problem.quantum,
            problem.energy,
        )
        station, targets, n_targets, index, bounds = (
            tables.station,
            tables.targets,
            self.n_targets,
            self.index,
            self.bounds,
        )
        t, q, s, cfg, k, tidx, h = lab.t, lab.q, lab.s, lab.cfg, lab.k, lab.tidx, lab.h
        v, p = self.speed[cfg], self.drain[cfg]
        turns = tables.turn[h]
        for to, length, g in tables.out[lab.node]:
            dt = turns[g] + length / v
            e = p * dt
            if quantum > 0:
                e = energy(e)
            q1 = q - e
            draw = 0.0
            if q1 < floor - _EPS:
                draw = floor - q1
                if draw > s + _EPS:
                    continue
                q1 = floor
            t1 = t + dt + draw / r
            s1 = cap - q1 if station[to] else s - draw
            tidx1 = tidx
            while tidx1 < n_targets and targets[tidx1] == to:
                tidx1 += 1
            child = _Label(t1, q1, s1, to, g, cfg, k, tidx1, lab, to, False, draw, station[to])
            self.push(child, t1 + bounds.bound(index[(to, g, tidx1)], cfg, k, q1 - floor, s1))

    def _expand_reconfigurations(self, lab: _Label) -> None:
        """Queue the label's reconfigurations, generated lazily in order of their bound (one heap entry for all)."""
        problem = self.problem
        floor, cap, r, t_r, quantum = (
            problem.floor,
            problem.capacity,
            problem.charge_rate,
            problem.reconf_time,
            problem.quantum,
        )
        t, q, s, cfg, k, h = lab.t, lab.q, lab.s, lab.cfg, lab.k, lab.h
        n_configs = len(problem.configs)
        es = self.drain_np * t_r
        if quantum > 0:
            es = np.ceil(es / quantum - 1e-9) * quantum
        q1s = q - es
        draws = np.maximum(floor - q1s, 0.0)
        ok = draws <= s + _EPS
        ok[cfg] = False
        q1s = np.maximum(q1s, floor)
        s1s = np.full(n_configs, cap) - q1s if self.tables.station[lab.node] else s - draws
        t1s = t + t_r + draws / r
        fs = t1s + self.bounds.bound_all(self.index[(lab.node, h, lab.tidx)], k - 1, q1s - floor, s1s)
        fs = np.where(ok, fs, np.inf)
        fs = np.where(fs < self.best_t - _EPS, fs, np.inf)
        finite = np.flatnonzero(np.isfinite(fs))
        if finite.size:
            order = finite[np.argsort(-fs[finite], kind="stable")].tolist()
            fvals = fs.tolist()
            self.seq += 1
            heapq.heappush(self.heap, (fvals[order[-1]], -t, self.seq, None, (lab, order, fvals)))

    def _next_reconfiguration(self, gen: tuple[_Label, list[int], list[float]]) -> None:
        """Take the best pending reconfiguration of a parent: push its label, and the parent's next one back."""
        problem = self.problem
        floor, cap, r, t_r = problem.floor, problem.capacity, problem.charge_rate, problem.reconf_time
        station = self.tables.station
        parent, order, fvals = gen
        cfg = j = order.pop()
        e = problem.energy(self.drain[cfg] * t_r)
        q1 = parent.q - e
        draw = 0.0
        if q1 < floor - _EPS:
            draw = floor - q1
            q1 = floor
        s1 = cap - q1 if station[parent.node] else parent.s - draw
        child = _Label(
            parent.t + t_r + draw / r, q1, s1, parent.node, parent.h, cfg, parent.k - 1, parent.tidx,
            parent, -1, True, draw, station[parent.node],
        )  # fmt: skip
        child.rough = problem.quantum > 0
        if order:
            self.seq += 1
            heapq.heappush(self.heap, (fvals[order[-1]], -parent.t, self.seq, None, gen))
        self.push(child, fvals[j])


def _reconstruct(problem: PlanningProblem, goal: _Label, backend: str, *, optimal: bool) -> Plan:
    """Turn a finished label's chain into actions (with its lazy charges made explicit) and evaluate them."""
    chain: list[_Label] = []
    lab: _Label | None = goal
    while lab is not None:
        chain.append(lab)
        lab = lab.parent
    chain.reverse()
    nodes = compile_problem(problem).nodes if len(chain) > 1 else ()
    # Charge attributed to each charge point: the draws made while it was the last station passed.
    extra: dict[int, float] = {}
    current = 0 if chain[0].charge_point else -1
    if chain[0].draw > 0:
        extra[0] = chain[0].draw
    for i in range(1, len(chain)):
        if chain[i].draw > 0:
            extra[current] = extra.get(current, 0.0) + chain[i].draw
        if chain[i].charge_point:
            current = i
    actions: list[Action] = []
    if extra.get(0, 0.0) > 0:
        actions.append(Charge(top_up(problem, problem.charge + extra[0])))
    for i in range(1, len(chain)):
        lab_i = chain[i]
        if lab_i.reconf:
            actions.append(Reconfigure(lab_i.cfg))
        else:
            assert lab_i.parent is not None
            actions.append(Move(nodes[lab_i.parent.node], nodes[lab_i.move]))
        if extra.get(i, 0.0) > 0:
            actions.append(Charge(top_up(problem, lab_i.q + extra[i])))
    plan = evaluate(problem, actions, backend)
    plan = replace(plan, optimal=optimal and plan.status == "ok")
    if plan.status == "ok" and abs(plan.time_s - goal.t) > 1e-6 * max(1.0, goal.t):
        plan.stats["search_time_s"] = goal.t  # would be a bug: the replay and the search disagree
    return plan
