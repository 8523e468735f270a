"""``arcus harness report``: one HTML page of a campaign's verdicts, scores, adaptation metrics and plan quality.

The page is a jinja2 template (``runtime/data/harness/report.html.j2``) filled from the rows of ``results.jsonl``
through :mod:`arcus.runtime.evaluation.verdicts`. Its figures (:mod:`arcus.runtime.evaluation.report_figures`) are
drawn with matplotlib's Agg backend and embedded in the page as base64 PNG (``data:`` URIs), so the page is one
self-contained file that can be mailed or attached to an issue; only the recordings it links stay beside it, linked
relative to where the page is written.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.report_figures import Chart, draw_charts
from arcus.runtime.evaluation.results import LEVELS, MANIFEST, RESULTS, ResultRow, read_rows
from arcus.runtime.evaluation.verdicts import (
    KINDS,
    PAPER_OBSTACLE,
    VERDICTS,
    BudgetQuality,
    CampaignSummary,
    TestVerdict,
    judge,
    latest_rows,
    plan_quality,
    summarise,
    summary_json,
)

__all__ = ["Chart", "load_results", "render_report", "report_command", "write_report"]

TEMPLATE = "report.html.j2"


def load_results(results_dir: Path) -> list[ResultRow]:
    """The rows of a results directory.

    Raises:
        InputError: when the directory does not exist or holds no result rows, or a row is malformed.
    """
    if not results_dir.is_dir():
        raise InputError(str(results_dir), "", "no such results directory")
    try:
        rows = read_rows(results_dir)
    except InputError as exc:  # pydantic's reasons span lines: the user gets one
        raise InputError(exc.source, exc.field, _one_line(exc.message)) from None
    if not rows:
        raise InputError(str(results_dir), "", f"no results ({RESULTS} is missing or empty): run `arcus harness run`")
    return rows


def _one_line(text: str) -> str:
    lines = [x.strip() for x in text.splitlines() if x.strip() and not x.strip().startswith("For further information")]
    return "; ".join(lines)


def report_command(args: argparse.Namespace) -> int:
    """``arcus harness report``'s handler (registered by ``arcus.runtime.evaluation.report_cli``)."""
    results_dir = Path(args.results)
    rows = load_results(results_dir)
    if args.json:  # for scripts: the page only when asked for with -o
        if args.out:
            write_report(rows, results_dir, Path(args.out))
        print(json.dumps(summary_json(rows) | {"report": args.out or ""}, indent=2))
    else:
        out = Path(args.out) if args.out else results_dir / "report.html"
        write_report(rows, results_dir, out)
        summary = summarise(judge(rows), rows)
        c = summary.systems.get("c", {}).get("all")
        counts = ", ".join(f"{c.counts[v]} {v}" for v in VERDICTS) if c is not None else "no c runs"
        print(
            f"{out}: {summary.tests} tests, {summary.validity['valid']} valid (c: {counts}), "
            f"{summary.validity['invalid']} invalid, {len(summary.errors)} broken runs"
        )
    return 0


def write_report(rows: Sequence[ResultRow], results_dir: Path, out: Path) -> Path:
    """Render the page for ``rows`` and write it to ``out`` (its folder created if missing).

    Raises:
        InputError: when ``out`` is a directory.
    """
    if out.is_dir():
        raise InputError(str(out), "", "is a directory; give the page's file name (-o DIR/report.html)")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render_report(rows, results_dir, out.parent), encoding="utf-8")
    return out


