"""Verdicts as Lincoln Lab gave them: per test from its a, b, c (and d) rows, then campaign aggregates.

A test is the same mission and perturbations run at each level. From its rows:

- **error**: a run it needs (a or b, or the system judged) broke; reported apart, never counted as a verdict.
- **missing**: a run it needs has no row yet (the campaign is not finished); reported apart as well.
- **invalid**: a did not reach every task (the mission cannot be done even unperturbed), or b lost nothing
  (the perturbations did not hurt the reactive system, so they tell nothing about adaptation).
- **pass**: c reached as many tasks as a.
- **degraded**: b <= c < a, with the score c/a.
- **fail**: c < b.

The time verdict compares sim time when b and c both reached every task: pass if c's <= b's, degraded up to twice
b's, fail beyond (b finishing means b lost no task, so these are mostly invalid tests: the aggregates count time
verdicts over every test where both finished). Level d is judged against b the same way. Plan quality compares c
and d with o (level c given the true front) on the tests both finish: the ratio of sim time and of energy, per
learning budget, median and worst.

Everything here is a pure function of :class:`~arcus.runtime.evaluation.results.ResultRow` values.
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from arcus.runtime.evaluation.results import ResultRow

__all__ = [
    "KINDS",
    "PAPER_OBSTACLE",
    "SYSTEMS",
    "VERDICTS",
    "BudgetQuality",
    "CampaignSummary",
    "KindTally",
    "SystemVerdict",
    "TestVerdict",
    "judge",
    "judge_test",
    "latest_rows",
    "plan_quality",
    "summarise",
    "summary_json",
]

#: The systems judged against a and b: c (learned model, adaptive) and d (c with online learning).
SYSTEMS = ("c", "d")
#: The verdicts a valid test gets, in the order figures and tables show them.
VERDICTS = ("pass", "degraded", "fail")
#: The perturbation kinds the paper reports apart, and ``all``.
KINDS = ("all", "obstacle", "battery", "mixed")
#: The paper's obstacle campaign (SEAMS 2019, Lincoln Lab's evaluation of level c), in percent of valid tests.
PAPER_OBSTACLE = {"pass": 73.0, "degraded": 18.0, "fail": 9.0}
#: The time verdict's bound: slower than b by up to this factor is degraded, beyond it fail.
TIME_DEGRADED_FACTOR = 2.0

Validity = Literal["valid", "invalid", "error", "missing"]
Verdict = Literal["pass", "degraded", "fail", "invalid", "error", "missing"]
TimeVerdict = Literal["pass", "degraded", "fail", ""]


@dataclass(frozen=True)
class SystemVerdict:
    """How one system (c or d) did on one test.

    ``verdict`` is pass / degraded / fail on a valid test; ``invalid`` on an invalid one; ``error`` or
    ``missing`` when its own run (or one the test needs) broke or has not run. ``score`` is tasks reached over
    a's (None unless the test is valid and the run finished). ``time`` is the time verdict ("" when the system or
    b did not reach every task), ``time_ratio`` its sim time over b's.
    """

    level: str
    verdict: Verdict
    score: float | None = None
    time: TimeVerdict = ""
    time_ratio: float | None = None
    reason: str = ""


@dataclass(frozen=True)
class TestVerdict:
    """One test: whether it is valid (and why not), and the verdict of each system the campaign ran."""

    __test__ = False  # a verdict, not a pytest test class

    test: str
    validity: Validity
    reason: str  # why invalid, the error, or what is missing; "" when valid
    kind: str  # obstacle, battery, mixed, none: from the perturbed levels' rows
    severity: str
    budget: int
    power_model: int
    power_class: str
    systems: dict[str, SystemVerdict]  # "c", and "d" when the campaign ran it
    tasks_total: int = 0
    tasks: dict[str, int] = field(default_factory=dict)  # level -> tasks reached, for the levels that ran fine

    def verdict(self, level: str = "c") -> Verdict:
        """The verdict of ``level`` (``missing`` when the campaign did not run it)."""
        system = self.systems.get(level)
        return system.verdict if system is not None else "missing"


def latest_rows(rows: Iterable[ResultRow]) -> dict[str, dict[str, ResultRow]]:
    """Group rows by test, then level; a pair with several rows (a rerun of an error) keeps the last."""
    grouped: dict[str, dict[str, ResultRow]] = {}
    for row in rows:
        grouped.setdefault(row.test, {})[row.level] = row
    return grouped


def _finished(row: ResultRow) -> bool:
    return row.status == "ok" and row.tasks_total > 0 and row.tasks_reached >= row.tasks_total


def _describe(row: ResultRow) -> str:
    text = f"reached {row.tasks_reached} of {row.tasks_total} tasks"
    if row.outcome and row.outcome != "at-goal":
        text += f" ({row.outcome}" + (f": {row.reason})" if row.reason else ")")
    return text


def _time_verdict(system: ResultRow, b: ResultRow) -> tuple[TimeVerdict, float | None]:
    if not (_finished(system) and _finished(b)) or b.sim_seconds <= 0:
        return "", None
    ratio = system.sim_seconds / b.sim_seconds
    if ratio <= 1.0:
        return "pass", ratio
    if ratio <= TIME_DEGRADED_FACTOR:
        return "degraded", ratio
    return "fail", ratio


def _describe_test(levels: dict[str, ResultRow]) -> tuple[str, str, int, int, str, int]:
    """Kind, severity, budget, model, class and task count, from the perturbed levels first (a has none)."""
    ordered = [levels[x] for x in ("c", "b", "d", "o", "a") if x in levels]
    described = [r for r in ordered if r.status == "ok"] or ordered
    kind = next((r.perturbation_kind for r in described if r.perturbation_kind not in ("", "none")), "none")
    severity = next((r.severity for r in described if r.severity), "")
    budget = next((r.budget for r in described if r.budget), 0)
    model = next((r.power_model for r in described if r.power_model >= 0), -1)
    power_class = next((r.power_class for r in described if r.power_class), "")
    total = next((r.tasks_total for r in described if r.tasks_total), 0)
    return kind, severity, budget, model, power_class, total


def judge_test(test: str, levels: dict[str, ResultRow], systems: Sequence[str] = SYSTEMS) -> TestVerdict:
    """Judge one test from its rows by level (``systems`` lists the levels to judge; d only if it ran)."""
    kind, severity, budget, model, power_class, total = _describe_test(levels)
    tasks = {level: r.tasks_reached for level, r in levels.items() if r.status == "ok"}
    validity: Validity = "valid"
    reason = ""
    for level in ("a", "b"):
        row = levels.get(level)
        if row is None:
            validity, reason = "missing", f"no row for level {level}"
            break
        if row.status == "error":
            validity, reason = "error", f"level {level}: {row.error or 'the run broke'}"
            break
    if validity == "valid":
        a, b = levels["a"], levels["b"]
        if a.tasks_total <= 0 or a.tasks_reached < a.tasks_total:
            validity, reason = "invalid", f"a did not reach every task: {_describe(a)}"
        elif b.tasks_reached >= a.tasks_reached:
            validity, reason = "invalid", f"b lost nothing: {_describe(b)}"
    judged: dict[str, SystemVerdict] = {}
    for level in systems:
        judged[level] = _judge_system(level, levels, validity)
    return TestVerdict(
        test=test,
        validity=validity,
        reason=reason,
        kind=kind,
        severity=severity,
        budget=budget,
        power_model=model,
        power_class=power_class,
        systems=judged,
        tasks_total=total,
        tasks=tasks,
    )


def _judge_system(level: str, levels: dict[str, ResultRow], validity: Validity) -> SystemVerdict:
    row = levels.get(level)
    if validity in ("error", "missing"):
        return SystemVerdict(level, validity)
    if row is None:
        return SystemVerdict(level, "missing", reason=f"no row for level {level}")
    if row.status == "error":
        return SystemVerdict(level, "error", reason=row.error or "the run broke")
    time, ratio = _time_verdict(row, levels["b"])
    if validity == "invalid":
        return SystemVerdict(level, "invalid", time=time, time_ratio=ratio)
    a, b = levels["a"], levels["b"]
    score = row.tasks_reached / a.tasks_reached
    verdict: Verdict
    if row.tasks_reached >= a.tasks_reached:
        verdict, score = "pass", 1.0
    elif row.tasks_reached >= b.tasks_reached:
        verdict = "degraded"
    else:
        verdict = "fail"
    return SystemVerdict(level, verdict, score, time, ratio, _describe(row) if verdict != "pass" else "")


def judge(rows: Iterable[ResultRow]) -> list[TestVerdict]:
    """Judge every test of a campaign, in test-id order; d is judged when any test has a d row."""
    grouped = latest_rows(rows)
    ran = {level for levels in grouped.values() for level in levels}
    systems = [s for s in SYSTEMS if s in ran] or ["c"]
    return [judge_test(test, grouped[test], systems) for test in sorted(grouped)]


# --- aggregates ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KindTally:
    """The verdicts of one system over the valid tests of one perturbation kind, and its time verdicts.

    A time verdict needs b to reach every task, and then b lost no task and the test is invalid: so time verdicts
    are counted over every test of the kind where both finished, not over the valid ones only.
    """

    counts: dict[str, int]  # pass, degraded, fail
    time: dict[str, int]  # time verdicts on every test of the kind where b and the system finished (valid or not)
    errors: int  # valid tests whose run of this system broke (not counted)
    missing: int

    @property
    def judged(self) -> int:
        """Valid tests with a verdict for this system."""
        return sum(self.counts.values())

    def percent(self, verdict: str) -> float:
        """Share of ``verdict`` among the valid tests with a verdict, in percent (0 when there are none)."""
        return 100.0 * self.counts.get(verdict, 0) / self.judged if self.judged else 0.0

    def to_json(self) -> dict[str, Any]:
        """Counts, percentages and time verdicts as plain JSON."""
        return {
            "judged": self.judged,
            "counts": dict(self.counts),
            "percent": {v: round(self.percent(v), 1) for v in VERDICTS},
            "time": dict(self.time),
            "errors": self.errors,
            "missing": self.missing,
        }


@dataclass(frozen=True)
class CampaignSummary:
    """A campaign's aggregates: validity, then each system's verdicts by kind."""

    tests: int
    validity: dict[str, int]  # valid, invalid, error, missing
    kinds: dict[str, int]  # tests per kind
    invalid_reasons: dict[str, int]  # "a did not reach every task", "b lost nothing"
    errors: list[dict[str, str]]  # {test, level, cause}: every run that broke
    systems: dict[str, dict[str, KindTally]]  # level -> kind (all, obstacle, battery, mixed) -> tally


def summarise(verdicts: Sequence[TestVerdict], rows: Iterable[ResultRow] = ()) -> CampaignSummary:
    """Aggregate the verdicts; ``rows`` (optional) lists every broken run, even those no verdict needed."""
    validity = Counter(v.validity for v in verdicts)
    reasons = Counter(v.reason.split(":")[0] for v in verdicts if v.validity == "invalid")
    errors = [
        {"test": r.test, "level": r.level, "cause": r.error}
        for levels in latest_rows(rows).values()
        for r in levels.values()
        if r.status == "error"
    ]
    systems: dict[str, dict[str, KindTally]] = {}
    levels = sorted({level for v in verdicts for level in v.systems})
    for level in levels:
        by_kind: dict[str, KindTally] = {}
        for kind in KINDS:
            of_kind = [v for v in verdicts if kind in ("all", v.kind)]
            chosen = [v for v in of_kind if v.validity == "valid"]
            judged = [v.systems[level] for v in chosen if level in v.systems]
            counts: Counter[str] = Counter(s.verdict for s in judged if s.verdict in VERDICTS)
            # b finishing means b lost no task, which makes the test invalid: time verdicts come from every test
            # where both finished, valid or not.
            time: Counter[str] = Counter(v.systems[level].time for v in of_kind if level in v.systems)
            by_kind[kind] = KindTally(
                counts={x: counts.get(x, 0) for x in VERDICTS},
                time={x: time.get(x, 0) for x in VERDICTS},
                errors=sum(1 for s in judged if s.verdict == "error"),
                missing=sum(1 for s in judged if s.verdict == "missing") + len(chosen) - len(judged),
            )
        systems[level] = by_kind
    return CampaignSummary(
        tests=len(verdicts),
        validity={x: validity.get(x, 0) for x in ("valid", "invalid", "error", "missing")},
        kinds=dict(sorted(Counter(v.kind for v in verdicts).items())),
        invalid_reasons=dict(sorted(reasons.items())),
        errors=sorted(errors, key=lambda e: (e["test"], e["level"])),
        systems=systems,
    )


# --- plan quality against the oracle ---------------------------------------------------------------------


@dataclass(frozen=True)
class BudgetQuality:
    """A system's missions against o's at one learning budget, on the tests both finished.

    Ratios are the system's over o's: 1.0 is as good as perfect learning, above 1 worse. ``worst`` is the largest.
    """

    budget: int
    tests: int
    time_median: float
    time_worst: float
    energy_median: float | None  # None when no test had o's energy measured
    energy_worst: float | None
    time_ratios: tuple[float, ...] = ()
    energy_ratios: tuple[float, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The medians and worsts as plain JSON (ratios rounded to 4 places)."""

        def r(x: float | None) -> float | None:
            return None if x is None else round(x, 4)

        return {
            "budget": self.budget,
            "tests": self.tests,
            "time_median": r(self.time_median),
            "time_worst": r(self.time_worst),
            "energy_median": r(self.energy_median),
            "energy_worst": r(self.energy_worst),
        }


