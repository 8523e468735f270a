"""The commands that read a recording: ``arcus regress``, ``rerun`` and ``replay``, and how they read one.

:func:`read_arcus` reads an Arcus recording of any schema version (a damaged one as far as it goes); within
:func:`damage_explains`, a damaged recording that fails a check is damaged (exit 4), not bad input (exit 2), and
:func:`cut_note` says where it stops being readable. ``regress`` and ``rerun`` exit 3 on a decision that differs.
``commands.py`` registers these with the spine's other subcommands.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from typing import Any

from arcus.runtime.cli.argtypes import finite_float
from arcus.runtime.cli.options import command_settings, network_args, run_main_task, zenoh_settings
from arcus.runtime.errors import InputError

__all__ = [
    "EXIT_CUT_SHORT",
    "EXIT_DIFFERENT",
    "add_regress",
    "add_replay",
    "add_rerun",
    "cut_note",
    "damage_explains",
    "read_arcus",
]

#: Exit codes of regress and rerun: a decision differs; the recording was cut short (what it holds was compared).
EXIT_DIFFERENT = 3
EXIT_CUT_SHORT = 4

_RECORDING_HELP = "an arcus run recording (.mcap)"
_REGRESS_HELP = (
    "replay a recording's inputs through the loop (no robot) and diff every decision; "
    "exit 3 on a difference, 4 if the file is cut short"
)
_RERUN_HELP = (
    "re-execute a recorded run with the robot (spec, seed, settings, models from the file) in lockstep "
    "and diff the new run against the old; exit 3 on a difference"
)


def add_regress(sub: Any) -> None:
    """Add ``arcus regress``."""
    p = sub.add_parser("regress", help=_REGRESS_HELP)
    p.add_argument("recording", help=_RECORDING_HELP)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--tolerance", type=finite_float, default=0.0, help="relative tolerance on floats (default 0: exact)"
    )
    p.add_argument("--robot", help="a fleet's recording: this robot's decisions only (default: every robot's)")
    p.set_defaults(handler=_regress)


def add_rerun(sub: Any) -> None:
    """Add ``arcus rerun``."""
    p = sub.add_parser("rerun", help=_RERUN_HELP)
    p.add_argument("recording", help=_RECORDING_HELP)
    p.add_argument("--out", help="folder for the new recording (default: runs/)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--tolerance",
        type=finite_float,
        default=0.0,
        help="relative tolerance on floats, decisions and telemetry (default 0: exact, for the same machine)",
    )
    p.set_defaults(handler=_rerun)


_TOPICS_HELP = (
    "glob over the topics to replay: keys ('*/sim/*') or the file's ('/sim/*'); repeat to add more "
    "(default: every topic)"
)


def add_replay(sub: Any) -> None:
    """Add ``arcus replay``."""
    p = sub.add_parser(
        "replay",
        help="re-publish a recording onto the bus, with controls: space pauses, -> steps, up/down change the rate",
    )
    p.add_argument("recording", help="an MCAP file written by arcus run")
    network_args(p, run_help="run id to publish under (default: the recorded run id with -replay)")
    p.add_argument("--rate", type=finite_float, default=1.0, help="speed-up over recorded sim timing; 0 = flat out")
    p.add_argument("--start", type=finite_float, default=0.0, help="sim second to start from")
    p.add_argument("--until", type=finite_float, help="sim second to stop at")
    p.add_argument("--topics", action="append", metavar="GLOB", help=_TOPICS_HELP)
    p.add_argument("--loop", action="store_true", help="start again at the end")
    p.add_argument(
        "--paused",
        action="store_true",
        help="start paused: space or Enter on a terminal, or a resume on the bus (replay/control), starts it",
    )
    p.add_argument("--same-run", action="store_true", help="publish under the recorded run id")
    p.set_defaults(handler=_replay)


def read_arcus(path: str) -> Any:
    """Read an Arcus recording, of any schema version (a damaged one as far as it goes).

    Raises:
        InputError: not MCAP, or no arcus metadata (exit 2, one line).
    """
    from arcus.recordings.mcap_recorder import read_recording
    from arcus.recordings.regress import arcus_metadata
    from arcus.runtime.errors import RecordingError

    try:
        recording = read_recording(path)
    except RecordingError as exc:
        raise InputError(path, "", str(exc)) from None
    with damage_explains(recording, path):
        arcus_metadata(recording, path)
    return recording


@contextlib.contextmanager
def damage_explains(recording: Any, path: str) -> Any:
    """Within: a recording that is damaged and fails a check is damaged (exit 4), not bad input (exit 2)."""
    from arcus.runtime.errors import DamagedRecording

    try:
        yield
    except (InputError, ValueError, KeyError) as exc:
        if recording.damage:
            raise DamagedRecording(f"{cut_note(recording, path)}; then: {_one_line(exc)}") from None
        if isinstance(exc, InputError):
            raise
        # What Arcus wrote does not parse: damage no CRC could show (a file without the data-section CRC).
        why = "its CRCs pass"
        if recording.data_crc is False:
            why = "it carries no data-section CRC (recorded before issue 22)"
        raise DamagedRecording(f"{path} is damaged: {_one_line(exc)} ({why})") from None


def _one_line(exc: BaseException) -> str:
    from pydantic import ValidationError

    if isinstance(exc, ValidationError):
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        return f"{where + ': ' if where else ''}{first['msg']}"
    return " ".join(str(exc).split())[:300]


def _open_run(path: str) -> tuple[Any, Any, Any]:
    """Read an arcus run recording of this schema version: (recording, map, settings).

    Raises:
        InputError: not MCAP, no arcus metadata, another schema version, no map (exit 2, one line).
    """
    from arcus.recordings.regress import check_version
    from arcus.runtime.domain.envmap import parse_map
    from arcus.runtime.settings import ArcusSettings

    recording = read_arcus(path)
    with damage_explains(recording, path):
        check_version(recording, path)
        if "map.json" not in recording.attachments:
            raise InputError(path, "attachments", "no map.json: not an arcus run recording")
        env = parse_map(json.loads(recording.attachments["map.json"]), f"{path}: map.json")
        settings = ArcusSettings.model_validate_json(recording.metadata["arcus"].get("settings", "{}"))
    return recording, env, settings


_UNCHECKED = (
    "note: this recording carries no data-section CRC (recorded before issue 22): its chunks passed their CRCs, but "
    "damage to its metadata (settings, spec) cannot be ruled out"
)


def cut_note(recording: Any, path: str) -> str:
    """One line saying where a damaged or cut recording stops being readable."""
    times = [m.log_time_ns for m in recording.messages]
    end = max(times) / 1e9 if times else 0.0
    if recording.damage:
        first = recording.damage[0].render()
        more = f" and {len(recording.damage) - 1} more damaged parts" if len(recording.damage) > 1 else ""
        return f"{path} is damaged: {first}{more}; what it holds was used, up to sim {end:.1f} s"
    return f"{path} is cut short: it stops at sim {end:.1f} s (the rest is missing or damaged)"


def _regress(args: argparse.Namespace) -> int:
    from arcus.recordings.regress import regress, robots_of

    if args.tolerance < 0:
        raise InputError("arguments", "--tolerance", "must be 0 (exact) or more")
    from arcus.runtime.logs import configure_logging

    configure_logging(quiet=True)
    recording, env, settings = _open_run(args.recording)
    robots = robots_of(recording)
    if args.robot is not None and args.robot not in robots:
        raise InputError(args.recording, "--robot", f"{args.robot!r} is not in it (it holds {', '.join(robots)})")
    fleet = len(robots) > 1
    with damage_explains(recording, args.recording):
        reports = {
            r: regress(recording, env, settings, tolerance=args.tolerance, robot_id=r if fleet else None)
            for r in ([args.robot] if args.robot else robots)
        }
    if args.json:
        print(
            json.dumps(
                {r: x.to_json() for r, x in reports.items()} if fleet else reports[robots[0]].to_json(), indent=2
            )
        )
    else:
        for robot, report in reports.items():
            if fleet:
                print(f"== {robot}")
            for key, count in report.compared.items():
                print(f"{count:>7}  {key}")
            if report.cut_at_s is not None:
                print(cut_note(recording, args.recording))
            print(report.difference.render() if report.difference else "reproduced every recorded decision")
    differs = any(r.difference is not None for r in reports.values())
    return _exit_code(
        recording, args.recording, differs=differs, cut=any(r.cut_at_s is not None for r in reports.values())
    )


def _rerun(args: argparse.Namespace) -> int:
    from arcus.recordings.regress import robots_of
    from arcus.runtime.cli.rerun import rerun
    from arcus.runtime.logs import configure_logging

    if args.tolerance < 0:
        raise InputError("arguments", "--tolerance", "must be 0 (exact) or more")
    recording, env, settings = _open_run(args.recording)
    fleet = len(robots_of(recording)) > 1  # a fleet's: the whole fleet again, each robot diffed (as regress tells)
    if not recording.complete:
        print(cut_note(recording, args.recording), file=sys.stderr)
    if not fleet and recording.metadata["arcus"].get("timing", "lockstep") != "lockstep":
        print(f"{args.recording} was recorded in free timing: a lockstep rerun may decide otherwise", file=sys.stderr)
    configure_logging(quiet=True)
    runs: Any
    with damage_explains(recording, args.recording):
        if fleet:
            from arcus.runtime.cli.fleet_rerun import rerun_fleet

            runs = rerun_fleet(recording, env, settings, out_dir=args.out, tolerance=args.tolerance)
        else:
            runs = rerun(recording, env, settings, out_dir=args.out, tolerance=args.tolerance)
        result: Any = run_main_task(runs)
    if result is None:
        print("arcus: rerun interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(result.render())
    return _exit_code(recording, args.recording, differs=not result.ok, cut=not recording.complete)


def _exit_code(recording: Any, path: str, *, differs: bool, cut: bool) -> int:
    """regress's and rerun's exit code: 4 for a damaged recording (with a note if a decision ``differs``), 3 if one
    ``differs`` (with a note if nothing could rule out damage), 4 if the recording was ``cut`` short, else 0."""
    if recording.damage:  # a difference in a damaged file is no evidence against the loop
        if differs:
            print(f"{cut_note(recording, path)}: the difference may come from the damage", file=sys.stderr)
        return EXIT_CUT_SHORT
    if differs:
        if recording.data_crc is False:
            print(_UNCHECKED, file=sys.stderr)
        return EXIT_DIFFERENT
    return EXIT_CUT_SHORT if cut else 0


#: How long ``replay --same-run`` looks for a session of the run that would receive it.
_SAME_RUN_WAIT_S = 3.0
_NOBODY = (
    "no session of run {run} subscribes to it: a secured run's hub admits no replay (re-publishing the robot's and the "
    "daemon's keys would be forging them), and no open session of that run is listening; replay under a run id of "
    "its own (without --same-run)"
)


def _replay(args: argparse.Namespace) -> int:
    import asyncio

    from arcus.recordings.playback import CONTROL_KEY, KeyboardControls, PlaybackControl, control_handler
    from arcus.recordings.replay import ReplayOptions, check_plan, plan_replay, replay
    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.messages import Keys

    if args.rate < 0:
        raise InputError("arguments", "--rate", "must be 0 (flat out) or more")
    settings = command_settings(args)
    recording = read_arcus(args.recording)
    topics = tuple(args.topics or ("*",))
    options = ReplayOptions(args.rate, args.start, args.until, topics, args.loop, args.same_run)
    old_run = recording.metadata.get("arcus", {}).get("run_id", "replay")
    keys = Keys(old_run if args.same_run else (args.run or f"{old_run}-replay"), args.robot or settings.robot)
    plan = plan_replay(recording, options, None if args.same_run else keys)
    check_plan(recording, options, plan, args.recording)
    network = zenoh_settings(args, settings, client=True)
    control = PlaybackControl(args.rate, paused=args.paused)
    control.load([t for t, _, _ in plan])  # so the first status query already says how many
    terminal = sys.stderr.isatty() and sys.stdin.isatty()

    async def main() -> int:
        async with (
            ZenohBus(keys, network) as bus,
            bus.serve(bus.keys.key(*CONTROL_KEY), control_handler(control)),  # type: ignore[arg-type]
        ):
            print(
                f"replaying {len(plan)} messages under run {keys.run_id}; control: {bus.keys.key(*CONTROL_KEY)}"
                + (" (paused)" if args.paused else ""),
                file=sys.stderr,
                flush=True,
            )
            await asyncio.sleep(0.5)  # let subscribers on the network see this session
            if args.same_run and not await bus.has_subscribers(keys.key("sim", "clock"), _SAME_RUN_WAIT_S):
                raise InputError("--same-run", "", _NOBODY.format(run=keys.run_id))
            with contextlib.ExitStack() as stack:
                progress = None
                if terminal:
                    stack.enter_context(KeyboardControls(control))
                    progress = stack.enter_context(_progress_line(control))
                elif args.paused and not sys.stdin.closed:
                    loop = asyncio.get_running_loop()

                    def resume_on_input() -> None:
                        loop.remove_reader(sys.stdin)
                        control.resume()

                    with contextlib.suppress(OSError, ValueError, NotImplementedError):
                        loop.add_reader(sys.stdin, resume_on_input)
                sent = await replay(plan, bus.publish_raw, options, control=control, on_progress=progress)
            await asyncio.sleep(0.2)
            return sent

    sent = run_main_task(main())
    print(f"replayed {sent or control.sent} messages under run {keys.run_id}")
    if not recording.complete:
        print(cut_note(recording, args.recording), file=sys.stderr)
        return EXIT_CUT_SHORT
    return 0


@contextlib.contextmanager
def _progress_line(control: Any) -> Any:
    """On a terminal: the replay's progress line (rich's live display), redrawn a few times a second."""
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    with Live(Text(control.render()), console=Console(stderr=True), refresh_per_second=5, transient=False) as live:
        yield lambda c: live.update(Text(c.render()))
        live.update(Text(control.render()))
