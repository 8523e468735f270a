"""Logging: the only place that calls ``structlog.configure``.

Every event goes through one chain of processors and then to each *sink* that wants its level:

- the terminal (stderr): pretty console output on a terminal, JSON lines off one; its level is the command's
  default (``quiet``: warnings) moved by ``-v``/``-q`` (:func:`set_verbosity`);
- log files (:func:`log_to_file`): JSON lines, every level, one event per line;
- taps (:func:`tap_logs`): a callback per event, every level, such as the recorder's ``foxglove.Log`` channel.

A child process's events join them (:func:`relay_logs`): the robot process that ``arcus run`` starts logs every
event as a JSON line on its stderr (``configure_logging(relay=True)``), and the run hands each line to its own sinks,
so the robot's events reach the terminal, the run's log file and the recording like the daemon's.

JSON lines carry exceptions as structured tracebacks (structlog's ``dict_tracebacks``), and every line carries the
context bound with :func:`bind_log_context` (the run id and robot), from any thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import sys
import threading
from collections.abc import Callable, Iterator, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, TextIO

import structlog

from arcus.runtime.verbosity import set_verbosity, use_color, verbosity

__all__ = [
    "FOXGLOVE_LEVELS",
    "LogEvent",
    "bind_log_context",
    "configure_logging",
    "log_to_file",
    "relay_logs",
    "set_verbosity",
    "tap_logs",
]

#: structlog level name -> foxglove.Log level (1 debug, 2 info, 3 warning, 4 error, 5 fatal).
FOXGLOVE_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "critical": 5, "exception": 4}

_LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}
_LEVELS |= {"critical": logging.CRITICAL, "exception": logging.ERROR}


@dataclass(frozen=True, slots=True)
class LogEvent:
    """One event as a tap sees it: its foxglove level, a one-line text, the emitting component, the JSON line."""

    level: int
    text: str
    name: str
    line: str


@dataclass
class _Sinks:
    terminal_level: int = logging.INFO
    terminal_json: bool = True
    files: list[TextIO] = field(default_factory=list)
    taps: list[Callable[[LogEvent], None]] = field(default_factory=list)
    context: dict[str, str] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def lowest(self) -> int:
        return logging.DEBUG if self.files or self.taps else self.terminal_level


_sinks = _Sinks()


def configure_logging(*, quiet: bool = False, relay: bool = False) -> None:
    """Configure structlog for this process; the terminal shows info (``quiet``: warnings), moved by the verbosity.

    ``relay``: for a process whose parent reads its stderr (:func:`relay_logs`): every event, all levels, as JSON.
    """
    base = logging.WARNING if quiet else logging.INFO
    _sinks.terminal_level = min(max(base - 10 * verbosity(), logging.DEBUG), logging.CRITICAL)
    _sinks.terminal_json = not sys.stderr.isatty()
    global _console  # noqa: PLW0603 - the renderer is rebuilt by each configure_logging, as the flags say
    _console = structlog.dev.ConsoleRenderer(colors=use_color(sys.stderr))  # NO_COLOR, --color/--no-color
    if relay:
        _sinks.terminal_level, _sinks.terminal_json = logging.DEBUG, True
    structlog.configure(
        processors=[
            _drop_below_every_sink,
            structlog.contextvars.merge_contextvars,
            _add_bound_context,
            structlog.processors.add_log_level,
            structlog.processors.TimeStamper(fmt="iso", utc=True),
            _fan_out,
        ],
        wrapper_class=structlog.make_filtering_bound_logger(logging.DEBUG),
        logger_factory=structlog.ReturnLoggerFactory(),
        cache_logger_on_first_use=False,
    )


def bind_log_context(**context: str) -> None:
    """Add fields to every log line of this process, from every thread (``run=..., robot=...``)."""
    _sinks.context.update(context)


@contextlib.contextmanager
def log_to_file(path: str | Path) -> Iterator[Path]:
    """Append every event, all levels, as JSON lines to ``path`` while the block runs."""
    _ensure_configured()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = path.open("a", encoding="utf-8")
    with _sinks.lock:
        _sinks.files.append(stream)
    try:
        yield path
    finally:
        with _sinks.lock:
            if stream in _sinks.files:
                _sinks.files.remove(stream)
        with contextlib.suppress(OSError):  # the disk filled up: what was written stays
            stream.close()


@contextlib.contextmanager
def tap_logs(callback: Callable[[LogEvent], None]) -> Iterator[None]:
    """Hand every event, all levels, to ``callback`` while the block runs (it must not block or log)."""
    _ensure_configured()
    with _sinks.lock:
        _sinks.taps.append(callback)
    try:
        yield
    finally:
        with _sinks.lock:
            _sinks.taps.remove(callback)


def _ensure_configured() -> None:
    """A file or a tap needs this module's chain: configure it (terminal: warnings) unless it is in place.

    Not ``structlog.is_configured()``: anything that configured structlog otherwise (``structlog.testing.capture_logs``
    restores the default chain and leaves structlog "configured") would leave files and taps without events.
    """
    if _fan_out not in structlog.get_config()["processors"]:
        configure_logging(quiet=True)


# --- processors ----------------------------------------------------------------------------------------

EventDict = MutableMapping[str, Any]


def _drop_below_every_sink(_: Any, method: str, event: EventDict) -> EventDict:
    if _LEVELS.get(method, logging.INFO) < _sinks.lowest():
        raise structlog.DropEvent
    return event


def _add_bound_context(_: Any, __: str, event: EventDict) -> EventDict:
    for key, value in _sinks.context.items():
        event.setdefault(key, value)
    return event


_json = structlog.processors.JSONRenderer()
_tracebacks = structlog.processors.dict_tracebacks
_console = structlog.dev.ConsoleRenderer(colors=False)  # made again by configure_logging, as the flags say


def _fan_out(logger: Any, method: str, event: EventDict) -> str:
    level = _LEVELS.get(method, logging.INFO)
    json_line = ""
    if _sinks.files or _sinks.taps or (_sinks.terminal_json and level >= _sinks.terminal_level):
        json_line = str(_json(logger, method, _tracebacks(logger, method, dict(event))))
    if level >= _sinks.terminal_level:
        line = json_line if _sinks.terminal_json else str(_console(logger, method, dict(event)))
        print(line, file=sys.stderr, flush=True)
    _to_files_and_taps(method, event, json_line)
    raise structlog.DropEvent


def _to_files_and_taps(method: str, event: EventDict, json_line: str) -> None:
    with _sinks.lock:  # one line at a time into each file, whichever thread logs
        taps = list(_sinks.taps)
        for stream in list(_sinks.files):
            try:
                stream.write(json_line + "\n")
                stream.flush()
            except OSError as exc:  # disk full, read-only: that file stops, said once; logging never raises
                _sinks.files.remove(stream)
                print(
                    f"arcus: cannot write {stream.name}: {exc.strerror or exc}; its log lines stop here",
                    file=sys.stderr,
                )
    if taps:
        record = LogEvent(
            FOXGLOVE_LEVELS.get(method, 2), _one_line(event), str(event.get("component", "arcus")), json_line
        )
        for tap in taps:
            tap(record)


def _one_line(event: EventDict) -> str:
    """``event key=value ...``, then the traceback of an exception, if one was logged."""
    skip = {"event", "timestamp", "level", "exc_info", "traceback", "component", *_sinks.context}  # run, robot
    fields = {k: v for k, v in event.items() if k not in skip}
    text = str(event.get("event", "")) + "".join(f" {k}={_short(v)}" for k, v in fields.items())
    exc_info = event.get("exc_info")
    if exc_info:
        text += "\n" + structlog.processors.format_exc_info(None, "", {"exc_info": exc_info}).get("exception", "")
    elif event.get("traceback"):  # a relayed event's, already text
        text += "\n" + str(event["traceback"])
    return text


def _traceback_text(exception: Any) -> str:
    """A traceback as text from its ``dict_tracebacks`` form (a relayed event carries no exception object)."""
    lines = []
    for exc in exception if isinstance(exception, list) else []:
        lines.append("Traceback (most recent call last):")
        for frame in exc.get("frames", []) if isinstance(exc, dict) else []:
            lines.append(f'  File "{frame.get("filename")}", line {frame.get("lineno")}, in {frame.get("name")}')
        lines.append(f"{exc.get('exc_type')}: {exc.get('exc_value')}" if isinstance(exc, dict) else str(exc))
    return "\n".join(lines)


def _relay_line(line: str, component: str) -> None:
    """Hand one JSON log line of another process to this process's sinks (anything else is not an event)."""
    try:
        event = json.loads(line)
    except ValueError:
        return
    if not isinstance(event, dict) or "event" not in event or event.get("level") not in _LEVELS:
        return
    method = str(event["level"])
    level = _LEVELS[method]
    if level < _sinks.lowest():
        return
    event.setdefault("component", component)
    for key, value in _sinks.context.items():
        event.setdefault(key, value)
    json_line = json.dumps(event, default=str)
    if level >= _sinks.terminal_level:
        if _sinks.terminal_json:
            print(json_line, file=sys.stderr, flush=True)
        else:
            shown = {k: v for k, v in event.items() if k != "exception"}
            text = str(_console(None, method, shown))
            trace = _traceback_text(event.get("exception"))
            print(text + ("\n" + trace if trace else ""), file=sys.stderr, flush=True)
    exception = event.pop("exception", None)
    if exception is not None:  # the one-line text of a tap ends with the traceback, as for this process's events
        event["traceback"] = _traceback_text(exception)
    _to_files_and_taps(method, event, json_line)


async def relay_logs(stream: asyncio.StreamReader, raw: BinaryIO | None = None, *, component: str) -> None:
    """Read a child process's stderr to its end: each line to ``raw`` as it came (the child's own output, such as
    PyBullet's banner), and each JSON log event to this process's sinks (terminal, files, taps), its ``component``
    defaulting to ``component``. A line longer than the stream's limit (64 KiB by default) is dropped."""
    while True:
        try:
            data = await stream.readline()
        except ValueError:  # longer than the stream's limit: asyncio has dropped it
            continue
        if not data:
            return
        if raw is not None:
            raw.write(data)
            raw.flush()
        _relay_line(data.decode("utf-8", "replace"), component)


def _short(value: Any) -> str:
    return value if isinstance(value, str) and " " not in value else json.dumps(value, default=str)