def plan_quality(rows: Iterable[ResultRow], systems: Sequence[str] = SYSTEMS) -> dict[str, list[BudgetQuality]]:
    """Sim time and energy of each system over o's, per budget, on the tests where both reached every task.

    Returns ``{level: [BudgetQuality, ...]}`` in budget order, for the systems with at least one such test.
    """
    grouped = latest_rows(rows)
    out: dict[str, list[BudgetQuality]] = {}
    for level in systems:
        time: dict[int, list[float]] = {}
        energy: dict[int, list[float]] = {}
        for levels in grouped.values():
            row, oracle = levels.get(level), levels.get("o")
            if row is None or oracle is None or not (_finished(row) and _finished(oracle)):
                continue
            if oracle.sim_seconds <= 0:
                continue
            time.setdefault(row.budget, []).append(row.sim_seconds / oracle.sim_seconds)
            if oracle.energy_mwh > 0:
                energy.setdefault(row.budget, []).append(row.energy_mwh / oracle.energy_mwh)
        if not time:
            continue
        out[level] = [
            BudgetQuality(
                budget=budget,
                tests=len(time[budget]),
                time_median=statistics.median(time[budget]),
                time_worst=max(time[budget]),
                energy_median=statistics.median(energy[budget]) if energy.get(budget) else None,
                energy_worst=max(energy[budget]) if energy.get(budget) else None,
                time_ratios=tuple(time[budget]),
                energy_ratios=tuple(energy.get(budget, ())),
            )
            for budget in sorted(time)
        ]
    return out


