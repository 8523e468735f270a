"""A campaign's files: test ids from spec names, the results file's torn last line, another campaign refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.campaign_plan import discover, open_results, plan_campaign, split_spec_name
from arcus.runtime.evaluation.results import ResultRow, append_row, read_rows, resume_rows


def test_level_as_suffix_or_prefix() -> None:
    """The generator's names end in the level, RoboTest's start with it; other names are the test itself."""
    assert split_spec_name(Path("B100_EasyP_EasyM27_EasyT2_c.json")) == ("B100_EasyP_EasyM27_EasyT2", "c")
    assert split_spec_name(Path("c_M71_B100_1T_EasyP.json")) == ("M71_B100_1T_EasyP", "c")
    assert split_spec_name(Path("mission.json")) == ("mission", "")


def test_levels_run_from_their_own_file_and_o_from_c(tmp_path: Path) -> None:
    """Level o runs the test's c file; a level with no file of its own runs any of the test's files."""
    for level in "abc":
        (tmp_path / f"T_{level}.json").write_text(f'{{"level": "{level}"}}')
    [test] = discover(tmp_path)
    pairs = {p.level: p.spec_name for p in plan_campaign([test], ["a", "c", "d", "o"], done={("T", "a")})}
    assert pairs == {"c": "T_c.json", "d": "T_a.json", "o": "T_c.json"}


def _row(test: str, level: str) -> ResultRow:
    return ResultRow(test=test, spec=f"{test}_{level}.json", level=level, status="ok")  # type: ignore[arg-type]


def test_a_torn_last_line_is_dropped_a_bad_line_before_it_refused(tmp_path: Path) -> None:
    """A kill mid-write leaves half a line at the end: that pair runs again. A bad line elsewhere names its line."""
    append_row(tmp_path, _row("a", "a"))
    append_row(tmp_path, _row("b", "a"))
    with (tmp_path / "results.jsonl").open("a") as f:
        f.write('{"test": "c", "le')
    assert [r.test for r in read_rows(tmp_path)] == ["a", "b"]
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    (tmp_path / "results.jsonl").write_text("\n".join([lines[0], '{"test": 1}', lines[1]]) + "\n")
    with pytest.raises(InputError, match="line 2") as raised:
        read_rows(tmp_path)
    assert "\n" not in str(raised.value)


def test_another_campaigns_results_are_refused(tmp_path: Path) -> None:
    """The manifest pins specs, seed and settings; a directory that is not a campaign's is refused too."""
    specs = tmp_path / "specs"
    specs.mkdir()
    (specs / "T_c.json").write_text("{}")
    out = tmp_path / "out"
    open_results(out, discover(specs), seed=0)
    open_results(out, discover(specs), seed=0)  # the same campaign: resumed
    with pytest.raises(InputError, match="seed"):
        open_results(out, discover(specs), seed=1)
    with pytest.raises(InputError, match="settings"):
        open_results(out, discover(specs), seed=0, settings_json='{"timing": {"tick_s": 1.0}}')
    (specs / "T_c.json").write_text('{"changed": true}')
    with pytest.raises(InputError, match="specs differ"):
        open_results(out, discover(specs), seed=0)
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not a campaign"):
        open_results(stray, discover(specs), seed=0)


class TestATornRowIsRecovered:
    """Issue 22, finding 3: a campaign killed mid-write leaves half a row; resuming twice must not wedge the file."""

    def test_the_next_row_starts_on_a_fresh_line(self, tmp_path: Path) -> None:
        """A row appended after a torn one is read back (it was glued onto the torn half before)."""
        append_row(tmp_path, _row("a", "a"))
        with (tmp_path / "results.jsonl").open("a") as f:
            f.write('{"test": "b", "le')
        append_row(tmp_path, _row("b", "a"))
        append_row(tmp_path, _row("c", "a"))
        with pytest.raises(InputError, match="line 2"):  # the torn half is now a bad line of its own, and says so
            read_rows(tmp_path)
        assert (tmp_path / "results.jsonl").read_text().splitlines()[2:] == [
            _row("b", "a").model_dump_json(),
            _row("c", "a").model_dump_json(),
        ]

    def test_resuming_sets_the_torn_line_aside_once(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """Resume: the torn last line goes to results.torn (said on stderr, naming the line); its pair has no row, so
        it runs again once; the next resume and the report read every row."""
        append_row(tmp_path, _row("a", "a"))
        with (tmp_path / "results.jsonl").open("a") as f:
            f.write('{"test": "b", "le')
        assert [r.test for r in resume_rows(tmp_path)] == ["a"]
        assert "results.jsonl: line 2 was cut short" in capsys.readouterr().err
        assert (tmp_path / "results.torn").read_text() == '{"test": "b", "le\n'
        append_row(tmp_path, _row("b", "a"))  # the pair ran again
        assert [r.test for r in resume_rows(tmp_path)] == ["a", "b"]
        assert [r.test for r in read_rows(tmp_path)] == ["a", "b"]
        assert capsys.readouterr().err == ""

    def test_a_whole_last_row_without_its_newline_is_kept(self, tmp_path: Path) -> None:
        """Killed between the row and its newline: the row is whole, so it counts, and the next one follows it."""
        (tmp_path / "results.jsonl").write_text(_row("a", "a").model_dump_json())
        assert [r.test for r in resume_rows(tmp_path)] == ["a"]
        append_row(tmp_path, _row("b", "a"))
        assert [r.test for r in read_rows(tmp_path)] == ["a", "b"]
