"""Wall time is an input: the loop's components read it from the clock they are given, never from the machine."""

from __future__ import annotations

import ast
from pathlib import Path

from model_changes import model_change

from arcus.analyzers.base import Finding
from arcus.analyzers.component import AnalysisComponent
from arcus.runtime.clock import ManualClock, SystemClock
from arcus.runtime.messages import ModelChange, OpSetCharge
from arcus.runtime.model.knowledge import Knowledge

ROOT = Path(__file__).resolve().parents[3]
#: Where no module may read the machine's clock: the MAPE components, the loop, the model and the planners.
CLOCKLESS = [
    "probes",
    "gauges",
    "analyzers",
    "tactics",
    "runtime/loop",
    "runtime/model",
    "runtime/planning",
]


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


class TestClockPort:
    def test_no_component_loop_model_or_planner_module_imports_time_or_datetime(self) -> None:
        """Every module under the components, the loop, the model and planning leaves the wall clock to the port."""
        files = [
            p
            for where in CLOCKLESS
            for p in ([ROOT / where] if where.endswith(".py") else (ROOT / where).rglob("*.py"))
        ]
        assert len(files) > 20
        offenders = sorted(str(p.relative_to(ROOT)) for p in files if _imports(p) & {"time", "datetime"})
        assert offenders == []

    def test_a_manual_clock_stands_still_until_advanced(self) -> None:
        """Both readings move together, and only on advance."""
        clock = ManualClock(wall_ns=5_000_000_000, monotonic_s=2.0)
        assert (clock.wall_ns(), clock.monotonic_s()) == (5_000_000_000, 2.0)
        clock.advance(0.25)
        assert (clock.wall_ns(), clock.monotonic_s()) == (5_250_000_000, 2.25)

    def test_the_system_clock_reads_the_epoch_and_never_goes_back(self) -> None:
        """Wall time is after 2020; the elapsed-time reading does not decrease."""
        clock = SystemClock()
        first = clock.monotonic_s()
        assert clock.wall_ns() > 1_577_836_800 * 10**9
        assert clock.monotonic_s() >= first

    def test_a_problem_is_stamped_seen_at_the_injected_clocks_wall_time(self) -> None:
        """The analysis component stamps ``seen_wall_ns`` from its clock, so a replay's clock gives a replay's stamp."""

        class Always:
            name = "always"

            def on_change(self, model: Knowledge, change: ModelChange) -> list[Finding]:
                return [Finding(kind="stuck", detail="test")]

        analysis = AnalysisComponent([Always()], ManualClock(wall_ns=42))
        operation = OpSetCharge(charge_mwh=1.0, charging=False, power_w=0.0, config=0)
        change = model_change(operation, 1.0)
        (emit,) = analysis.on_change(Knowledge(), change)
        assert emit.key == "analysis/problems"
        assert emit.message.seen_wall_ns == 42  # type: ignore[attr-defined]
