"""``arcus --help`` stays fast: the harness subcommands load matplotlib and jinja2 only when a report is written."""

from __future__ import annotations

import subprocess
import sys


def test_parser_and_verdicts_load_no_plotting_or_templating() -> None:
    """Building the whole parser and judging rows in a fresh interpreter never imports matplotlib or jinja2."""
    code = (
        "import sys\n"
        "from arcus.runtime.cli.main import build_parser\n"
        "import arcus.runtime.evaluation.verdicts, arcus.runtime.evaluation.generate, arcus.runtime.evaluation.report\n"
        "build_parser()\n"
        "print(sorted(m for m in ('matplotlib', 'jinja2') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
