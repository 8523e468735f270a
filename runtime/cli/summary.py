"""What a run came to: :class:`RunSummary`, the one-screen text and the machine-readable JSON ``arcus run`` prints.

The composition root (``runtime/cli/app.py``) fills it in at the end of a run; :func:`perturbations_of` merges the
harness's own perturbation records with the robot's reports of anyone else's (``arcus perturb``), in sim time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from arcus.runtime.messages import PerturbReport

__all__ = ["WIRE_FIELDS", "RunSummary", "perturbations_of"]

#: What orders a message on the wire; a run's summary leaves it out (issue 13).
WIRE_FIELDS = {"schema_version", "seq", "source"}


@dataclass
class RunSummary:
    """What a run came to."""

    run_id: str
    outcome: str
    reason: str
    tasks: list[dict[str, Any]]
    final_charge_mwh: float
    sim_seconds: float
    wall_seconds: float
    recording: str
    messages_recorded: int = 0
    level: str = "a"
    adaptations: list[dict[str, Any]] = field(default_factory=list)
    perturbations: list[dict[str, Any]] = field(default_factory=list)
    #: Wall seconds of the run's phases (a metric, never an input): ``startup`` (sessions, the robot process, the
    #: reset) up to the mission's start, ``mission`` (= ``wall_seconds``), ``finish`` (stopping, the recording closed).
    phases_wall_s: dict[str, float] = field(default_factory=dict)
    recording_error: str = ""  # why the recording stopped before the end (disk full); "" when it is whole

    @property
    def ratio(self) -> float:
        """Sim seconds per wall second."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        """Return the machine-readable summary."""
        return {
            "run_id": self.run_id,
            "outcome": self.outcome,
            "reason": self.reason,
            "tasks": self.tasks,
            "tasks_reached": sum(1 for t in self.tasks if t["reached_at"] is not None),
            "final_charge_mwh": round(self.final_charge_mwh, 3),
            "sim_seconds": round(self.sim_seconds, 3),
            "wall_seconds": round(self.wall_seconds, 3),
            "sim_wall_ratio": round(self.ratio, 2),
            "recording": self.recording,
            "messages_recorded": self.messages_recorded,
            "level": self.level,
            "adaptations": self.adaptations,
            "perturbations": self.perturbations,
            "phases_wall_s": {k: round(v, 3) for k, v in self.phases_wall_s.items()},
        }

    def render(self) -> str:
        """Return the one-screen text summary."""
        reached = sum(1 for t in self.tasks if t["reached_at"] is not None)
        lines = [
            f"run        {self.run_id} (level {self.level})",
            f"outcome    {self.outcome}" + (f" ({self.reason})" if self.reason else ""),
            f"tasks      {reached}/{len(self.tasks)} reached",
        ]
        for i, task in enumerate(self.tasks, 1):
            when = f"t = {task['reached_at']:8.1f} s" if task["reached_at"] is not None else "not reached"
            lines.append(f"  {i}. {task['target']:<5} {when}")
        for p in self.perturbations:
            if p["kind"] == "battery":
                what = f"{p['charge_mwh']:.0f} mWh" if p["charge_mwh"] is not None else ""
            else:
                what = f"({p['x']:.1f}, {p['y']:.1f})" if p["x"] is not None else ""
            result = "applied" if p["ok"] else f"not applied: {p['cause']} {p['message']}".rstrip()
            lines.append(f"perturbed  t = {p['sim_time']:8.1f} s  {p['label']:<9} {what} {result}")
        for a in self.adaptations:
            wall = f", {a['reaction_wall_s'] * 1000:.0f} ms wall" if a["reaction_wall_s"] is not None else ""
            plan = f", planned in {a['planning_wall_s'] * 1000:.1f} ms" if a["planning_wall_s"] is not None else ""
            lines.append(
                f"adapted    t = {a['sim_time']:8.1f} s  {a['trigger']:<15} {a['outcome']}"
                f" (reaction {a['reaction_sim_s']:.2f} sim s{wall}{plan}; {a['reconfigurations']} reconfigurations)"
            )
        lines += [
            f"charge     {self.final_charge_mwh:.0f} mWh at the end",
            f"time       {self.sim_seconds:.1f} sim s in {self.wall_seconds:.1f} wall s ({self.ratio:.0f}x real time)",
            f"recording  {self.recording} ({self.messages_recorded} messages)",
        ]
        return "\n".join(lines)


def perturbations_of(applied: Sequence[Any], reports: Sequence[PerturbReport]) -> list[dict[str, Any]]:
    """The run's perturbations: the harness's own records, and the robot's reports of anyone else's, in sim time."""
    out = [{**p.model_dump(exclude=WIRE_FIELDS), "requester": "harness"} for p in applied]
    for r in reports:
        if r.requester == "harness":
            continue  # the harness's own are above, with the severity and leg they were applied for
        entry = r.model_dump(exclude=WIRE_FIELDS | {"effect"})
        out.append({**entry, "label": f"{r.requester}:{r.effect}", "ratio": None, "leg": None})
    return sorted(out, key=lambda p: p["sim_time"])
