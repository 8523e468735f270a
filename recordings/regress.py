"""Replay through the loop: feed a recording's robot telemetry to fresh components and diff their decisions.

No bus and no clock: the recorded ``sim/*`` messages go, per key in publish order, through fresh probes and gauges
(``runtime.loop.build_stages``); their operations are merged in the order the recorded model manager consumed
them (each ``model/changes`` names the key, source and seq it applied); on a fresh replica, the analyzers raise
their problems again, the mission tracker decides tasks and the outcome again, and the planner plans again on the
model version each problem was seen at. Every regenerated message is compared with the recorded one.

Taken as recorded (inputs, not decisions replayed): the mission start, each plan the executor enacted, and the
outcomes the executor itself declared (no plan, robot lost).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from analyzers.base import Analyzer
from analyzers.drift import DriftAnalyzer
from analyzers.energy import EnergyPredictor
from analyzers.mission import MissionAnalyzer
from recordings.mcap_recorder import Recording
from runtime.domain.envmap import EnvMap
from runtime.loop import build_stages
from runtime.messages import (
    Message,
    ModelChange,
    ModelOp,
    Operation,
    OpOutcome,
    OpTask,
    PlanMessage,
    Problem,
    schema_class,
)
from runtime.model.knowledge import Knowledge, apply
from runtime.settings import ArcusSettings
from tactics.mission import MissionTracker
from tactics.planner import Replanner
from tactics.planner_component import decide

__all__ = ["RegressionReport", "regress"]


@dataclass
class RegressionReport:
    """What the replay reproduced: counts compared per key, and every difference found."""

    compared: dict[str, int] = field(default_factory=dict)
    differences: list[str] = field(default_factory=list)
    outcome: str = ""

    @property
    def ok(self) -> bool:
        """Whether the replay reproduced every recorded decision."""
        return not self.differences


def _strip(payload: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in payload.items() if k not in ("seq", "source")}


def _problem(p: Problem) -> tuple[object, ...]:
    return (p.kind, p.graph_id, p.detail, p.version, [o.model_dump_json() for o in p.operations])


def _plan(p: PlanMessage) -> tuple[object, ...]:
    return (p.trigger, p.for_graph, p.graph_id, p.status, p.graph, p.origin)


def regress(recording: Recording, env: EnvMap, settings: ArcusSettings) -> RegressionReport:
    """Re-run the loop's pure components over ``recording`` and report differences from what it recorded."""
    run = recording.metadata.get("arcus", {}).get("run_id", "")
    robot = recording.metadata.get("arcus", {}).get("robot", "bot")
    prefix = f"arcus/{run}/{robot}/"
    recorded: dict[str, list[Message]] = defaultdict(list)
    for item in recording.messages:
        cls = schema_class(item.schema)
        if cls is None or not item.topic.startswith(prefix):
            continue
        recorded[item.topic[len(prefix) :]].append(cls.model_validate_json(item.data))
    for messages in recorded.values():
        messages.sort(key=lambda m: (m.source, m.seq))
    report = RegressionReport()

    # 1. Probes and gauges, each over its one input stream, upstream first.
    produced: dict[tuple[str, str], list[Message]] = defaultdict(list)  # (key, source) -> messages in seq order
    streams: dict[str, list[Message]] = {k: list(v) for k, v in recorded.items() if k.startswith("sim/")}
    for stage in build_stages(env):
        for message in streams.get(stage.input_key, []):
            for key, out in stage.step(message):
                bucket = produced[(key, stage.name)]
                bucket.append(out.model_copy(update={"seq": len(bucket) + 1, "source": stage.name}))
                streams.setdefault(key, []).append(bucket[-1])
    for (key, source), regenerated in sorted(produced.items()):
        if key.endswith("heartbeat"):
            continue
        original = [m for m in recorded.get(key, []) if m.source == source]
        report.compared[f"{key} ({source})"] = len(regenerated)
        if [_strip(m.model_dump()) for m in regenerated] != [_strip(m.model_dump()) for m in original]:
            report.differences.append(
                f"{key} from {source}: {len(regenerated)} regenerated vs {len(original)} recorded"
            )

    # 2. The model manager's merge, in its recorded order; analyzers, tracker and planner decide afresh.
    ops = {(k, s): [m for m in ms if isinstance(m, ModelOp)] for (k, s), ms in produced.items()}
    analyzers: list[Analyzer] = [
        MissionAnalyzer(),
        EnergyPredictor(env, settings.planner.floor_mwh, settings.planner.energy_margin),
        DriftAnalyzer(),
    ]
    tracker = MissionTracker(env, settings.mission.task_radius_m, settings.mission.timeout_s)
    pending_tracker: list[Operation] = []
    pending_analysis: dict[str, list[Operation]] = defaultdict(list)
    found: dict[str, list[Problem]] = defaultdict(list)
    history: dict[int, Knowledge] = {}
    replica = Knowledge()
    changes = sorted(
        (m for m in recorded.get("model/changes", []) if isinstance(m, ModelChange)), key=lambda c: c.version
    )
    for change in changes:
        op = change.operation
        if change.from_key == "tactic/ops":
            if isinstance(op, OpTask) or (isinstance(op, OpOutcome) and pending_tracker):
                expected = pending_tracker.pop(0) if pending_tracker else None
                if expected != op:
                    report.differences.append(f"model version {change.version}: tracker decided {expected}, not {op}")
            # otherwise an executor input: the mission, a plan enacted, an outcome of its own (taken as recorded)
        elif change.from_key == "analysis/ops":
            queue = pending_analysis[change.from_source]
            expected = queue.pop(0) if queue else None
            if expected != op:
                report.differences.append(f"model version {change.version}: {change.from_source} asked {expected}")
        else:
            pool = ops.get((change.from_key, change.from_source), [])
            if change.from_seq > len(pool) or pool[change.from_seq - 1].operation != op:
                report.differences.append(
                    f"model version {change.version}: {change.from_key} #{change.from_seq} differs"
                )
                continue
        replica = apply(replica, op, change.sim_time)
        history[replica.version] = replica
        for analyzer in analyzers:
            for finding in analyzer.on_change(replica, change):
                pending_analysis[analyzer.name] += finding.operations
                found[analyzer.name].append(finding.problem(replica, change.sim_time))
        pending_tracker += tracker.on_change(replica, op)
    report.compared["model/changes"] = len(changes)

    # 3. Problems as the analyzers raise them again; plans as the planner makes them again, on the same versions.
    recorded_problems = [m for m in recorded.get("analysis/problems", []) if isinstance(m, Problem)]
    for name, problems in found.items():
        theirs = [p for p in recorded_problems if p.source == name]
        report.compared[f"analysis/problems ({name})"] = len(problems)
        if [_problem(p) for p in problems] != [_problem(p) for p in theirs]:
            report.differences.append(
                f"analysis/problems from {name}: {len(problems)} raised vs {len(theirs)} recorded"
            )
    replanner = Replanner(env, settings.planner, settings.sim.capacity_mwh, settings.sim.charge_rate_mwh_per_s)
    answered: set[str] = set()
    ids = (f"p{k}" for k in range(1, 10**9))
    plans = []
    for problem in sorted(recorded_problems, key=lambda p: (p.sim_time, p.version, p.source, p.seq)):
        model = history.get(problem.version, replica)
        answer = decide(replanner, model, problem, answered, next_id=lambda: next(ids))
        if answer is not None:
            plans.append(answer)
    recorded_plans = [m for m in recorded.get("plan/plans", []) if isinstance(m, PlanMessage)]
    report.compared["plan/plans"] = len(plans)
    if [_plan(p) for p in plans] != [_plan(p) for p in recorded_plans]:
        report.differences.append(f"plan/plans: {len(plans)} made vs {len(recorded_plans)} recorded")
    report.outcome = replica.mission.outcome
    return report
