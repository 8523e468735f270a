"""A small campaign's rows, built by hand: every verdict, an error, adaptations, recordings, o at three budgets."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from arcus.runtime.evaluation.results import RESULTS, ResultRow

#: (test, kind, budget, tasks reached at a, b, c, d, o; c's and d's sim time over b's): the campaign below.
CAMPAIGN = [
    ("B10_EasyOP_EasyM3_EasyT2", "obstacle", 10, (2, 1, 2, 2, 2), 0.9),  # pass, time pass
    ("B50_MediumOP_HardM71_MediumT4", "obstacle", 50, (4, 1, 4, 4, 4), 1.5),  # pass, time degraded
    ("B50_HardOP_MediumM45_MediumT5", "obstacle", 50, (5, 2, 3, 4, 5), 1.0),  # degraded 0.6 / 0.8
    ("B100_HardOP_EasyM9_HardT8", "obstacle", 100, (8, 4, 2, 4, 8), 1.0),  # fail / degraded
    ("B100_EasyBP_MediumM20_EasyT3", "battery", 100, (3, 1, 3, 3, 3), 2.5),  # pass, time fail
    ("B250_MediumBP_HardM24_EasyT1", "battery", 250, (1, 1, 1, 1, 1), 1.0),  # invalid: b lost nothing
    ("B25_HardP_EasyM0_MediumT6", "mixed", 25, (5, 2, 5, 5, 5), 1.0),  # invalid: a short of its tasks
    ("B10_MediumP_EasyM1_EasyT2", "mixed", 10, (2, 0, 1, 2, 2), 1.0),  # degraded / pass
    ("B200_MediumBP_EasyM2_EasyT2", "battery", 200, (2, 2, 2, 2, 2), 1.6),  # invalid, time degraded
    ("B25_EasyOP_HardM39_EasyT1", "obstacle", 25, (1, 1, 1, 1, 1), 2.4),  # invalid, time fail
]
#: A test whose c run broke: an error, reported apart.
BROKEN = "B150_EasyP_MediumM8_EasyT3"


def rows() -> list[ResultRow]:
    """The rows of :data:`CAMPAIGN` and :data:`BROKEN` at a, b, c, d and o."""
    out: list[ResultRow] = []
    for test, kind, budget, reached, slow in CAMPAIGN:
        total = 6 if test.endswith("T6") else max(reached)
        for level, n in zip("abcdo", reached, strict=True):
            sim = 300.0 * (slow if level in "cd" else 1.0) * (0.97 if level == "o" else 1.0)
            out.append(_row(test, level, n, total=total, kind=kind, budget=budget, sim=sim))
    for level in "abcdo":
        if level == "c":
            out.append(ResultRow(test=BROKEN, spec=f"{BROKEN}_c.json", level="c", status="error", seed=7,
                                 error="the run broke: RuntimeError: the simulator stopped answering"))  # fmt: skip
        else:
            out.append(_row(BROKEN, level, 3 if level != "b" else 1, total=3, kind="mixed", budget=150, sim=200.0))
    return out


def _row(test: str, level: str, reached: int, *, total: int, kind: str, budget: int, sim: float) -> ResultRow:
    adaptive = level in "cdo"
    fields: dict[str, Any] = {
        "test": test,
        "spec": f"{test}_{'c' if level == 'o' else level}.json",
        "level": level,
        "status": "ok",
        "outcome": "at-goal" if reached == total else "other-outcome",
        "reason": "" if reached == total else "no plan: target l1 cannot be reached from l2",
        "tasks_total": total,
        "tasks_reached": reached,
        "sim_seconds": sim,
        "wall_seconds": sim / 20,
        "energy_mwh": 9000.0 * (sim / 300.0),
        "final_charge_mwh": 20000.0,
        "charge_stops": 1 if level in "bcd" and kind != "obstacle" else 0,
        "adaptations": [
            {
                "sim_time": 40.0 * k,
                "trigger": "edge-blocked" if kind == "obstacle" else "low-energy",
                "outcome": "done",
                "reaction_sim_s": 0.5 + 0.25 * k,
                "planning_wall_s": 0.002 * (k + 1),
                "reconfigurations": k % 3,
            }
            for k in range(1 + len(test) % 3)
        ]
        if adaptive
        else [],
        "recording": f"recordings/{test}_{level}.mcap",
        "arcus_version": "0.1.0",
        "seed": 7,
        "budget": budget,
        "power_model": int(test.split("_")[2].rsplit("M", 1)[1]),
        "power_class": test.split("_")[2].rsplit("M", 1)[0].lower(),
        "perturbation_kind": "none" if level == "a" else kind,
        "severity": ""
        if level == "a"
        else test.split("_")[1].removesuffix("P").removesuffix("O").removesuffix("B").lower(),
    }
    return ResultRow(**fields)


def write_campaign(results: Path) -> list[ResultRow]:
    """Write the rows to ``results/results.jsonl`` and an (empty) recording file for each ok run."""
    (results / "recordings").mkdir(parents=True, exist_ok=True)
    made = rows()
    with (results / RESULTS).open("w", encoding="utf-8") as f:
        for row in made:
            f.write(row.model_dump_json() + "\n")
            if row.status == "ok":
                (results / row.recording).write_bytes(b"\x89MCAP0\r\n")
    return made
