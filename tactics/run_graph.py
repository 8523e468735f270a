"""RunGraphTactic: run an instruction graph on the robot (``effect/run_graph``), which replaces the one it runs."""

from __future__ import annotations

from arcus.runtime.loop.flow import Emit, Flow
from arcus.runtime.messages import ModelChange, OpInstruction, RunGraph
from arcus.runtime.model.knowledge import Knowledge
from arcus.tactics.base import EXECUTOR, Outcome, Status, Tactic
from arcus.tactics.cancel import CancelTactic

__all__ = ["EFFECT_TIMEOUT_S", "RunGraphTactic"]

#: How long the robot has to answer a graph (wall seconds, the network round trip only).
EFFECT_TIMEOUT_S = 10.0
_ENDS = {"graph-done": Status.SUCCESS, "graph-failed": Status.FAILURE, "graph-cancelled": Status.FAILURE}


class RunGraphTactic(Tactic):
    """Run ``graph`` (CP1's text form, written once from the plan's instructions) as ``graph_id``.

    Started, it is published on ``tactic/graph`` so recordings hold the text the robot got, then sent. It runs until
    the robot reports the graph done (``SUCCESS``), failed or cancelled (``FAILURE``); terminating it cancels the
    robot's graph, whatever state it is in (a stopped executor leaves the robot stopped).
    """

    name = "run-graph"

    def __init__(self, graph_id: str, graph: str) -> None:
        super().__init__()
        self.graph_id = graph_id
        self.graph = graph

    def start(self, now: float) -> Flow[Outcome]:
        """Publish the graph and send it to the robot at sim time ``now``."""
        request = RunGraph(sim_time=now, graph_id=self.graph_id, graph=self.graph)
        yield Emit("tactic/graph", request, EXECUTOR)
        return (yield from self._asked("effect/run_graph", request, EFFECT_TIMEOUT_S))

    def update(self, model: Knowledge, change: ModelChange) -> Status:
        """The robot's report of this graph's end sets its status."""
        op = change.operation
        if self.status is Status.RUNNING and isinstance(op, OpInstruction) and op.graph_id == self.graph_id:
            self.status = _ENDS.get(op.status, self.status)
        return self.status

    def terminate(self, now: float) -> Flow[None]:
        """Cancel the robot's graph (the answer does not matter: the graph is no longer ours)."""
        yield from CancelTactic().start(now)
        self.status = Status.INVALID
