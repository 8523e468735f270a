"""The recorder component: every sample under the run's keys into an McapRecorder, until cancelled.

While it records, the process's log lines (and those it relays from the robot process,
``arcus.runtime.logs.relay_logs``) also go to ``<recording>.log`` (JSON lines, every level) and onto the recording's
``log/daemon`` channel (``foxglove.Log``, topic ``/log/daemon``), each bound to the run id and robot.
"""

from __future__ import annotations

import asyncio
import contextlib

from arcus.recordings.mcap_recorder import McapRecorder
from arcus.runtime.logs import LogEvent, bind_log_context, log_to_file, tap_logs
from arcus.runtime.ports import Bus

__all__ = ["record_run"]


async def record_run(bus: Bus, recorder: McapRecorder, ready: asyncio.Event | None = None) -> None:
    """Write every sample of ``bus.keys.all()`` to ``recorder`` until cancelled, then what had arrived.

    The caller closes the recorder.
    """
    topic = bus.keys.key("log", "daemon")

    def to_recording(event: LogEvent) -> None:
        recorder.log(topic, event.level, event.text, event.name)

    bind_log_context(run=bus.keys.run_id, robot=bus.keys.robot)
    with contextlib.ExitStack() as stack:
        stack.enter_context(log_to_file(recorder.path.with_suffix(".log")))
        stack.enter_context(tap_logs(to_recording))
        async with bus.subscribe(bus.keys.all()) as inbox:
            if ready is not None:
                ready.set()
            try:
                async for sample in inbox:
                    recorder.write(sample)
                    # One sample at a time, then the loop's other tasks: a tick's samples arrive together, and writing
                    # them all before the daemon and the harness had their turn put the recording on lockstep's path.
                    await asyncio.sleep(0)
            finally:
                for sample in inbox.drain():
                    recorder.write(sample)
