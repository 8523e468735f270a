"""arcus.runtime.progress: a rich display on a terminal, plain lines off one (CI logs stay readable)."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from arcus.runtime.progress import progress, stage, track

_TIMES = re.compile(r"\d+\.\d s")


class _Terminal(io.StringIO):
    """A stream that says it is a terminal, as stderr is in a shell."""

    def isatty(self) -> bool:
        return True


def _plain(text: str) -> list[str]:
    """The lines written, with durations made comparable."""
    return _TIMES.sub("T s", text).splitlines()


class TestOffATerminal:
    def test_counted_work_prints_a_line_each_tenth(self) -> None:
        """20 steps write ten lines, one per tenth of the way, each with count, share, elapsed time and note."""
        out = io.StringIO()
        with progress("runs", total=20, stream=out) as task:
            for k in range(20):
                task.advance(note=f"run {k}")
        lines = _plain(out.getvalue())
        assert len(lines) == 10
        assert lines[0] == "runs: 2/20 (10 %, T s) run 1"
        assert lines[-1] == "runs: 20/20 (100 %, T s) run 19"
        assert "\x1b" not in out.getvalue()

    def test_a_few_steps_print_one_line_each(self) -> None:
        """track() over three items writes three lines and yields every item."""
        out = io.StringIO()
        assert list(track(["a", "b", "c"], "specs", stream=out)) == ["a", "b", "c"]
        assert _plain(out.getvalue()) == ["specs: 1/3 (33 %, T s)", "specs: 2/3 (66 %, T s)", "specs: 3/3 (100 %, T s)"]

    def test_a_stage_prints_its_start_and_its_duration(self) -> None:
        """A stage writes a line when it starts and one with its duration when it ends."""
        out = io.StringIO()
        with stage("fitting", stream=out):
            pass
        assert _plain(out.getvalue()) == ["fitting: started", "fitting: done in T s"]

    def test_a_stage_that_raises_says_so_and_re_raises(self) -> None:
        """The error goes on; the last line says the stage stopped."""
        out = io.StringIO()
        with pytest.raises(ValueError, match="boom"), stage("fitting", stream=out):
            raise ValueError("boom")
        assert _plain(out.getvalue())[-1] == "fitting: stopped after T s"

    def test_work_that_ends_short_says_how_far_it_got(self) -> None:
        """Counted work that stops before its total ends with the count it reached."""
        out = io.StringIO()
        with progress("runs", total=100, stream=out) as task:
            task.advance(3)
        assert _plain(out.getvalue()) == ["runs: 3/100 done in T s"]

    def test_disabled_shows_nothing(self) -> None:
        """enabled=False (-q) writes nothing at all."""
        out = io.StringIO()
        with stage("fitting", stream=out, enabled=False):
            pass
        assert list(track(range(5), "runs", stream=out, enabled=False)) == [0, 1, 2, 3, 4]
        assert out.getvalue() == ""


class TestOnATerminal:
    def test_rich_draws_the_bar(self) -> None:
        """On a terminal, rich draws the description and the count (with control codes), no plain lines."""
        out = _Terminal()
        with progress("runs", total=4, stream=out) as task:
            for _ in range(4):
                task.advance()
        text = out.getvalue()
        assert "runs" in text
        assert "4/4" in text
        assert "runs: 4/4 (100 %" not in text


def _learn(*flags: str) -> subprocess.CompletedProcess[str]:
    """``arcus learn`` of CP1 model 3 at budget 10 with ``flags``, stderr a pipe (not a terminal); it must succeed."""
    return subprocess.run(
        [sys.executable, "-m", "arcus", "learn", *flags, "--power-model", "3", "--budget", "10"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=Path(__file__).parents[3],
        check=True,
    )


class TestArcusLearn:
    def test_learn_off_a_terminal_prints_plain_stage_lines(self) -> None:
        """``arcus learn --json`` with stderr a pipe: stage lines on stderr, no control codes; stdout is the JSON."""
        done = _learn("--json")
        assert json.loads(done.stdout)["queries"] == 10
        lines = _plain(done.stderr)
        assert "arcus learn: measuring 10 configurations, fitting shrunk: started" in lines
        assert "arcus learn: measuring 10 configurations, fitting shrunk: done in T s" in lines
        assert "\x1b" not in done.stderr

    def test_quiet_learn_prints_no_progress(self) -> None:
        """``arcus learn -q``: nothing on stderr."""
        done = _learn("-q")
        assert done.stderr == ""
        assert done.stdout.startswith("learned power, speed")
