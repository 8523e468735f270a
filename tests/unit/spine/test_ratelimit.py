"""Rejected-input log lines are rate-limited: the first few in full, then counts, none lost."""

from __future__ import annotations

from collections.abc import AsyncIterator

from hypothesis import given, settings
from hypothesis import strategies as st

from arcus.runtime.bus.ratelimit import OVERFLOW, RejectionLimiter
from arcus.runtime.bus.receive import received
from arcus.runtime.messages import Clock
from arcus.runtime.ports import Sample


class TestRejectionLimiter:
    def test_sixteen_thousand_bad_samples_make_a_few_lines(self) -> None:
        """16,000 rejections on one key: 5 in full, 15 summaries of 1,000, and 995 owed at the end."""
        limiter = RejectionLimiter()
        reports = [r for _ in range(16_000) if (r := limiter.rejected("k", "s")) is not None]
        assert [r.kind for r in reports[:5]] == ["detail"] * 5
        summaries = reports[5:]
        assert len(summaries) == 15
        assert {r.suppressed for r in summaries} == {1000}
        assert summaries[-1].count == 15_005
        (owed,) = limiter.pending()
        assert (owed.suppressed, owed.count) == (995, 16_000)
        assert limiter.pending() == []

    def test_each_key_and_source_has_its_own_allowance(self) -> None:
        """A flood on one key does not hide the first rejection on another, nor from another source."""
        limiter = RejectionLimiter(first=1)
        limiter.rejected("a", "x")
        assert limiter.rejected("a", "x") is None
        other_key = limiter.rejected("b", "x")
        other_source = limiter.rejected("a", "y")
        assert other_key is not None
        assert other_key.kind == "detail"
        assert other_source is not None
        assert other_source.kind == "detail"

    def test_a_summary_is_due_once_a_sim_period_has_passed(self) -> None:
        """With the caller's sim time, a trickle gets one summary per 10 sim s instead of waiting for 1,000."""
        limiter = RejectionLimiter(first=1)
        kinds = []
        for t in range(25):
            report = limiter.rejected("k", "s", now=float(t))
            kinds.append((t, report.kind, report.suppressed) if report else None)
        assert [k for k in kinds if k] == [(0, "detail", 0), (10, "summary", 10), (20, "summary", 10)]

    def test_streams_beyond_the_bound_share_one(self) -> None:
        """A source that changes on every sample cannot grow the limiter past max_streams."""
        limiter = RejectionLimiter(first=1, max_streams=3)
        reports = [limiter.rejected("k", f"s{i}") for i in range(100)]
        assert len(limiter._streams) == 4  # three tracked and the overflow
        overflow = [r for r in reports[3:] if r is not None]
        assert overflow[0].kind == "detail"
        assert (overflow[0].key, overflow[0].source) == OVERFLOW
        assert len(overflow) == 1

    @settings(max_examples=50, deadline=None)
    @given(
        st.lists(st.tuples(st.sampled_from("abc"), st.sampled_from("xy")), max_size=300),
        st.integers(0, 5),
        st.integers(1, 50),
    )
    def test_no_rejection_goes_uncounted(self, streams: list[tuple[str, str]], first: int, every: int) -> None:
        """Details, plus what summaries and the final pending summaries report, add up to every rejection."""
        limiter = RejectionLimiter(first=first, every=every)
        reports = [r for key, source in streams if (r := limiter.rejected(key, source)) is not None]
        reports += limiter.pending()
        logged = sum(1 if r.kind == "detail" else r.suppressed for r in reports)
        assert logged == len(streams)


class _Samples:
    """A subscription that plays back a list of samples, then ends."""

    def __init__(self, samples: list[Sample]) -> None:
        self._samples = samples

    async def __aiter__(self) -> AsyncIterator[Sample]:
        for sample in self._samples:
            yield sample


class _Lines:
    """A logger that keeps each warning's event name and fields."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, dict[str, object]]] = []

    def warning(self, event: str, **fields: object) -> None:
        self.lines.append((event, fields))


class TestReceived:
    async def test_a_flood_of_bad_samples_writes_a_few_lines_and_the_good_one_passes(self) -> None:
        """16,160 malformed samples and one good clock: 5 detailed lines, 16 summaries, the clock yielded."""
        key = "arcus/r/bot/sim/clock"
        bad = Sample(key, b'{"sim_time": 1e400, "running": true, "source": "mallory"}', "arcus.Clock", 0)
        good = Sample(key, Clock(sim_time=2.0, running=True).to_bytes(), "arcus.Clock", 0)
        log = _Lines()
        got = [m async for _, m in received(_Samples([bad] * 16_160 + [good]), Clock, log)]  # type: ignore[arg-type]
        assert [m.sim_time for m in got] == [2.0]
        events = [event for event, _ in log.lines]
        assert events.count("message_rejected") == 5
        assert events.count("messages_rejected") == 17  # 16 of 1,000 and the 155 owed at the end
        assert log.lines[0][1]["source"] == "mallory"
        assert sum(f["suppressed"] for e, f in log.lines if e == "messages_rejected") == 16_155  # type: ignore[misc]
