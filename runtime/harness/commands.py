"""``arcus harness``: evaluate as Lincoln Lab did: generate RoboTest specs, run campaigns, report verdicts.

Each subcommand lives in the module that owns it (``generate``, ``campaign``, ``report``), registered here the way
``runtime.cli`` registers commands: ``register(subparsers)`` with heavy imports inside the handler.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["register"]

#: The modules that add ``arcus harness`` subcommands, in the order ``arcus harness --help`` lists them.
SUBCOMMAND_MODULES = (
    "runtime.harness.generate",
    "runtime.harness.campaign",
    "runtime.harness.report",
)


def register(sub: Any) -> None:
    """Add ``arcus harness`` and its subcommands."""
    p = sub.add_parser("harness", help="generate RoboTest specs, run a/b/c/d/o campaigns, report verdicts")
    kinds = p.add_subparsers(dest="harness_command", metavar="SUBCOMMAND", required=True, help="one of:")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(kinds)
