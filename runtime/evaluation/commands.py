"""``arcus harness``: evaluate as Lincoln Lab did: generate RoboTest specs, run campaigns, report verdicts.

Each subcommand lives in the module that owns it (``generate``, ``campaign``, ``report``), registered here the way
``arcus.runtime.cli.main`` registers commands: ``register(subparsers)`` with heavy imports inside the handler.
"""

from __future__ import annotations

from typing import Any

__all__ = ["register"]

#: The module that adds each ``arcus harness`` subcommand, in the order ``arcus harness --help`` lists them.
SUBCOMMANDS = {
    "generate": "arcus.runtime.evaluation.generate",
    "run": "arcus.runtime.evaluation.campaign_cli",
    "report": "arcus.runtime.evaluation.report_cli",
}
SUBCOMMAND_MODULES = tuple(SUBCOMMANDS.values())


def register(sub: Any) -> None:
    """Add ``arcus harness`` and its subcommands: only the one the command line names (``arcus harness report``
    does not import the campaign's modules), or all of them to list them."""
    from arcus.runtime.cli.main import register_modules, requested_words

    p = sub.add_parser("harness", help="generate RoboTest specs, run a/b/c/d/o campaigns, report verdicts")
    kinds = p.add_subparsers(dest="harness_command", metavar="SUBCOMMAND", required=True, help="one of:")
    words = requested_words()
    named = words[1] if len(words) > 1 and words[0] == "harness" else None
    register_modules(kinds, (SUBCOMMANDS[named],) if named in SUBCOMMANDS else SUBCOMMAND_MODULES)
