"""arcus.runtime.logs: one chain of processors, then the terminal, log files and taps, each at its own level."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import structlog

from arcus.runtime import logs
from arcus.runtime.logs import LogEvent, bind_log_context, configure_logging, log_to_file, set_verbosity, tap_logs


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

    def test_a_file_gets_events_after_something_else_configured_structlog(self, tmp_path: Path) -> None:
        """structlog.testing.capture_logs leaves structlog "configured" with its default chain: a log file opened
        afterwards still gets every event (it used to get none, so a run's log lost the daemon's events)."""
        from structlog.testing import capture_logs

        with capture_logs():
            structlog.get_logger(component="test").info("captured")
        with log_to_file(tmp_path / "run.log") as path:
            structlog.get_logger(component="test").debug("after")
        assert [line["event"] for line in _lines(path)] == ["after"]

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


class TestRelay:
    def test_a_relayed_process_logs_every_level_as_json(self, capsys: pytest.CaptureFixture[str]) -> None:
        """configure_logging(relay=True), as the robot process started by a run: debug and up, JSON, on stderr."""
        configure_logging(relay=True)
        bind_log_context(run="r1", robot="bot")
        structlog.get_logger(component="robot_sim").debug("stepped", tick=3)
        (line,) = [json.loads(text) for text in capsys.readouterr().err.splitlines()]
        assert (line["event"], line["level"], line["component"], line["run"]) == ("stepped", "debug", "robot_sim", "r1")

    def test_a_child_s_events_reach_files_and_taps(self, tmp_path: Path) -> None:
        """relay_logs hands each JSON event of a child's stderr to the file and the taps, traceback included;
        every line, the child's own output too, goes to its raw log."""
        import asyncio

        configure_logging(quiet=True)
        bind_log_context(run="r1", robot="bot")
        child = tmp_path / "child.py"
        child.write_text(
            "import structlog\n"
            "from arcus.runtime.logs import bind_log_context, configure_logging\n"
            "configure_logging(relay=True)\n"
            "bind_log_context(run='r1', robot='bot')\n"
            "print('pybullet build time: today', flush=True, file=__import__('sys').stderr)\n"
            "log = structlog.get_logger(component='robot_sim')\n"
            "log.info('robot_ready')\n"
            "try:\n"
            "    raise ValueError('boom')\n"
            "except ValueError:\n"
            "    log.exception('effect_failed', effect='reset')\n"
        )
        seen: list[LogEvent] = []

        async def main() -> None:
            import sys

            process = await asyncio.create_subprocess_exec(
                sys.executable, str(child), stderr=asyncio.subprocess.PIPE, cwd=Path(__file__).parents[3]
            )
            assert process.stderr is not None
            with (tmp_path / "child.raw").open("wb") as raw:
                await logs.relay_logs(process.stderr, raw, component="child")
            await process.wait()

        with log_to_file(tmp_path / "run.log") as path, tap_logs(seen.append):
            asyncio.run(main())
        assert [(e.level, e.name, e.text.split("\n")[0]) for e in seen] == [
            (2, "robot_sim", "robot_ready"),
            (4, "robot_sim", "effect_failed effect=reset"),
        ]
        assert "ValueError: boom" in seen[1].text
        assert [line["event"] for line in _lines(path)] == ["robot_ready", "effect_failed"]
        assert _lines(path)[1]["exception"][0]["exc_type"] == "ValueError"  # type: ignore[index]
        raw = (tmp_path / "child.raw").read_text()
        assert "pybullet build time" in raw
        assert "robot_ready" in raw
