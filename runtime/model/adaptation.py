"""Whether the loop is adapting: a problem was raised about the running plan and no plan has answered it yet.

The loop stamps it on its lockstep markers and the harness's perturbation driver follows it in free timing; both
ask :class:`OpenProblem`, so the two cannot disagree on when an adaptation starts and ends.
"""

from __future__ import annotations

from dataclasses import dataclass

from arcus.runtime.messages import PlanMessage, Problem
from arcus.runtime.model.knowledge import Knowledge

__all__ = ["FIRST_PLAN", "OpenProblem"]

#: What a problem raised before any plan runs (level c's first plan) is about.
FIRST_PLAN = "<first>"


@dataclass
class OpenProblem:
    """The graph the last problem was about, until a plan answers it."""

    about: str = ""

    def raised(self, problem: Problem) -> None:
        """A problem was raised: it is open until a plan for its graph comes."""
        self.about = problem.graph_id or FIRST_PLAN

    def answered(self, plan: PlanMessage) -> None:
        """A plan came: it closes the open problem when it is for that graph, replacing the plan or not."""
        if plan.for_graph == self.about:
            self.about = ""

    def adapting(self, model: Knowledge) -> bool:
        """Whether the plan running in ``model`` is being adapted (a problem about it is open)."""
        return bool(self.about) and self.about == model.mission.graph_id
