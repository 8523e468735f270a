"""What a gauge is: a pure fold from probe reports to model operations.

Lifecycle as for probes (``probes/base.py``): configuration in ``__init__``; ``step`` validates one report and
returns the operations it implies on ``gauge/ops``. A report that fails validation raises ``InputError``, which
the stage runner counts and logs without applying anything. Heartbeats with those counts go to
``gauge/heartbeat`` every 10 sim seconds.
"""

from __future__ import annotations

import math

from runtime.errors import InputError
from runtime.messages import Message, ModelOp, Operation

__all__ = ["OPS_KEY", "op", "require", "require_finite"]

OPS_KEY = "gauge/ops"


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
