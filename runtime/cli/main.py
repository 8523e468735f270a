"""The ``arcus`` command: one subcommand per job, each registered by the module that owns it.

Exit codes (also in ``arcus --help`` and the README): 0 when the job ran to an outcome (a mission that runs out of
battery still ran; bare ``arcus`` prints help), 1 on an internal fault, 2 on bad input or usage (one line naming the
file and field, or the subcommand's usage), 3 when ``arcus regress`` or ``rerun`` finds a decision that differs from
the recording, 4 when a recording is cut short (``info``, ``replay``, ``regress``, ``rerun``), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import importlib
import os
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from arcus.runtime.errors import ArcusError, DamagedRecording, InputError

__all__ = [
    "EXIT_CUT_SHORT",
    "EXIT_DIFFERENT",
    "EXIT_FAULT",
    "EXIT_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "main",
    "register_modules",
    "requested_words",
    "version",
]

EXIT_OK = 0
EXIT_FAULT = 1
EXIT_INPUT = 2
EXIT_DIFFERENT = 3
EXIT_CUT_SHORT = 4
EXIT_INTERRUPTED = 130

EPILOG = """\
exit codes:
  0    the job ran to an outcome (a mission that runs out of battery still ran)
  1    internal fault (a component or the simulator broke)
  2    bad input or usage: one line naming the file and field, or the subcommand's usage
  3    arcus regress, rerun: a decision differs from the recorded one
  4    info, replay, regress, rerun: the recording is cut short or damaged (what it holds was used)
  130  interrupted (Ctrl-C, SIGTERM); a run's recording is still finished

Run `arcus COMMAND --help` for a command's arguments."""

#: Modules that add subcommands. Each has ``register(subparsers)`` and keeps heavy imports inside its handlers,
#: so ``arcus --help`` stays fast.
COMMAND_MODULES = (
    "arcus.runtime.cli.commands",
    "arcus.runtime.cli.component_command",
    "arcus.recordings.cli",
    "arcus.runtime.cp1ta.cli",
    "arcus.runtime.harness.cli",
    "arcus.runtime.evaluation.commands",
    "arcus.runtime.learning.cli",
    "arcus.runtime.planning.cli",
)

#: The module that adds each subcommand: ``arcus COMMAND`` imports and registers only that one (``arcus learn``
#: does not pay for the harness's result models), ``arcus`` alone, ``--help`` or an unknown command all of them.
#: ``tests/unit/spine/test_cli.py`` checks this against what the modules register.
COMMANDS = {
    **dict.fromkeys(("run", "daemon", "sim", "regress", "rerun", "replay"), "arcus.runtime.cli.commands"),
    **dict.fromkeys(("info", "cat", "layout"), "arcus.recordings.cli"),
    "component": "arcus.runtime.cli.component_command",
    "serve-cp1": "arcus.runtime.cp1ta.cli",
    "perturb": "arcus.runtime.harness.cli",
    "harness": "arcus.runtime.evaluation.commands",
    **dict.fromkeys(("learn", "pareto", "predict", "models"), "arcus.runtime.learning.cli"),
    "plan": "arcus.runtime.planning.cli",
}

Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def version() -> str:
    """The installed distribution's version (``"unknown"`` in a source tree that was never installed)."""
    from importlib import metadata

    try:
        return metadata.version("arcus")
    except metadata.PackageNotFoundError:  # running from a source tree that was never installed
        return "unknown"


class _VersionAction(argparse.Action):
    """``--version``: looks the version up only when asked (``importlib.metadata`` takes 60 ms to import)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        print(f"arcus {version()}")
        parser.exit()


def _verbosity_args(parser: argparse.ArgumentParser, default: object) -> None:
    group = parser.add_argument_group("terminal output")
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=default,
        help="show more log events on stderr: -v info, -vv debug (log files always get every level)",
    )
    group.add_argument("-q", "--quiet", action="count", default=default, help="show fewer: errors only")
    group.add_argument(
        "--color",
        action=argparse.BooleanOptionalAction,
        default=None if default == 0 else argparse.SUPPRESS,
        help="colour on the terminal (default: on a terminal, unless NO_COLOR is set)",
    )


_requested: list[str] = []


def requested_words() -> list[str]:
    """The words (not flags) of the command line being parsed: a command module may register only what they name."""
    return list(_requested)


def _command_module(argv: Sequence[str]) -> str | None:
    """The module owning the command ``argv`` names (its first word that is not a flag), or None."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return COMMANDS.get(word) if word is not None else None


def register_modules(sub: Any, names: Iterable[str]) -> None:
    """Let each module of ``names`` add its subcommands to ``sub`` (``register(sub)``); a module that is not there
    adds none, while one that is there and fails to import raises."""
    for name in names:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """Return the parser with every registered subcommand, or only the one ``argv`` names (see :data:`COMMANDS`)."""
    parser = _Parser(
        prog="arcus",
        description="Arcus self-adaptation runtime",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction, help="print the version")
    _verbosity_args(parser, 0)
    sub = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=_Parser, title="commands", help="one of:"
    )
    only = _command_module(argv) if argv is not None else None
    _requested[:] = [a for a in argv if not a.startswith("-")] if argv is not None else []
    register_modules(sub, (only,) if only else COMMAND_MODULES)
    for command in sub.choices.values():
        _every_command_takes_the_flags(command)
    return parser


def _every_command_takes_the_flags(command: argparse.ArgumentParser) -> None:
    """The same flags after the subcommand, at any depth (``arcus run -v``, ``arcus harness report -q``);
    SUPPRESS keeps the top-level value when absent."""
    _verbosity_args(command, argparse.SUPPRESS)
    for action in command._actions:
        if isinstance(action, argparse._SubParsersAction):
            for nested in action.choices.values():
                _every_command_takes_the_flags(nested)


def _subparser(parser: argparse.ArgumentParser, command: str | None) -> argparse.ArgumentParser:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            found: argparse.ArgumentParser = action.choices[command]
            return found
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``arcus`` command and return its exit code."""
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
    args, extra = parser.parse_known_args(argv)
    if args.command is None:
        if extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        parser.print_help()
        return EXIT_OK
    if extra:  # argparse blames the top-level parser; the user needs the subcommand's usage
        _subparser(parser, args.command).error(f"unrecognized arguments: {' '.join(extra)}")
    from arcus.runtime.verbosity import set_color, set_verbosity

    # kill -USR1 PID: a running command writes every thread's stack to its stderr and goes on (what a stuck one does).
    with contextlib.suppress(OSError, ValueError, RuntimeError):  # a stderr with no file under it (a test's capture)
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    set_verbosity(args.verbose - args.quiet)
    set_color(args.color)
    handler: Handler = args.handler
    try:
        return handler(args)
    except InputError as exc:
        print(f"arcus: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except DamagedRecording as exc:
        print(f"arcus: {exc}", file=sys.stderr)
        return EXIT_CUT_SHORT
    except ArcusError as exc:
        print(f"arcus: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAULT
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader closed the pipe (``arcus predict ... | head``): stop quietly, as other command-line tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
