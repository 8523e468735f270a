"""Verdicts per test and campaign aggregates, exactly as the issue (and Lincoln Lab) define them."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from arcus.runtime.evaluation.results import ResultRow
from arcus.runtime.evaluation.verdicts import (
    PAPER_OBSTACLE,
    judge,
    judge_test,
    latest_rows,
    plan_quality,
    summarise,
    summary_json,
)


def row(test: str, level: str, reached: int, total: int = 4, **fields: Any) -> ResultRow:
    """A finished run of ``test`` at ``level`` that reached ``reached`` of ``total`` tasks."""
    base: dict[str, Any] = {
        "test": test,
        "spec": f"{test}_{'c' if level == 'o' else level}.json",
        "level": level,
        "status": "ok",
        "outcome": "at-goal" if reached == total else "other-outcome",
        "tasks_total": total,
        "tasks_reached": reached,
        "sim_seconds": 100.0,
        "energy_mwh": 1000.0,
        "budget": 50,
        "power_model": 71,
        "power_class": "hard",
        "perturbation_kind": "none" if level == "a" else "obstacle",
        "severity": "" if level == "a" else "easy",
    }
    return ResultRow(**(base | fields))


def rows_of(
    test: str, a: int, b: int, c: int, *, d: int | None = None, total: int = 4, **fields: Any
) -> list[ResultRow]:
    """Rows of one test at a, b, c (and d)."""
    rows = [row(test, "a", a, total, **fields), row(test, "b", b, total, **fields), row(test, "c", c, total, **fields)]
    if d is not None:
        rows.append(row(test, "d", d, total, **fields))
    return rows


class TestValidity:
    """Invalid: a did not reach every task, or b lost nothing; error and missing are reported apart."""

    def test_a_short_of_its_tasks_is_invalid(self) -> None:
        """a reached 3 of 4: the mission cannot be done unperturbed, so the test says nothing."""
        v = judge_test("t", latest_rows(rows_of("t", a=3, b=1, c=3))["t"])
        assert v.validity == "invalid"
        assert v.reason.startswith("a did not reach every task: reached 3 of 4")
        assert v.verdict("c") == "invalid"

    def test_b_losing_nothing_is_invalid(self) -> None:
        """b reached every task a did: the perturbations did not hurt, so adaptation was not needed."""
        v = judge_test("t", latest_rows(rows_of("t", a=4, b=4, c=4))["t"])
        assert v.validity == "invalid"
        assert v.reason.startswith("b lost nothing")

    def test_a_broken_run_of_a_is_an_error_not_a_verdict(self) -> None:
        """a's run broke: the test is an error with the cause, and c has no verdict."""
        rows = [row("t", "a", 0, status="error", error="spec.json: start-loc: unknown waypoint 'l99'")]
        rows += [row("t", "b", 1), row("t", "c", 4)]
        v = judge_test("t", latest_rows(rows)["t"])
        assert v.validity == "error"
        assert "unknown waypoint 'l99'" in v.reason
        assert v.verdict("c") == "error"

    def test_no_row_for_b_is_missing(self) -> None:
        """A campaign still running has no b row yet: missing, not invalid."""
        v = judge_test("t", latest_rows([row("t", "a", 4), row("t", "c", 4)])["t"])
        assert (v.validity, v.reason) == ("missing", "no row for level b")