def summary_json(rows: Sequence[ResultRow]) -> dict[str, Any]:
    """Everything ``arcus harness report --json`` prints: per-test verdicts, aggregates, plan quality."""
    verdicts = judge(rows)
    summary = summarise(verdicts, rows)
    return {
        "tests": [
            {
                "test": v.test,
                "validity": v.validity,
                "reason": v.reason,
                "kind": v.kind,
                "severity": v.severity,
                "budget": v.budget,
                "power_model": v.power_model,
                "power_class": v.power_class,
                "tasks_total": v.tasks_total,
                "tasks": dict(sorted(v.tasks.items())),
                "systems": {
                    level: {
                        "verdict": s.verdict,
                        "score": None if s.score is None else round(s.score, 4),
                        "time": s.time,
                        "time_ratio": None if s.time_ratio is None else round(s.time_ratio, 4),
                        "reason": s.reason,
                    }
                    for level, s in v.systems.items()
                },
            }
            for v in verdicts
        ],
        "summary": {
            "tests": summary.tests,
            "validity": summary.validity,
            "kinds": summary.kinds,
            "invalid_reasons": summary.invalid_reasons,
            "errors": summary.errors,
            "systems": {
                level: {kind: tally.to_json() for kind, tally in by_kind.items()}
                for level, by_kind in summary.systems.items()
            },
        },
        "plan_quality": {level: [q.to_json() for q in qs] for level, qs in plan_quality(rows).items()},
        "paper": {"obstacle": PAPER_OBSTACLE},
    }
