"""The inspecting subcommands: ``info`` (what a recording holds, from its summary), ``cat`` (its messages as JSON
lines) and ``layout`` (the Foxglove layout that fits every recording and the live view).

They import only the mcap reader (``arcus.recordings.mcap_inspect``) and the standard library, so each answers in
about a tenth of a second; ``info`` reads a damaged file the slow way (``arcus.recordings.mcap_recorder``), which says
how far it goes.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from arcus.runtime.errors import InputError

__all__ = ["LAYOUT_NAME", "register"]

#: The layout's file name inside the package (``runtime/data``).
LAYOUT_NAME = "foxglove-layout.json"

EXIT_CUT_SHORT = 4


def register(sub: Any) -> None:
    """Add ``info``, ``cat`` and ``layout`` to the ``arcus`` parser."""
    p = sub.add_parser(
        "info", help="channels (schema, count, sim rate, bytes), duration, compression, metadata of a recording"
    )
    p.add_argument("recording", help="an MCAP file written by arcus run")
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    p.set_defaults(handler=_info)

    p = sub.add_parser(
        "cat", help="print a recording's messages as JSON lines, as they are read (like mcap cat --json)"
    )
    p.add_argument("recording", help="an MCAP file written by arcus run")
    p.add_argument(
        "--topics",
        action="append",
        metavar="GLOB",
        help="only the topics this glob matches ('/sim/*'); repeat to add more (default: every topic)",
    )
    p.add_argument("--start", type=float, default=0.0, help="sim second to start from")
    p.add_argument("--until", type=float, help="sim second to stop at")
    p.set_defaults(handler=_cat)

    p = sub.add_parser("layout", help="write the Foxglove layout for recordings and the live view")
    p.add_argument("-o", "--output", metavar="FILE", help="file to write (default: print it)")
    p.add_argument(
        "--robots", metavar="IDS", help="a fleet's recording: its robots (bot1,bot2,...), each shown on the one map"
    )
    p.set_defaults(handler=_layout)


def _info(args: argparse.Namespace) -> int:
    from arcus.recordings.mcap_inspect import Unreadable, summarize
    from arcus.runtime.errors import RecordingError

    try:
        info = summarize(args.recording)
    except RecordingError as exc:
        raise InputError(args.recording, "", str(exc)) from None
    except Unreadable:
        return _info_of_damaged(args)
    if "arcus" not in info.metadata:
        raise InputError(args.recording, "metadata", "no arcus metadata: not an arcus run recording")
    if args.json:
        print(json.dumps(info.to_json(), indent=2))
        return 0
    arcus = info.metadata["arcus"]
    out = [
        f"file        {args.recording}  ({_size(info.size)})",
        f"run         {arcus.get('run_id', '?')}  {_robots(arcus)}  seed {arcus.get('seed', '?')}"
        f"  timing {arcus.get('timing', '?')}  schema version {arcus.get('schema_version', '?')}",
        f"messages    {info.message_count}",
        f"duration    {info.duration_s:.1f} sim s  ({info.start_ns / 1e9:.2f} to {info.end_ns / 1e9:.2f})",
    ]
    for kind, sizes in info.compression.items():
        out.append(
            f"compression {kind}: {sizes['chunks']} chunks, {_size(sizes['uncompressed'])} in "
            f"{_size(sizes['bytes'])} ({sizes['bytes'] / max(sizes['uncompressed'], 1):.0%})"
        )
    for name, values in info.metadata.items():
        for key, value in values.items():
            if name == "arcus" and key in ("run_id", "robot", "seed", "timing", "schema_version"):
                continue
            out.append(f"meta        {name}.{key} = {value if len(value) < 100 else value[:97] + '...'}")
    for name, size in info.attachments.items():
        out.append(f"attachment  {name} ({_size(size)})")
    width = max((len(c.topic) for c in info.channels), default=5)
    out.append(f"channels    {len(info.channels)}")
    out.append(f"  {'topic':<{width}}  {'messages':>8}  {'sim Hz':>7}  {'bytes':>9}  schema")
    for c in info.channels:
        out.append(
            f"  {c.topic:<{width}}  {c.count:>8}  {info.rate_hz(c):>7.2f}  {_size(c.payload_bytes):>9}  {c.schema}"
        )
    print("\n".join(out))
    return 0


def _size(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    if n < 1024 * 1024:
        return f"{n / 1024:.1f} KiB"
    return f"{n / 1024 / 1024:.2f} MiB"


def _info_of_damaged(args: argparse.Namespace) -> int:
    """A file cut short or damaged: read what is readable (every message) and say where it stops."""
    from arcus.recordings.info import describe
    from arcus.runtime.cli.recording_commands import cut_note, read_arcus

    recording = read_arcus(args.recording)
    info = describe(recording)
    status = 0 if recording.complete else EXIT_CUT_SHORT
    if args.json:
        print(json.dumps(info, indent=2))
        return status
    note = "" if recording.complete else f"  ({cut_note(recording, args.recording)})"
    print(f"file       {args.recording}{note}")
    for damage in recording.damage:
        print(f"damage     {damage.render()}")
    if recording.beyond:
        print(f"damage     {recording.beyond} more messages readable after the first damage, not used")
    if recording.data_crc is False:
        print("integrity  no data-section CRC (recorded before issue 22): chunks and attachments checked, metadata not")
    print(f"messages   {info['messages']}   duration {info['duration_s']:.1f} sim s")
    for name, values in info["metadata"].items():
        for key, value in values.items():
            print(f"meta       {name}.{key} = {value if len(value) < 100 else value[:97] + '...'}")
    for name, size in info["attachments"].items():
        print(f"attachment {name} ({size} bytes)")
    for topic, count in info["channels"].items():
        print(f"{count:>9}  {topic}  {info['schemas'].get(topic, '')}")
    return status


def _cat(args: argparse.Namespace) -> int:
    from arcus.recordings.mcap_inspect import cat
    from arcus.runtime.errors import RecordingError

    if args.until is not None and args.until < args.start:
        raise InputError("arguments", "--until", f"{args.until} is before --start {args.start}")
    cut: list[bool] = []
    globs = args.topics or ["*"]
    if args.topics:  # the default "*" matches whatever the file holds
        _refuse_unmatched(args.recording, globs)
    until_ns = None if args.until is None else round(args.until * 1e9)
    printed = 0
    write = sys.stdout.write
    try:
        for line in cat(args.recording, globs, start_ns=round(args.start * 1e9), until_ns=until_ns, cut=cut):
            write(line.render() + "\n")
            printed += 1
    except RecordingError as exc:
        raise InputError(args.recording, "", str(exc)) from None
    sys.stdout.flush()
    if cut:
        print(f"arcus cat: {args.recording} is cut short: {printed} messages read", file=sys.stderr)
        return EXIT_CUT_SHORT
    return 0


def _refuse_unmatched(recording: str, globs: list[str]) -> None:
    """A ``--topics`` glob that matches no channel of a finished file is bad input, as it is for ``arcus replay``,
    not a silent empty stream (a file with no summary, cut short, is streamed as far as it reads)."""
    from arcus.recordings.mcap_inspect import Unreadable, matching_topics, summarize
    from arcus.runtime.errors import RecordingError

    try:
        topics = [c.topic for c in summarize(recording).channels]
    except (Unreadable, RecordingError):
        return  # cat itself reads what it can, and says why it stops
    for glob in globs:
        if not matching_topics(topics, [glob]):
            shown = ", ".join(topics[:6])
            raise InputError(
                recording, "--topics", f"{glob!r} matches no channel (it has {shown}, ...; see arcus info)"
            )


def _layout(args: argparse.Namespace) -> int:
    from importlib import resources

    text = resources.files("arcus.runtime").joinpath("data", LAYOUT_NAME).read_text(encoding="utf-8")
    if args.robots:
        robots = [r.strip() for r in args.robots.split(",") if r.strip()]
        if not robots or any("/" in r or "*" in r for r in robots):
            raise InputError("arguments", "--robots", f"{args.robots!r}: give robot ids, comma-separated (bot1,bot2)")
        text = json.dumps(fleet_layout(json.loads(text), robots), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
        return 0
    try:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(text)
    except OSError as exc:
        raise InputError(args.output, "", f"cannot write the layout: {exc.strerror}") from None
    print(
        f"wrote {args.output}: in Foxglove, Layouts, Import from file (it fits every recording and the live view)",
        file=sys.stderr,
    )
    return 0


def _robots(arcus: dict[str, str]) -> str:
    """``robot bot`` or, a fleet's, ``robots bot1, bot2, bot3``."""
    fleet = arcus.get("robots")
    return f"robots {', '.join(json.loads(fleet))}" if fleet else f"robot {arcus.get('robot', '?')}"


def fleet_layout(layout: dict[str, Any], robots: list[str]) -> dict[str, Any]:
    """The layout for a fleet's recording (topics ``/<robot>/...``): every robot on the one map in the 3D panel,
    each one's battery in the plot and its state in the transitions, the first one's tasks."""
    panels = layout["configById"]
    scene = panels["3D!arcus-map"]
    scene["topics"] = {f"/{robot}{topic}": config for robot in robots for topic, config in scene["topics"].items()}
    for name in ("Plot!arcus-battery", "StateTransitions!arcus-state"):
        panels[name]["paths"] = [
            {**path, "value": f"/{robot}{path['value']}", "label": f"{robot} {path['label']}"}
            for path in panels[name]["paths"]
            for robot in robots
        ]
    panels["RawMessages!arcus-tasks"]["topicPath"] = f"/{robots[0]}{panels['RawMessages!arcus-tasks']['topicPath']}"
    return layout
