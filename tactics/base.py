"""What a tactic is, and its lifecycle (py_trees' ``Behaviour`` in the small).

A tactic is one change the executor makes to the robot (run a graph, set a configuration, cancel, charge):

- ``__init__``: what to do, as values (the graph, the configuration); no bus, no query.
- :meth:`Tactic.start`: a :mod:`arcus.runtime.loop.flow` generator that asks the robot's effect queryable and returns
  the :class:`Outcome` of the asking (accepted, refused, no answer). ``status`` is then ``RUNNING`` (the robot took it)
  or ``FAILURE``.
- :meth:`Tactic.update`: per model change, fast and pure; it follows the robot's reports of the tactic and returns
  the status (``SUCCESS`` or ``FAILURE`` once the robot has finished it). It never reads the wall clock.
- :meth:`Tactic.terminate`: a generator too, run on success and on interruption alike (a mission ending, the loop
  stopping): it leaves the robot stopped. ``status`` is ``INVALID`` after it.

The executor (``tactics/executor.py``) sequences them, one graph at a time. Each result is an :class:`Outcome` or a
:class:`Status` value, never an exception.
"""

from __future__ import annotations

from enum import Enum
from typing import ClassVar

from arcus.runtime.loop.flow import Flow, Query
from arcus.runtime.messages import EffectReply, Message, ModelChange
from arcus.runtime.model.knowledge import Knowledge

__all__ = ["EXECUTOR", "NO_ANSWER", "Outcome", "Status", "Tactic"]

#: The component that runs tactics and signs what they publish.
EXECUTOR = "executor"
#: The cause the loop's driver gives a query nobody answered (the tactic timed out).
NO_ANSWER = "no-answer"


class Outcome(Enum):
    """How asking the robot for a tactic ended."""

    DONE = "done"
    """The robot accepted it."""
    FAILED = "failed"
    """The robot refused it."""
    TIMED_OUT = "timed-out"
    """The robot did not answer in time."""


class Status(Enum):
    """Where a tactic is in its lifecycle (py_trees' ``Status``)."""

    INVALID = "invalid"
    """Not started yet, or terminated."""
    RUNNING = "running"
    """Started and taken by the robot; not finished."""
    SUCCESS = "success"
    """The robot finished it."""
    FAILURE = "failure"
    """The robot refused it, did not answer, or reported it failed or cancelled."""


class Tactic:
    """A tactic's lifecycle; subclasses say what :meth:`start` asks of the robot."""

    #: The tactic's name in reports (``tactic/outcome``).
    name: ClassVar[str] = ""

    def __init__(self) -> None:
        self.status = Status.INVALID
        self.outcome: Outcome | None = None
        self.reason = ""  # why it was refused or did not answer ("" when accepted)

    def start(self, now: float) -> Flow[Outcome]:
        """Ask the robot to carry the tactic out at sim time ``now``; return how the asking ended."""
        raise NotImplementedError
        yield  # a flow

    def update(self, model: Knowledge, change: ModelChange) -> Status:
        """Follow one model change (``model`` is the model after it); return the status now."""
        return self.status

    def terminate(self, now: float) -> Flow[None]:
        """Leave the robot stopped (on success as on interruption); the tactic is ``INVALID`` after."""
        self.status = Status.INVALID
        return
        yield  # a flow

    def _asked(self, key: str, request: Message, timeout_s: float) -> Flow[Outcome]:
        """Query the robot's effect ``key``; set :attr:`outcome`, :attr:`reason` and :attr:`status` from its reply."""
        reply: EffectReply = yield Query(key, request, timeout_s)
        if reply.cause == NO_ANSWER:
            self.outcome, self.reason = Outcome.TIMED_OUT, reply.message
        elif reply.ok:
            self.outcome, self.reason = Outcome.DONE, ""
        else:
            self.outcome, self.reason = Outcome.FAILED, f"{reply.cause}: {reply.message}"
        self.status = Status.RUNNING if self.outcome is Outcome.DONE else Status.FAILURE
        return self.outcome
