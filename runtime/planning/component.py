"""The planner component: on each problem, plans the rest of the mission and returns the plan with its reason.

Problems are handled one at a time, in the loop's order, each on the model at the version it was seen at (the
component keeps recent versions). A problem about a plan that is no longer running, or about one already
replanned, is merged into the answer already given (dropped, and logged). Re-learning (a drift) is slow pure work:
it is offloaded (a worker thread live, inline in replay), and the loop waits for it in lockstep.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable, Iterator, MutableSet

import structlog

from arcus.runtime.loop.flow import Flow, Offload
from arcus.runtime.messages import PlanMessage, Problem
from arcus.runtime.model.knowledge import Knowledge
from arcus.runtime.model.progress import progress
from arcus.runtime.planning.instructions import format_graph
from arcus.runtime.planning.replanner import Replanner
from arcus.runtime.ports import Clock

__all__ = ["COMPONENT", "PlannerComponent", "decide"]

COMPONENT = "planner"
_HISTORY = 2000  # model versions kept, to plan on the one a problem was seen at
_ANSWERED = 256  # replaced plans remembered, so late problems about them are merged (a daemon runs many missions)
log = structlog.get_logger(component=COMPONENT)


class RecentIds(MutableSet[str]):
    """A set that keeps only the ``limit`` ids added last (the oldest forgotten first)."""

    def __init__(self, limit: int) -> None:
        self._limit = limit
        self._ids: dict[str, None] = {}  # insertion-ordered

    def __contains__(self, item: object) -> bool:
        return item in self._ids

    def __iter__(self) -> Iterator[str]:
        return iter(self._ids)

    def __len__(self) -> int:
        return len(self._ids)

    def add(self, value: str) -> None:
        self._ids.pop(value, None)
        self._ids[value] = None
        while len(self._ids) > self._limit:
            del self._ids[next(iter(self._ids))]

    def discard(self, value: str) -> None:
        self._ids.pop(value, None)


class PlannerComponent:
    """``analysis/problems`` -> ``plan/plans``."""

    name = COMPONENT

    def __init__(self, replanner: Replanner, clock: Clock) -> None:
        self._replanner = replanner
        self._clock = clock  # measures planning time (``planning_wall_s``), which nothing decides on
        self._model = Knowledge()
        self._history: deque[Knowledge] = deque(maxlen=_HISTORY)
        self._answered = RecentIds(_ANSWERED)
        self._ids = itertools.count(1)

    def track(self, model: Knowledge) -> None:
        """Keep the model after a change."""
        self._model = model
        self._history.append(model)

    def at(self, version: int) -> Knowledge:
        """The model as it was at ``version`` (the latest before it if that one is gone)."""
        for model in reversed(self._history):
            if model.version <= version:
                return model
        return self._model

    def on_problem(self, problem: Problem) -> Flow[PlanMessage | None]:
        """Plan for ``problem``; return the plan to publish, or None when the problem is merged."""
        started = self._clock.monotonic_s()
        model = self.at(problem.version)

        def work() -> PlanMessage | None:
            return decide(self._replanner, model, problem, self._answered, next_id=self._next_id)

        answer = (yield Offload(work)) if problem.kind == "drift" else work()
        if answer is None:
            log.info("problem_merged", kind=problem.kind, graph=problem.graph_id)
            return None
        planning = self._clock.monotonic_s() - started
        log.info(
            "plan_made",
            graph=answer.graph_id,
            status=answer.status,
            trigger=problem.kind,
            planning_s=round(planning, 4),
            rescue_below_floor_mwh=None if answer.rescue is None else round(answer.rescue.below_floor_mwh, 1),
        )
        return answer.model_copy(update={"planning_wall_s": planning})

    def _next_id(self) -> str:
        return f"p{next(self._ids)}"


def decide(
    replanner: Replanner, model: Knowledge, problem: Problem, answered: MutableSet[str], *, next_id: Callable[[], str]
) -> PlanMessage | None:
    """The planner's decision for one problem, on the model at the problem's version (pure: replay calls it too).

    Returns None when the problem is merged: about a plan no longer running, one already answered by a new plan, or
    a mission that has ended. An answer of ``unchanged`` leaves the plan open to later problems (they may bring new
    information, such as another configuration's drift). ``answered`` is updated.
    """
    current = model.mission.graph_id
    # A plan is named within its mission: every adaptive mission's first problem is about graph "" (none yet).
    replaced = f"{model.mission.number}:{current}"
    if problem.graph_id != current or replaced in answered or model.mission.outcome:
        return None
    replan = replanner.plan(model, problem)
    status = replan.status
    where = progress(model)
    if status != "infeasible" and where is not None and replan.steps == model.mission.steps[where.index :]:
        status = "unchanged"  # replanning found the plan that is running: let it run
    else:
        answered.add(replaced)  # this plan is replaced (or the mission ends): later problems about it are merged
    sent = list(replan.instructions) if status != "unchanged" else []
    return PlanMessage(
        sim_time=problem.sim_time,
        trigger=problem.kind,
        for_graph=current,
        graph_id=next_id(),
        status=status,  # type: ignore[arg-type]
        reason=replan.reason or problem.detail,
        instructions=sent,
        graph=format_graph(sent) if sent else "",  # the one time a plan's text is written: the robot gets it
        steps=list(replan.steps),
        origin=replan.origin,
        time_s=replan.time_s,
        energy_mwh=replan.energy_mwh,
        front=list(replan.front),
        rescue=replan.rescue,
        expansions=replan.expansions,
        planning_wall_s=0.0,
        problem_sim_time=problem.sim_time,
        problem_seen_wall_ns=problem.seen_wall_ns,
    )
