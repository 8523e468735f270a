"""Rate-limiting the log lines of rejected input: the first few in full, then counts, never one line per sample.

Pure and deterministic (no wall clock): a component asks :meth:`RejectionLimiter.rejected` for every input it
refuses and logs only what the answer says. Per ``(key, source)`` the first ``first`` rejections are logged in full
(``detail``); after that one ``summary`` line is due every ``every`` further rejections, or, when the caller passes
a trustworthy ``now`` (its own sim time, never the refused message's), once ``period_s`` of sim time has passed
since the last line. :meth:`RejectionLimiter.pending` gives the summaries still owed at shutdown, so no count is
lost. At most ``max_streams`` distinct ``(key, source)`` pairs are tracked; the rest share one overflow stream, so
an input that varies its source cannot grow memory without bound.

:class:`RejectionLog` writes those lines for a logger; every place that refuses input logs through one::

    rejections = RejectionLog(log, "input_rejected")
    rejections.rejected(sample.key, source, str(exc), now=clock_sim_time)
    ...
    rejections.flush()  # at shutdown: the counts still owed
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["OVERFLOW", "RejectionLimiter", "RejectionLog", "Report"]

#: The ``(key, source)`` every stream beyond ``max_streams`` is counted under.
OVERFLOW = ("*", "*")


@dataclass(frozen=True)
class Report:
    """What to log for one rejection.

    Attributes:
        kind: ``detail`` (log this rejection in full) or ``summary`` (log the counts only).
        key: the stream's key (``*`` for the overflow stream).
        source: the stream's source (``*`` for the overflow stream).
        count: rejections of this stream so far, this one included.
        suppressed: rejections not logged since the last line, this one included (0 for ``detail``).
    """

    kind: Literal["detail", "summary"]
    key: str
    source: str
    count: int
    suppressed: int = 0


@dataclass
class _Stream:
    count: int = 0
    suppressed: int = 0
    last_line_at: float | None = None


@dataclass
class RejectionLimiter:
    """Decides which rejections get a log line. See the module docstring.

    Args:
        first: rejections per stream logged in full.
        every: after those, one summary per this many rejections.
        period_s: or one summary once this much sim time has passed since the stream's last line (with ``now``).
        max_streams: distinct ``(key, source)`` pairs tracked before the overflow stream takes the rest.
    """

    first: int = 5
    every: int = 1000
    period_s: float = 10.0
    max_streams: int = 1024
    _streams: dict[tuple[str, str], _Stream] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.first < 0 or self.every < 1 or not self.period_s > 0 or self.max_streams < 1:
            raise ValueError("first >= 0, every >= 1, period_s > 0 and max_streams >= 1 are required")

    def rejected(self, key: str, source: str = "", now: float | None = None) -> Report | None:
        """Count one rejection on ``(key, source)``; return what to log, or None to log nothing."""
        name = (key, source)
        stream = self._streams.get(name)
        if stream is None:
            if len(self._streams) >= self.max_streams:
                name = OVERFLOW
                stream = self._streams.setdefault(OVERFLOW, _Stream())
            else:
                stream = self._streams[name] = _Stream()
        stream.count += 1
        if stream.count <= self.first:
            stream.last_line_at = now if now is not None else stream.last_line_at
            return Report("detail", name[0], name[1], stream.count)
        stream.suppressed += 1
        due = stream.suppressed >= self.every
        if now is not None:
            if stream.last_line_at is None:
                stream.last_line_at = now
            elif now - stream.last_line_at >= self.period_s:
                due = True
        if not due:
            return None
        report = Report("summary", name[0], name[1], stream.count, stream.suppressed)
        stream.suppressed = 0
        stream.last_line_at = now if now is not None else stream.last_line_at
        return report

    def pending(self) -> list[Report]:
        """Return the summaries still owed (streams with unlogged rejections), in key order, and clear them."""
        out = []
        for (key, source), stream in sorted(self._streams.items()):
            if stream.suppressed:
                out.append(Report("summary", key, source, stream.count, stream.suppressed))
                stream.suppressed = 0
        return out

    def count(self, key: str, source: str = "") -> int:
        """Return the rejections counted on ``(key, source)`` (0 if none, or if it went to the overflow stream)."""
        stream = self._streams.get((key, source))
        return stream.count if stream is not None else 0


class RejectionLog:
    """A logger's lines for rejected input, as a :class:`RejectionLimiter` allows them.

    ``event`` is the detailed line (key, source, error, count); ``event`` with ``s`` after its noun
    (``input_rejected`` -> ``inputs_rejected``) is the summary (key, source, suppressed, count). ``fields`` given to
    either call go on the line (a schema name, say).
    """

    def __init__(self, log: Any, event: str, limiter: RejectionLimiter | None = None) -> None:
        self._log = log
        self._event = event
        noun, _, verb = event.partition("_")
        self._summary = f"{noun}s_{verb}"
        self.limiter = limiter if limiter is not None else RejectionLimiter()

    def rejected(self, key: str, source: str, error: str, now: float | None = None, **fields: Any) -> None:
        """Count one rejection; log it in full, as a summary, or not at all."""
        report = self.limiter.rejected(key, source, now=now)
        if report is not None and report.kind == "detail":
            self._log.warning(self._event, key=key, source=source, **fields, error=error, rejected=report.count)
        elif report is not None:
            self._summarise(report, fields)

    def flush(self, **fields: Any) -> None:
        """Log the summaries still owed (at shutdown, so no count is lost)."""
        for report in self.limiter.pending():
            self._summarise(report, fields)

    def _summarise(self, report: Report, fields: dict[str, Any]) -> None:
        self._log.warning(
            self._summary,
            key=report.key,
            source=report.source,
            **fields,
            suppressed=report.suppressed,
            rejected=report.count,
        )
