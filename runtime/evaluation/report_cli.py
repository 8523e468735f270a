"""``arcus harness report``'s arguments, apart from ``arcus.runtime.evaluation.report`` (its charts, verdicts and result
models take half a second to import) so that registering them costs nothing."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register"]


def register(kinds: Any) -> None:
    """Add ``arcus harness report``."""
    p = kinds.add_parser(
        "report",
        help="write one HTML page of a campaign's verdicts, scores, adaptation metrics and plan quality",
        description="Judge every test of RESULTS (a directory `arcus harness run` wrote) and write one "
        "self-contained HTML page with figures (embedded PNG) and a table of every test linking its recordings.",
    )
    p.add_argument("results", metavar="RESULTS_DIR", help="a campaign's results directory (holds results.jsonl)")
    p.add_argument("-o", "--out", metavar="HTML", help="the page to write (default RESULTS_DIR/report.html)")
    p.add_argument(
        "--json", action="store_true", help="print the verdicts and aggregates as JSON (the page only with -o)"
    )
    p.set_defaults(handler=_report)


def _report(args: argparse.Namespace) -> int:
    from arcus.runtime.evaluation.report import report_command

    return report_command(args)
