"""The ``arcus`` command: one subcommand per job, each registered by the module that owns it.

Exit codes: 0 when the job ran to an outcome (a mission that runs out of battery still ran), 2 on bad input
(one line naming the file and field), 1 on an internal fault.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence

from runtime.errors import ArcusError, InputError

__all__ = ["EXIT_FAULT", "EXIT_INPUT", "EXIT_OK", "main"]

EXIT_OK = 0
EXIT_FAULT = 1
EXIT_INPUT = 2

#: Modules that add subcommands. Each has ``register(subparsers)`` and keeps heavy imports inside its handlers,
#: so ``arcus --help`` stays fast.
COMMAND_MODULES = (
    "runtime.commands",
    "runtime.harness.cli",
    "runtime.learning.cli",
    "runtime.planning.cli",
)

Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the parser with every registered subcommand."""
    parser = _Parser(prog="arcus", description="Arcus self-adaptation runtime")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``arcus`` command and return its exit code."""
    args = build_parser().parse_args(argv)
    handler: Handler = args.handler
    try:
        return handler(args)
    except InputError as exc:
        print(f"arcus: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except ArcusError as exc:
        print(f"arcus: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAULT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader closed the pipe (``arcus predict ... | head``): stop quietly, as other command-line tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
