"""RunStatusLine: the terminal's one line about a run, folded from the messages the recorder writes."""

from __future__ import annotations

import io

from arcus.recordings.status import RunStatusLine
from arcus.runtime.messages import Battery, LogRecord, MissionStatus, TaskResult, Time


def _publish(line: RunStatusLine, topic: str, message: Battery | MissionStatus | LogRecord) -> None:
    line.publish(f"arcus/r/bot/{topic}", message.SCHEMA, b"{}", message.to_bytes(), round(message.sim_time * 1e9))


class TestRunStatusLine:
    def test_follows_time_tasks_charge_and_the_last_event(self) -> None:
        """t 12.5: battery 16280/32560 in config 5 -> 50 %; l2 of (l2, l4) reached; last event tactic_enacted."""
        out = io.StringIO()
        line = RunStatusLine(out, redraw_s=0.0)
        line.open()
        _publish(
            line,
            "sim/battery",
            Battery(sim_time=12.0, charge_mwh=16280, capacity_mwh=32560, charging=False, power_w=10.0, config=5),
        )
        tasks = [TaskResult(target="l2", reached_at=11.0), TaskResult(target="l4")]
        _publish(line, "mission/status", MissionStatus(sim_time=12.5, tasks=tasks, charge_mwh=16280))
        log = LogRecord(sim_time=12.5, timestamp=Time.of(12.5), level=2, message="tactic_enacted graph=p2", name="x")
        _publish(line, "log/daemon", log)
        assert line.render() == "t    12.5 s  tasks 1/2  charge 16280 mWh (50%)  config 5  last tactic_enacted"
        line.close()
        assert out.getvalue().rstrip().endswith(line.render())
        assert line.draws == 4  # three messages and the close

    def test_redraws_at_most_at_its_pace(self) -> None:
        """With a long redraw period, a burst of messages draws once; close draws the final state."""
        out = io.StringIO()
        line = RunStatusLine(out, redraw_s=3600.0)
        for t in range(1, 50):
            _publish(
                line,
                "sim/battery",
                Battery(sim_time=t, charge_mwh=30000 - t, capacity_mwh=32560, charging=False, power_w=10.0, config=5),
            )
        line.close()
        assert line.draws == 2  # the first message and the close
        assert "charge 29951 mWh" in out.getvalue()

    def test_log_lines_print_above_the_line_not_into_it(self) -> None:
        """On a terminal, a log line written to stderr while the line is up gets a line of its own above the
        status line, which is drawn again below it; the status line ends the output."""
        import sys

        class Terminal(io.StringIO):
            def isatty(self) -> bool:
                return True

        out = Terminal()
        line = RunStatusLine(out, redraw_s=0.0)
        line.open()
        _publish(
            line,
            "sim/battery",
            Battery(sim_time=3.0, charge_mwh=16280, capacity_mwh=32560, charging=False, power_w=10.0, config=5),
        )
        print("2026-01-01 [info     ] tactic_enacted graph=p2", file=sys.stderr)
        line.close()
        import re

        text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())  # cursor moves and colours
        lines = [chunk for chunk in text.replace("\r", "\n").split("\n") if chunk.strip()]
        logged = next(i for i, chunk in enumerate(lines) if "tactic_enacted graph=p2" in chunk)
        assert "t " not in lines[logged].split("tactic_enacted")[0]  # not run into the status line
        assert lines[-1].strip().endswith("config 5")
