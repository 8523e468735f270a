"""A campaign run's bound (``campaign_bound.RunBound``): kept however the run is stuck, and told apart afterwards."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from stuck import run_or_dump

from arcus.runtime.evaluation.campaign_bound import TIMEOUT_MARK, RunBound, hung_reports


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return run_or_dump([sys.executable, "-c", textwrap.dedent(code)], timeout=60)


def test_a_stuck_run_ends_its_process_with_every_threads_stack(tmp_path: Path) -> None:
    """A run spinning on the interpreter (no await, no sleep: nothing a timeout in its loop could act on) is ended
    at its bound, and its file holds where it was stuck, so the next try counts it."""
    done = _python(f"""
        from pathlib import Path
        from arcus.runtime.evaluation.campaign_bound import RunBound

        def stuck_in_the_run():
            while True:
                pass

        with RunBound(0.5, "T c", Path({str(tmp_path)!r}), "T_c"):
            stuck_in_the_run()
        print("never")
    """)
    assert done.returncode != 0
    assert "never" not in done.stdout
    [report] = hung_reports(tmp_path, "T", "c")
    text = report.read_text()
    assert text.startswith("run T c passed its 0.5 s bound (--run-timeout)")
    assert TIMEOUT_MARK in text
    assert "stuck_in_the_run" in text


def test_a_run_stuck_on_an_await_says_what_it_awaits(tmp_path: Path) -> None:
    """A run stuck on an await shows only an idle event loop in the threads' stacks: its loop writes, shortly before
    the bound, each task's chain of awaits, so the file names the coroutine that waits."""
    done = _python(f"""
        import asyncio
        from pathlib import Path
        from arcus.runtime.evaluation.campaign_bound import RunBound

        async def waits_for_what_never_comes():
            await asyncio.Event().wait()

        async def run(bound):
            watch = asyncio.create_task(bound.watch_tasks())
            await waits_for_what_never_comes()

        with RunBound(1.0, "T c", Path({str(tmp_path)!r}), "T_c") as bound:
            asyncio.run(run(bound))
    """)
    assert done.returncode != 0
    [report] = hung_reports(tmp_path, "T", "c")
    text = report.read_text()
    tasks = text.index("asyncio task")
    assert "waits_for_what_never_comes" in text[tasks : text.index(TIMEOUT_MARK)]  # before faulthandler's stacks


def test_a_run_that_ends_in_time_leaves_nothing(tmp_path: Path) -> None:
    """Leaving the bound in time disarms it (the process goes on past the bound) and removes its file."""
    done = _python(f"""
        import time
        from pathlib import Path
        from arcus.runtime.evaluation.campaign_bound import RunBound

        with RunBound(0.3, "T c", Path({str(tmp_path)!r}), "T_c"):
            pass
        time.sleep(0.6)
        print("went on")
    """)
    assert done.returncode == 0, done.stderr
    assert "went on" in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_a_try_whose_worker_ended_otherwise_is_not_counted(tmp_path: Path) -> None:
    """A file without faulthandler's stacks (its worker ended some other way mid-run) is no try past the bound, and
    the next try removes it."""
    (tmp_path / "T_c.123.txt").write_text("run T c passed its 1 s bound (--run-timeout) in process 123, ...\n")
    assert hung_reports(tmp_path, "T", "c") == []
    with RunBound(60, "T c", tmp_path, "T_c"):
        assert not (tmp_path / "T_c.123.txt").exists()
    assert list(tmp_path.iterdir()) == []


def test_a_folder_that_cannot_be_made_still_bounds_the_run(tmp_path: Path) -> None:
    """A worker on a host where the results folder cannot be made (here: a file stands in its way) still ends a run
    at its bound, its stacks on standard error; the run is not broken by it."""
    (tmp_path / "hung").write_text("a file, not a folder")
    done = _python(f"""
        from pathlib import Path
        from arcus.runtime.evaluation.campaign_bound import RunBound

        def stuck_in_the_run():
            while True:
                pass

        with RunBound(0.5, "T c", Path({str(tmp_path / "hung" / "x")!r}), "T_c"):
            stuck_in_the_run()
    """)
    assert done.returncode != 0
    assert "Timeout (" in done.stderr
    assert "stuck_in_the_run" in done.stderr
