"""runtime.logs: one chain of processors, then the terminal, log files and taps, each at its own level."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import structlog

from runtime import logs
from runtime.logs import LogEvent, bind_log_context, configure_logging, log_to_file, set_verbosity, tap_logs


@pytest.fixture(autouse=True)
def _fresh_logging() -> Iterator[None]:
    """Each test configures logging itself; afterwards structlog's defaults and no bound context are back."""
    yield
    set_verbosity(0)
    logs._sinks.context.clear()
    structlog.reset_defaults()


def _lines(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


class TestLogFile:
    def test_a_raised_error_carries_its_traceback(self, tmp_path: Path) -> None:
        """A JSON line of log.exception() holds the exception as a structured traceback: type, value, frames."""
        configure_logging(quiet=True)
        with log_to_file(tmp_path / "run.log") as path:
            try:
                raise ValueError("boom")
            except ValueError:
                structlog.get_logger(component="test").exception("effect_failed", effect="reset")
        (line,) = _lines(path)
        assert line["event"] == "effect_failed"
        assert line["level"] == "error"
        (exc,) = line["exception"]  # type: ignore[misc]
        assert exc["exc_type"] == "ValueError"
        assert exc["exc_value"] == "boom"
        assert exc["frames"][-1]["name"] == "test_a_raised_error_carries_its_traceback"

    def test_every_level_and_the_bound_context(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """The file gets debug and info too, each with run and robot bound; the quiet terminal only the warning."""
        configure_logging(quiet=True)
        bind_log_context(run="r1", robot="bot")
        log = structlog.get_logger(component="test")
        with log_to_file(tmp_path / "run.log") as path:
            log.debug("tick")
            log.info("mission_started", level="a")
            log.warning("robot_lost")
        assert [(line["event"], line["run"], line["robot"]) for line in _lines(path)] == [
            ("tick", "r1", "bot"),
            ("mission_started", "r1", "bot"),
            ("robot_lost", "r1", "bot"),
        ]
        err = capsys.readouterr().err
        assert "robot_lost" in err
        assert "mission_started" not in err


class TestTerminal:
    @pytest.mark.parametrize(
        ("verbosity", "shown"),
        [(-1, {"e"}), (0, {"w", "e"}), (1, {"i", "w", "e"}), (2, {"d", "i", "w", "e"})],
    )
    def test_verbosity_moves_the_quiet_default(
        self, verbosity: int, shown: set[str], capsys: pytest.CaptureFixture[str]
    ) -> None:
        """-q shows errors only, the quiet default warnings, -v info, -vv debug."""
        set_verbosity(verbosity)
        configure_logging(quiet=True)
        log = structlog.get_logger()
        log.debug("d")
        log.info("i")
        log.warning("w")
        log.error("e")
        events = {json.loads(line)["event"] for line in capsys.readouterr().err.splitlines()}
        assert events == shown


class TestTaps:
    def test_a_tap_gets_foxglove_levels_and_one_line_text(self) -> None:
        """A tap sees every level as foxglove.Log numbers, the component as name, fields as key=value."""
        configure_logging(quiet=True)
        seen: list[LogEvent] = []
        with tap_logs(seen.append):
            structlog.get_logger(component="executor").info("tactic_enacted", graph="g2", outcome="done")
            structlog.get_logger().debug("tick")
        structlog.get_logger().info("after")
        assert [(e.level, e.name, e.text) for e in seen] == [
            (2, "executor", "tactic_enacted graph=g2 outcome=done"),
            (1, "arcus", "tick"),
        ]