class TestTaskVerdicts:
    """pass: c reached as many as a; degraded: b <= c < a, score c/a; fail: c < b."""

    @pytest.mark.parametrize(
        ("c", "verdict", "score"),
        [(4, "pass", 1.0), (3, "degraded", 0.75), (1, "degraded", 0.25), (0, "fail", 0.0)],
    )
    def test_c_against_a_and_b(self, c: int, verdict: str, score: float) -> None:
        """a 4, b 1: c = 4 passes, 3 and 1 are degraded with c/a, 0 fails."""
        v = judge_test("t", latest_rows(rows_of("t", a=4, b=1, c=c))["t"])
        assert v.validity == "valid"
        assert v.systems["c"].verdict == verdict
        assert v.systems["c"].score == pytest.approx(score)

    def test_d_is_judged_against_b_the_same_way(self) -> None:
        """d below b fails while c passes: each system gets its own verdict."""
        v = judge_test("t", latest_rows(rows_of("t", a=4, b=2, c=4, d=1))["t"], ("c", "d"))
        assert (v.verdict("c"), v.verdict("d")) == ("pass", "fail")

    def test_a_broken_c_run_is_an_error_and_d_still_judged(self) -> None:
        """c's run broke on a valid test: c is an error (with the cause), d keeps its verdict."""
        rows = [*rows_of("t", a=4, b=2, c=0, d=3)]
        rows[2] = row("t", "c", 0, status="error", error="the run broke: RuntimeError: boom")
        v = judge_test("t", latest_rows(rows)["t"], ("c", "d"))
        assert v.systems["c"].verdict == "error"
        assert "boom" in v.systems["c"].reason
        assert v.systems["d"].verdict == "degraded"

    def test_a_rerun_row_replaces_the_first(self) -> None:
        """A pair run again (``--retry-errors``) appends a row; the last one counts."""
        rows = [*rows_of("t", a=4, b=1, c=0), row("t", "c", 4)]
        assert judge(rows)[0].verdict("c") == "pass"

    def test_kind_comes_from_the_perturbed_levels(self) -> None:
        """a's row says ``none`` (level a has no perturbations); the test's kind is b's and c's."""
        rows = rows_of("t", a=4, b=1, c=4, perturbation_kind="battery")
        rows[0] = row("t", "a", 4, perturbation_kind="none")
        assert judge(rows)[0].kind == "battery"

    @given(a=st.integers(1, 10), b=st.integers(0, 10), c=st.integers(0, 10))
    def test_every_valid_test_gets_exactly_one_of_pass_degraded_fail(self, a: int, b: int, c: int) -> None:
        """For any counts with b < a (valid), the verdict follows from c's place against b and a."""
        b, c = min(b, a - 1), min(c, a)
        v = judge_test("t", latest_rows(rows_of("t", a=a, b=b, c=c, total=a))["t"])
        expected = "pass" if c == a else "degraded" if c >= b else "fail"
        assert v.verdict("c") == expected


class TestTimeVerdict:
    """pass if c's sim time <= b's when both finish, degraded up to 2x, fail beyond."""

    @pytest.mark.parametrize(
        ("c_time", "verdict"),
        [(90.0, "pass"), (100.0, "pass"), (150.0, "degraded"), (200.0, "degraded"), (201.0, "fail")],
    )
    def test_ratio_to_b(self, c_time: float, verdict: str) -> None:
        """b 100 s: c at 90 and 100 s passes, 150 and 200 s are degraded, 201 s fails."""
        rows = [row("t", "a", 4), row("t", "b", 4, sim_seconds=100.0), row("t", "c", 4, sim_seconds=c_time)]
        system = judge(rows)[0].systems["c"]
        assert system.time == verdict
        assert system.time_ratio == pytest.approx(c_time / 100.0)

    def test_aggregates_count_time_verdicts_of_invalid_tests(self) -> None:
        """b finished (so the test is invalid by tasks) but c took 1.5x as long: counted as a degraded time."""
        rows = [row("t", "a", 4), row("t", "b", 4, sim_seconds=100.0), row("t", "c", 4, sim_seconds=150.0)]
        tally = summarise(judge(rows)).systems["c"]["obstacle"]
        assert (tally.judged, tally.time) == (0, {"pass": 0, "degraded": 1, "fail": 0})

    def test_no_time_verdict_unless_both_finish(self) -> None:
        """b stopped short: there is no time to compare."""
        system = judge(rows_of("t", a=4, b=2, c=4))[0].systems["c"]
        assert (system.time, system.time_ratio) == ("", None)


