"""Dependencies point inwards: the pure core loads none of zenoh, pybullet or mcap."""

from __future__ import annotations

import subprocess
import sys

PURE = [
    "arcus.runtime.domain.cp1",
    "arcus.runtime.domain.power",
    "arcus.runtime.messages",
    "arcus.runtime.model.knowledge",
    "arcus.runtime.planning.instructions",
    "arcus.probes.battery",
    "arcus.probes.location",
    "arcus.probes.ig",
    "arcus.gauges.battery",
    "arcus.gauges.location",
    "arcus.gauges.ig",
    "arcus.tactics.mission",
    "arcus.robot_sim.engine",
    "arcus.robot_sim.kinematic_world",
    "arcus.runtime.stage",
    "arcus.runtime.loop",
]


def test_pure_core_imports_no_adapter_library() -> None:
    """Importing the core and the loop in a fresh interpreter never loads zenoh, pybullet or mcap."""
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in PURE)
        + "print(sorted(m for m in ('zenoh', 'pybullet', 'mcap') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