def render_report(rows: Sequence[ResultRow], results_dir: Path, page_dir: Path) -> str:
    """The page's HTML; recording links are relative to ``page_dir``, the folder the page goes to."""
    import jinja2

    verdicts = judge(rows)
    summary = summarise(verdicts, rows)
    quality = plan_quality(rows)
    grouped = latest_rows(rows)
    levels = [x for x in LEVELS if any(x in g for g in grouped.values())]
    systems = [s for s in ("c", "d") if s in levels] or ["c"]
    charts, missing = draw_charts(verdicts, summary, quality, grouped, levels)
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("arcus.runtime", "data/harness"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    template = env.get_template(TEMPLATE)
    return template.render(
        title=str(results_dir),
        n_rows=len(rows),
        versions=sorted({r.arcus_version for r in rows if r.arcus_version}),
        seeds=sorted({r.seed for r in rows}),
        when=_when(results_dir, rows),
        summary=summary,
        paper=PAPER_OBSTACLE,
        paper_beside=_has_obstacle_campaign(summary),
        aggregates=_aggregates(summary),
        errors=summary.errors,
        figures=charts,
        missing_figures=missing,
        quality=[_quality_row(level, q) for level, qs in quality.items() for q in qs],
        levels=levels,
        systems=systems,
        tests=[
            _test_row(
                k,
                v,
                levels_rows=grouped[v.test],
                levels=levels,
                systems=systems,
                results_dir=results_dir,
                page_dir=page_dir,
            )
            for k, v in enumerate(verdicts, 1)
        ],
    )


def _has_obstacle_campaign(summary: CampaignSummary) -> bool:
    """Whether the campaign judged obstacle-only tests, the kind of the paper's row (Lincoln Lab's campaign)."""
    return any(by_kind["obstacle"].judged for by_kind in summary.systems.values())


def _when(results_dir: Path, rows: Sequence[ResultRow]) -> dict[str, str]:
    """When the campaign ran: the day its manifest was written and its last row, the wall time between (what a
    reader waited, resumed runs included), and the sum of the runs' own wall times (one worker's worth)."""
    from datetime import UTC, datetime

    def day(path: Path) -> str:
        return datetime.fromtimestamp(path.stat().st_mtime, UTC).strftime("%Y-%m-%d %H:%M UTC") if path.exists() else ""

    manifest, results = results_dir / MANIFEST, results_dir / RESULTS
    span = results.stat().st_mtime - manifest.stat().st_mtime if manifest.exists() and results.exists() else None
    return {
        "started": day(manifest),
        "last_row": day(results),
        "wall": _duration(span) if span is not None and span >= 0 else "",
        "run_wall": _duration(sum(r.wall_seconds for r in rows)),
    }


def _duration(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}"


def _aggregates(summary: CampaignSummary) -> list[dict[str, Any]]:
    out = []
    for level, by_kind in summary.systems.items():
        for kind in KINDS:
            tally = by_kind[kind]
            if kind != "all" and not summary.kinds.get(kind):
                continue
            out.append(
                {
                    "level": level,
                    "kind": kind,
                    "judged": tally.judged,
                    "counts": tally.counts,
                    "percent": {v: tally.percent(v) for v in VERDICTS},
                    "time": tally.time,
                    "errors": tally.errors,
                }
            )
    return out


def _quality_row(level: str, q: BudgetQuality) -> dict[str, Any]:
    def f(x: float | None) -> str:
        return "—" if x is None else f"{x:.3f}"

    return {
        "level": level,
        "budget": q.budget,
        "tests": q.tests,
        "time_median": f(q.time_median),
        "time_worst": f(q.time_worst),
        "energy_median": f(q.energy_median),
        "energy_worst": f(q.energy_worst),
    }


def _test_row(
    index: int,
    v: TestVerdict,
    *,
    levels_rows: dict[str, ResultRow],
    levels: Sequence[str],
    systems: Sequence[str],
    results_dir: Path,
    page_dir: Path,
) -> dict[str, Any]:
    tasks = []
    recordings = []
    for level in levels:
        row = levels_rows.get(level)
        if row is None:
            tasks.append({"text": "—", "class": "missing"})
            continue
        if row.status == "error":
            tasks.append({"text": "err", "class": "error"})
        else:
            short = row.tasks_reached < row.tasks_total
            tasks.append({"text": str(row.tasks_reached), "class": "short" if short else ""})
        if row.recording and (results_dir / row.recording).is_file():
            href = Path(os.path.relpath(results_dir / row.recording, page_dir)).as_posix()
            recordings.append({"level": level, "href": href, "title": row.recording})
        else:
            why = row.error if row.status == "error" else f"no recording ({row.recording or 'none written'})"
            recordings.append({"level": level, "href": "", "title": why})
    judged = [v.systems.get(s) for s in systems]
    return {
        "index": index,
        "test": v.test,
        "kind": v.kind,
        "severity": v.severity,
        "budget": v.budget,
        "model": f"{v.power_model} {v.power_class}".strip(),
        "tasks_total": v.tasks_total,
        "tasks": tasks,
        "systems": [
            {"verdict": s.verdict, "score": s.score, "time": s.time, "time_ratio": s.time_ratio}
            if s is not None
            else {"verdict": "missing", "score": None, "time": "", "time_ratio": None}
            for s in judged
        ],
        "reason": _why(v, levels_rows, systems),
        "recordings": recordings,
    }


def _why(v: TestVerdict, levels_rows: dict[str, ResultRow], systems: Sequence[str]) -> str:
    """Why the test is invalid or an error, then why each level that lost tasks (or broke) lost them: its outcome
    and reason as the run ended (``b: other-outcome: instruction failed: obstacle-ahead``), levels that ended alike
    on one line; a judged system that fell short without losing a task (too slow) by its verdict."""
    lines = [v.reason] if v.reason else []
    ends: dict[str, list[str]] = {}
    for level in LEVELS:
        row = levels_rows.get(level)
        if row is None:
            continue
        if row.status == "error":
            text = row.error
        elif row.tasks_reached < row.tasks_total:
            text = ": ".join(x for x in (row.outcome, row.reason) if x) or "tasks lost"
        elif level in systems and v.validity == "valid" and (judged := v.systems.get(level)) is not None:
            if judged.verdict == "pass":
                continue
            text = f"{judged.verdict} on time"
        else:
            continue
        ends.setdefault(text, []).append(level)
    lines += [f"{', '.join(names)}: {text}" for text, names in ends.items()]
    return "; ".join(lines)
