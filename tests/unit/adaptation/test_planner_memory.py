"""The planner's memory of replaced plans is bounded: a daemon that runs mission after mission does not grow it."""

from __future__ import annotations

from arcus.runtime.planning.component import RecentIds


def test_keeps_the_last_ids_and_forgets_the_oldest() -> None:
    """Past the limit the oldest id goes first; an id added again counts as new."""
    ids = RecentIds(3)
    for graph in ("g1", "p1", "p2"):
        ids.add(graph)
    ids.add("g1")  # again: now the newest
    ids.add("p3")
    assert list(ids) == ["p2", "g1", "p3"]
    assert "p1" not in ids
    assert len(ids) == 3


def test_ten_thousand_missions_keep_it_at_its_limit() -> None:
    """Two replaced plans a mission over 10,000 missions: the set stays at its limit and holds the latest."""
    ids = RecentIds(256)
    for mission in range(10_000):
        ids.add(f"g{mission}")
        ids.add(f"p{mission}")
    assert len(ids) == 256
    assert "p9999" in ids
    assert "g0" not in ids
