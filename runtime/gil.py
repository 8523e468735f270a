"""How promptly a waiting thread gets the GIL: lockstep's messages cross threads (Zenoh's, the event loop's, physics).

CPython lets a running thread keep the GIL for up to its switch interval (5 ms by default) while another thread waits
for it. A lockstep tick hands work from thread to thread several times (a sample arrives on Zenoh's receiving thread,
the event loop decodes it, the physics thread steps), and each hand-over could wait up to that long whenever the
thread holding the GIL was busy: on a quiet machine those waits, not the work, were most of a tick. Runs therefore
hold a shorter interval while they run. It changes when threads take turns, never what any of them computes.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["SWITCH_INTERVAL_S", "prompt_threads"]

#: The switch interval a run holds (s).
SWITCH_INTERVAL_S = float(os.environ.get("XSWITCH", "0.0002"))


@contextlib.contextmanager
def prompt_threads(interval_s: float = SWITCH_INTERVAL_S) -> Iterator[None]:
    """Hold the process's GIL switch interval at ``interval_s`` inside the block; restore it after."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(interval_s)
    try:
        yield
    finally:
        sys.setswitchinterval(before)