class TestAggregates:
    """Counts and percentages of valid tests per system, split by kind; invalid and errors apart."""

    def campaign(self) -> list[ResultRow]:
        """Ten tests: 6 obstacle (4 pass, 1 degraded, 1 fail), 2 battery (1 pass, 1 invalid), 1 mixed error, 1 none."""
        rows: list[ResultRow] = []
        for k, c in enumerate([4, 4, 4, 4, 2, 0]):
            rows += rows_of(f"o{k}", a=4, b=1, c=c, d=4)
        rows += rows_of("b0", a=4, b=1, c=4, d=4, perturbation_kind="battery")
        rows += rows_of("b1", a=4, b=4, c=4, d=4, perturbation_kind="battery")
        rows += [row("m0", "a", 0, status="error", error="the run broke: TimeoutError")]
        rows += [row("m0", level, 4, perturbation_kind="mixed") for level in "bcd"]
        rows += rows_of("n0", a=3, b=3, c=3, d=3)
        return rows

    def test_counts_and_percentages_by_kind(self) -> None:
        """Obstacle: 4/6 pass (66.7 %), 1 degraded, 1 fail; all: 5 pass of 7 valid."""
        rows = self.campaign()
        summary = summarise(judge(rows), rows)
        c = summary.systems["c"]
        assert c["obstacle"].counts == {"pass": 4, "degraded": 1, "fail": 1}
        assert c["obstacle"].percent("pass") == pytest.approx(100 * 4 / 6)
        assert c["battery"].counts == {"pass": 1, "degraded": 0, "fail": 0}
        assert c["mixed"].judged == 0
        assert c["all"].counts == {"pass": 5, "degraded": 1, "fail": 1}
        assert summary.validity == {"valid": 7, "invalid": 2, "error": 1, "missing": 0}
        assert summary.invalid_reasons == {"a did not reach every task": 1, "b lost nothing": 1}
        assert summary.errors == [{"test": "m0", "level": "a", "cause": "the run broke: TimeoutError"}]
        assert summary.systems["d"]["all"].counts["pass"] == 7

    def test_json_holds_tests_summary_quality_and_the_paper(self) -> None:
        """``report --json``: one entry per test, the aggregates, and the paper's 73 / 18 / 9."""
        out = summary_json(self.campaign())
        assert len(out["tests"]) == 10
        assert out["summary"]["systems"]["c"]["obstacle"]["percent"] == {"pass": 66.7, "degraded": 16.7, "fail": 16.7}
        assert out["paper"]["obstacle"] == PAPER_OBSTACLE


class TestPlanQuality:
    """c and d over o, per budget, on tests both finish: median and worst of sim time and energy."""

    def test_ratios_per_budget(self) -> None:
        """Budget 10: c took 110 and 130 s where o took 100 s; budget 50: 100 s; c short of its tasks left out."""
        rows = []
        for k, (budget, c_time, c_energy) in enumerate([(10, 110.0, 1200.0), (10, 130.0, 1000.0), (50, 100.0, 900.0)]):
            rows += [
                row(f"t{k}", "o", 4, budget=budget, sim_seconds=100.0, energy_mwh=1000.0),
                row(f"t{k}", "c", 4, budget=budget, sim_seconds=c_time, energy_mwh=c_energy),
            ]
        rows += [row("t9", "o", 4, budget=50), row("t9", "c", 2, budget=50, sim_seconds=500.0)]
        quality = plan_quality(rows)
        assert list(quality) == ["c"]
        low, high = quality["c"]
        assert (low.budget, low.tests, high.budget, high.tests) == (10, 2, 50, 1)
        assert low.time_median == pytest.approx(1.2)
        assert low.time_worst == pytest.approx(1.3)
        assert low.energy_median == pytest.approx(1.1)
        assert low.energy_worst == pytest.approx(1.2)
        assert high.time_worst == pytest.approx(1.0)
