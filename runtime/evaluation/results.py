"""What a campaign writes: one JSON line per (test, level) run in ``results.jsonl``, and ``campaign.json``.

The rows are the contract between ``arcus harness run`` (which writes them), ``arcus harness report`` and the
verdicts (which read them) and ``benchmarks/harness.py``. A row is appended once its run has finished (or failed to
run), so an interrupted campaign loses nothing it finished, and a rerun skips every pair that has a row.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from arcus.runtime.errors import InputError

__all__ = [
    "LEVELS",
    "MANIFEST",
    "RESULTS",
    "TORN",
    "CampaignManifest",
    "ResultRow",
    "append_row",
    "read_rows",
    "resume_rows",
    "set_aside_torn",
]

#: The levels a campaign can run: RoboTest's a-d and ``o``, level c with the true front (perfect learning).
LEVELS = ("a", "b", "c", "d", "o")
RESULTS = "results.jsonl"
#: Where a torn last line of ``results.jsonl`` is set aside on resume (kept, never parsed).
TORN = "results.torn"
MANIFEST = "campaign.json"
#: The version of the row format; a results directory of another format is refused.
FORMAT = 1

Level = Literal["a", "b", "c", "d", "o"]


class ResultRow(BaseModel):
    """One (test, level) run of a campaign."""

    model_config = ConfigDict(extra="forbid")

    test: str  # the test's id: its spec file's stem without the ``_{level}`` suffix
    spec: str  # the spec file the run used, relative to the specs directory
    level: Level
    status: Literal["ok", "error"]  # error: the run itself broke (bad spec, a crash); never counted as a verdict
    error: str = ""  # the cause, when status is error
    outcome: str = ""  # at-goal, out-of-battery, other-outcome
    reason: str = ""
    tasks_total: int = 0
    tasks_reached: int = 0
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    final_charge_mwh: float = 0.0
    energy_mwh: float = 0.0  # drawn from the battery over the mission (charging not subtracted)
    charge_stops: int = 0
    adaptations: list[dict[str, Any]] = Field(default_factory=list)  # the run summary's entries
    perturbations: list[dict[str, Any]] = Field(default_factory=list)  # applied and not applied, with the cause
    skipped: list[dict[str, Any]] = Field(default_factory=list)  # scheduled, never applied: label, leg, why
    recording: str = ""  # relative to the results directory
    arcus_version: str = ""
    seed: int = 0
    budget: int = 0
    power_model: int = -1
    power_class: str = ""  # easy, medium, hard (power_model_difficulty.json), "" when not one of CP1's
    perturbation_kind: str = ""  # obstacle, battery, mixed, none
    severity: str = ""  # the spec's perturbation class: easy, medium, hard ("" when none)
    #: The content key of what the run learned (``arcus.runtime.harness.levels.learning_key``): a campaign learns each
    #: key once and hands the result to every run of it. ``""`` for levels that learn nothing.
    learning_key: str = ""
    #: Wall seconds of the run's parts (learning, startup, mission, finish): a metric, like wall_seconds.
    phases_wall_s: dict[str, float] = Field(default_factory=dict)

    def decided(self) -> dict[str, Any]:
        """The row without what the wall clock says (its wall seconds, their parts, the adaptations' ``*_wall_s``):
        what two runs of the same pair agree on, whichever worker, scheduler or robot placement ran them."""
        data = self.model_dump(exclude={"wall_seconds", "phases_wall_s"})
        data["adaptations"] = [{k: v for k, v in a.items() if not k.endswith("_wall_s")} for a in self.adaptations]
        return data


class CampaignManifest(BaseModel):
    """What identifies a campaign: a results directory holds the rows of exactly one."""

    model_config = ConfigDict(extra="forbid")

    format: int = FORMAT
    specs: dict[str, str]  # test id -> sha256 of its spec files' bytes
    seed: int
    settings: str = ""  # sha256 of the settings every run used (canonical JSON)
    arcus_version: str


def append_row(results_dir: Path, row: ResultRow) -> None:
    """Append ``row`` to the results file, always on a line of its own, and flush it to disk.

    A file whose last line was torn (a campaign killed mid-write) would glue this row onto it, and the pair would
    never be read back (issue 22, finding 3); so a file that does not end in a newline gets one first.
    """
    path = results_dir / RESULTS
    with path.open("a+b") as f:
        if f.tell() > 0:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
        f.write(row.model_dump_json().encode() + b"\n")
        f.flush()
        os.fsync(f.fileno())


def set_aside_torn(results_dir: Path) -> str | None:
    """Before resuming: move a torn last line of the results file to ``results.torn`` and say so; None if none.

    The pair whose row it was has no row then, so it runs again, once: its new row starts on a fresh line.
    """
    path = results_dir / RESULTS
    if not path.exists():
        return None
    data = path.read_bytes()
    end = data.rstrip(b"\n")
    if not end:
        return None
    start = end.rfind(b"\n") + 1
    last = end[start:]
    try:
        ResultRow.model_validate(json.loads(last))
        if data.endswith(b"\n"):
            return None
    except (ValueError, TypeError):
        with (results_dir / TORN).open("ab") as torn:
            torn.write(last + b"\n")
        with path.open("r+b") as f:
            f.truncate(start)
            os.fsync(f.fileno())
        number = end.count(b"\n") + 1
        return (
            f"{path}: line {number} was cut short (a run stopped mid-write); set aside in {TORN}, its pair runs again"
        )
    with path.open("ab") as f:  # a whole row that lost only its newline: keep it, end its line
        f.write(b"\n")
    return None


def resume_rows(results_dir: Path) -> list[ResultRow]:
    """The rows a resumed campaign starts from: a torn last line set aside first (said on stderr)."""
    note = set_aside_torn(results_dir)
    if note is not None:
        print(f"arcus harness: {note}", file=sys.stderr, flush=True)
    return read_rows(results_dir)


def read_rows(results_dir: Path) -> list[ResultRow]:
    """Read every row; a torn last line (a campaign killed mid-write) is dropped, any other bad line refused.

    Raises:
        InputError: naming the file and line that is not a row.
    """
    path = results_dir / RESULTS
    if not path.exists():
        return []
    lines = path.read_text(encoding="utf-8").splitlines()
    return list(_parse(path, lines))


def _parse(path: Path, lines: Iterable[str]) -> Iterator[ResultRow]:
    lines = list(lines)
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            yield ResultRow.model_validate(json.loads(line))
        except (ValueError, TypeError) as exc:
            if n == len(lines):  # the write a kill interrupted: that pair runs again
                return
            raise InputError(str(path), f"line {n}", f"not a result row: {_one_line(exc)}") from None


def _one_line(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        return "; ".join(f"{'.'.join(map(str, e['loc'])) or 'row'}: {e['msg']}" for e in exc.errors()[:3])
    return " ".join(str(exc).split())
