"""One real short mission (l1 -> l2: robot process, PyBullet, Zenoh, recorder), shared by the spine's tests."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from arcus.runtime.cli.app import RunSummary, run_mission
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.harness.levels import truth_of
from arcus.runtime.settings import ArcusSettings


@pytest.fixture(scope="session")
def short_mission(tmp_path_factory: pytest.TempPathFactory) -> RunSummary:
    """Run l1 -> l2 in the default configuration and return its summary."""
    out = tmp_path_factory.mktemp("runs")
    spec = MissionSpec(start="l1", targets=("l2",))
    env = cp1.default_map()
    summary = asyncio.run(run_mission(spec, env, truth_of(spec), ArcusSettings(), run_id="short", out_dir=out))
    assert Path(summary.recording).exists()
    return summary
