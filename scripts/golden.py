"""Re-record the golden recordings (``make golden``): one lockstep run per spec in ``tests/golden/specs/``.

Each ``specs/NAME.json`` (RoboTest form, levels a-d) is run with the default settings and seed 0 on CP1's map and
recorded as ``tests/golden/NAME.mcap``; a file ``{"fleet": [spec, spec, ...]}`` is one fleet run, a robot per spec
(docs/fleet.md). A model file named in a spec is read beside the spec. Run it after an intended change of
behaviour, and review what changed with ``arcus regress --json`` on the old files first.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import shutil
import sys
import tempfile
from pathlib import Path

from arcus.runtime.cli.app import run_at_level
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import parse_spec
from arcus.runtime.harness.levels import level_inputs
from arcus.runtime.logs import configure_logging
from arcus.runtime.settings import ArcusSettings

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden"
SEED = 0


def record(spec_path: Path, out_dir: Path) -> Path:
    """Run one golden spec and return its recording."""
    raw = json.loads(spec_path.read_text())
    model = raw["test_configuration"].get("power-model")
    if isinstance(model, str) and not model.isdigit():
        raw["test_configuration"]["power-model"] = str(spec_path.parent / model)
    spec = parse_spec(raw, str(spec_path))
    given = level_inputs(spec, SEED, str(spec_path))
    with tempfile.TemporaryDirectory() as tmp:
        summary = asyncio.run(
            run_at_level(
                spec,
                cp1.default_map(),
                given,
                ArcusSettings(),
                run_id=f"golden-{spec_path.stem}",
                out_dir=tmp,
                seed=SEED,
            )
        )
        target = out_dir / f"{spec_path.stem}.mcap"
        shutil.move(summary.recording, target)
    size = target.stat().st_size / 1e6
    reached = sum(1 for t in summary.tasks if t["reached_at"] is not None)
    print(
        f"{target.name:<24} level {spec.level}  {summary.outcome:<14} {reached}/{len(summary.tasks)} tasks  "
        f"{summary.sim_seconds:6.1f} sim s  {len(summary.adaptations)} plans  {size:.2f} MB"
    )
    return target


def record_fleet(spec_path: Path, out_dir: Path) -> Path:
    """Run one golden fleet (``{"fleet": [spec, ...]}``) and return its recording."""
    from arcus.runtime.cli.fleet import run_fleet

    members = json.loads(spec_path.read_text())["fleet"]
    specs = [parse_spec(raw, f"{spec_path}: fleet[{n}]") for n, raw in enumerate(members)]
    givens = [level_inputs(spec, SEED, str(spec_path)) for spec in specs]
    with tempfile.TemporaryDirectory() as tmp:
        summary = asyncio.run(
            run_fleet(specs, cp1.default_map(), givens, ArcusSettings(), run_id=f"golden-{spec_path.stem}", out_dir=tmp)
        )
        target = out_dir / f"{spec_path.stem}.mcap"
        shutil.move(summary.recording, target)
    outcomes = ", ".join(f"{r} {s.outcome}" for r, s in summary.robots.items())
    print(f"{target.name:<24} fleet of {len(specs)}: {outcomes}  {target.stat().st_size / 1e6:.2f} MB")
    return target


def main() -> int:
    """Record every spec (or those named) into ``tests/golden/``."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", help="spec names to re-record (default: all)")
    args = parser.parse_args()
    configure_logging(quiet=True)
    specs = sorted((GOLDEN / "specs").glob("*.json"))
    if args.names:
        specs = [s for s in specs if s.stem in args.names]
    for spec in specs:
        raw = json.loads(spec.read_text())
        if "fleet" in raw:
            record_fleet(spec, GOLDEN)
        elif "test_configuration" in raw:
            record(spec, GOLDEN)
    total = sum(p.stat().st_size for p in GOLDEN.glob("*.mcap")) / 1e6
    print(f"{len(list(GOLDEN.glob('*.mcap')))} golden recordings, {total:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
