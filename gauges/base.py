"""What a gauge is: a pure fold from probe reports to model operations.

Lifecycle as for probes (``probes/base.py``): configuration in ``__init__``; ``step`` validates one report and
returns the operations it implies on ``gauge/ops``. A report that fails validation raises ``InputError``, which
the stage runner counts and logs without applying anything. Heartbeats with those counts go to
``gauge/heartbeat`` every 10 sim seconds.

Every gauge also refuses a report whose ``sim_time`` one message could use to set the model's time for good
(:class:`SimTimeGuard`): not finite, negative, or further ahead of the last report it accepted than a stated bound.
Sim time may go back (a reset restarts it at 0). A gauge restarted mid-run is built with ``since`` = the model's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from arcus.runtime.errors import InputError
from arcus.runtime.messages import Message, ModelOp, Operation

__all__ = ["EVENT_AHEAD_S", "OPS_KEY", "PERIODIC_AHEAD_S", "Gauge", "SimTimeGuard", "op", "require", "require_finite"]

OPS_KEY = "gauge/ops"

#: Bound for gauges fed on a period (battery, location: every sim second; sim time only runs while a graph does).
PERIODIC_AHEAD_S = 60.0
#: Bound for gauges fed on events (instruction, obstacle): one leg can take long, never more than a mission's
#: default timeout (``mission.timeout_s``, 3600 sim s).
EVENT_AHEAD_S = 3600.0


@dataclass
class SimTimeGuard:
    """The sim time a gauge last accepted, and how far ahead of it the next report may be.

    Args:
        max_ahead_s: the largest step forward from one accepted report to the next.
        last: the sim time of the last accepted report (the model's time when the gauge is restarted mid-run).
    """

    max_ahead_s: float
    last: float = 0.0

    def check(self, message: Message, source: str) -> None:
        """Raise InputError naming ``sim_time`` unless it is finite, not negative and within the bound ahead."""
        t = message.sim_time
        require(math.isfinite(t), source, "sim_time", f"{t} is not finite")
        require(t >= 0.0, source, "sim_time", f"{t} is negative")
        require(
            t <= self.last + self.max_ahead_s,
            source,
            "sim_time",
            f"{t:g} is more than {self.max_ahead_s:g} s ahead of the last accepted report ({self.last:g})",
        )

    def accept(self, message: Message) -> None:
        """Remember ``message``'s sim time as the last accepted (call once every check has passed)."""
        self.last = message.sim_time


class Gauge:
    """A gauge of one probe key: the sim-time guard, then :meth:`translate`, then the one operation on ``gauge/ops``.

    A subclass names itself and its input (``name``, ``input_key``, ``input_type``), the bound its reports'
    sim time may jump ahead (``max_ahead_s``: periodic or event-driven), and translates one checked report into one
    operation, raising InputError for what it refuses. The report's time is accepted only once it is translated.
    """

    name: ClassVar[str]
    layer: ClassVar[str] = "gauge"
    input_key: ClassVar[str]
    input_type: ClassVar[type[Message]]
    max_ahead_s: ClassVar[float] = PERIODIC_AHEAD_S

    def __init__(self, since: float = 0.0, max_ahead_s: float | None = None) -> None:
        """``since``: the sim time to measure the first report from (the model's, on a restart)."""
        self._time = SimTimeGuard(self.max_ahead_s if max_ahead_s is None else max_ahead_s, since)

    def step(self, message: Message) -> list[tuple[str, Message]]:
        """Validate and translate one report."""
        assert isinstance(message, self.input_type)
        self._time.check(message, self.input_key)
        operation = self.translate(message)
        self._time.accept(message)
        return op(message.sim_time, operation)

    def translate(self, message: Message) -> Operation:
        """The operation one report implies (its sim time already checked); InputError for a report refused."""
        raise NotImplementedError


def op(sim_time: float, operation: Operation) -> list[tuple[str, Message]]:
    """Return the one output publishing ``operation``."""
    return [(OPS_KEY, ModelOp(sim_time=sim_time, operation=operation))]


def require(ok: bool, source: str, field: str, message: str) -> None:
    """Raise InputError unless ``ok``."""
    if not ok:
        raise InputError(source, field, message)


def require_finite(message: Message, source: str, *fields: str) -> None:
    """Raise InputError naming the first of ``fields`` of ``message`` that is not a finite number."""
    for field in fields:
        require(math.isfinite(getattr(message, field)), source, field, "not finite")
