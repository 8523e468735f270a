"""``arcus harness generate``: RoboTest-form test specs drawn by RoboTest's rules, seeded.

RoboTest (cmu-mars/RoboTest ``th/generate_test_set.py`` and ``th/test_spec.py``) drew a test from a budget in
{10, 25, 50, 100, 150, 200, 250}, a power model of a class (``power_model_difficulty.json``), a target count of a
class (Easy 1-3, Medium 4-7, Hard 8-10) and a perturbation severity (easy ratios {0, .1, .2}, medium {.3, .4, .5},
hard {.6, .7, .8}). The start is any waypoint but the stubs ``l11`` and ``l12``; each target any of them but the one
before it. A test with n targets has ``1 x (1 + n // 4)`` obstacles and ``3 x (1 + n // 4)`` battery sets of its
severity, at most one obstacle and three battery sets per target, each target's list shuffled. One file per level,
level a without perturbations.

Arcus adds what a campaign needs: a seed (the same seed gives the same files byte for byte), a count drawn evenly
over RoboTest's grid of (budget, model class, target class, severity) cells, and the kind of perturbations, since
the paper reports obstacle and battery campaigns apart: ``mixed`` (RoboTest's own, both), ``obstacle`` (its obstacles
only) or ``battery`` (its battery sets only). The kind is in the file name, so ids of different kinds never collide:
``B{budget}_{severity}P_...`` for mixed (RoboTest's name), ``{severity}OP`` for obstacle only and ``{severity}BP`` for
battery only; and in the content, through the ``Obstacles`` and ``BatterySets`` counts of levels b, c and d.
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arcus.runtime.domain.spec import MissionSpec
from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.level_list import parse_level_list

__all__ = [
    "BUDGETS",
    "KINDS",
    "SEVERITIES",
    "TARGET_CLASSES",
    "GeneratedTest",
    "generate",
    "power_classes",
    "register",
    "write_specs",
]

#: RoboTest's learning budgets (``budget_space``).
BUDGETS = (10, 25, 50, 100, 150, 200, 250)
#: Target counts per class (``target_space``).
TARGET_CLASSES = {"Easy": (1, 2, 3), "Medium": (4, 5, 6, 7), "Hard": (8, 9, 10)}
#: Perturbation ratios per severity (``perturbation_severities``).
SEVERITIES = {"Easy": (0.0, 0.1, 0.2), "Medium": (0.3, 0.4, 0.5), "Hard": (0.6, 0.7, 0.8)}
#: The kinds of test: RoboTest's (both), obstacles only, battery sets only; ``all`` cycles through the three.
KINDS = ("mixed", "obstacle", "battery")
#: The segment after the severity in a file name, per kind.
_KIND_TAG = {"mixed": "P", "obstacle": "OP", "battery": "BP"}
#: Waypoints RoboTest never uses as start or target: the dead-end stubs beside the loop.
EXCLUDED_WAYPOINTS = ("l11", "l12")
SPEC_LEVELS = ("a", "b", "c", "d")
_CLASSES = ("Easy", "Medium", "Hard")
#: How many draws to try for a test whose id a earlier test already has.
_TRIES = 200


def power_classes() -> dict[str, tuple[int, ...]]:
    """RoboTest's classes of CP1's power models (``runtime/data/cp1/power_model_difficulty.json``), by class name."""
    from arcus.runtime.domain import cp1

    return {name.capitalize(): tuple(ids) for name, ids in cp1.power_model_difficulty().items()}


@dataclass(frozen=True)
class GeneratedTest:
    """One test: a mission and its perturbations, written as one spec file per level."""

    id: str
    kind: str  # mixed, obstacle, battery
    severity: str  # Easy, Medium, Hard
    budget: int
    power_model: int
    power_class: str
    targets_class: str
    start: str
    targets: tuple[str, ...]
    perturbation: dict[str, Any]  # RoboTest's perturbation object of the perturbed levels

    def file_name(self, level: str) -> str:
        """``{id}_{level}.json``: the test id is the name without the level."""
        return f"{self.id}_{level}.json"

    def spec(self, level: str) -> MissionSpec:
        """The spec of ``level`` (a has no perturbations, as in RoboTest)."""
        return MissionSpec(
            start=self.start,
            targets=self.targets,
            level=level,
            power_model=self.power_model,
            discharge_budget=self.budget,
            perturbation={} if level == "a" else self.perturbation,
        )

    def text(self, level: str) -> str:
        """The file's bytes as text: RoboTest's layout (``json.dump(..., indent=4)``) and a final newline."""
        return json.dumps(self.spec(level).to_json(), indent=4) + "\n"


def _grid(rng: random.Random) -> list[tuple[int, str, str, str]]:
    cells = list(itertools.product(BUDGETS, _CLASSES, _CLASSES, _CLASSES))
    rng.shuffle(cells)
    return cells


def _mission(rng: random.Random, waypoints: list[str], n: int) -> tuple[str, tuple[str, ...]]:
    start = rng.choice(waypoints)
    targets: list[str] = []
    previous = start
    for _ in range(n):
        target = rng.choice([w for w in waypoints if w != previous])
        targets.append(target)
        previous = target
    return start, tuple(targets)


def _perturbation(rng: random.Random, n: int, severity: str, kind: str) -> dict[str, Any]:
    """RoboTest's ``generate_list_of_perturbation_sequences`` for one severity, restricted to ``kind``."""
    tag = severity.lower()
    n_obstacles = 1 * (1 + n // 4) if kind in ("mixed", "obstacle") else 0
    n_battery = 3 * (1 + n // 4) if kind in ("mixed", "battery") else 0
    seqs: dict[str, list[dict[str, Any]]] = {f"Target{k}": [] for k in range(1, n + 1)}
    ratios = SEVERITIES[severity]
    free = list(seqs)  # targets without an obstacle: at most one per target
    for _ in range(n_obstacles):
        target = rng.choice(free)
        free.remove(target)
        seqs[target].append({"type": f"op_{tag}", "ratio": rng.choice(ratios)})
    room = dict.fromkeys(seqs, 3)  # at most three battery sets per target
    for _ in range(n_battery):
        target = rng.choice([t for t in seqs if room[t] > 0])
        room[target] -= 1
        seqs[target].append({"type": f"bp_{tag}", "ratio": rng.choice(ratios)})
    for entries in seqs.values():
        rng.shuffle(entries)
    return {
        "nPerturbations": n_obstacles + n_battery,
        "Obstacles": {f"op_{s.lower()}": n_obstacles if s == severity else 0 for s in _CLASSES},
        "BatterySets": {f"bp_{s.lower()}": n_battery if s == severity else 0 for s in _CLASSES},
        "perturbSeqs": seqs,
    }


def _test_id(budget: int, severity: str, kind: str, *, power_class: str, model: int, targets_class: str, n: int) -> str:
    return f"B{budget}_{severity}{_KIND_TAG[kind]}_{power_class}M{model}_{targets_class}T{n}"


def generate(count: int, seed: int, kinds: str = "mixed") -> list[GeneratedTest]:
    """Draw ``count`` tests with ``random.Random(seed)``: the same arguments give the same tests.

    Test k takes the k-th cell of RoboTest's (budget, model class, target class, severity) grid in a seeded
    shuffled order (so a count of 189 covers every cell once), then a model of its class and a target count of its
    class; a draw whose id an earlier test has is drawn again. ``kinds`` is one of :data:`KINDS`, or ``all`` to
    cycle through them (test k is of kind ``KINDS[k % 3]``).

    Raises:
        InputError: a count below 1, an unknown kind, or more tests than distinct ids can be drawn.
    """
    from arcus.runtime.domain import cp1

    if count < 1:
        raise InputError("arguments", "--count", f"expected 1 or more tests, got {count}")
    if kinds not in (*KINDS, "all"):
        raise InputError("arguments", "--perturbations", f"expected one of {', '.join(KINDS)}, all; got {kinds!r}")
    rng = random.Random(seed)
    classes = power_classes()
    waypoints = [w for w in sorted(cp1.default_map().waypoints, key=_waypoint_order) if w not in EXCLUDED_WAYPOINTS]
    grid = _grid(rng)
    tests: list[GeneratedTest] = []
    seen: set[str] = set()
    for k in range(count):
        budget, power_class, targets_class, severity = grid[k % len(grid)]
        kind = KINDS[k % len(KINDS)] if kinds == "all" else kinds
        for _ in range(_TRIES):
            model = rng.choice(classes[power_class])
            n = rng.choice(TARGET_CLASSES[targets_class])
            tid = _test_id(
                budget, severity, kind, power_class=power_class, model=model, targets_class=targets_class, n=n
            )
            if tid not in seen:
                break
        else:
            raise InputError("arguments", "--count", f"{count} tests: more than distinct ids can be drawn")
        seen.add(tid)
        start, targets = _mission(rng, waypoints, n)
        perturbation = _perturbation(rng, n, severity, kind)
        tests.append(
            GeneratedTest(tid, kind, severity, budget, model, power_class, targets_class, start, targets, perturbation)
        )
    return tests


def _waypoint_order(name: str) -> tuple[int, str]:
    """l1, l2, ..., l12: the map's order, whatever order the map file lists them in."""
    digits = name[1:]
    return (int(digits), name) if digits.isdigit() else (10**6, name)


def check_test(test: GeneratedTest, levels: tuple[str, ...] = SPEC_LEVELS) -> None:
    """Read every level's file back as ``arcus`` will: :func:`parse_spec`, the map's checks, the schedule.

    Raises:
        InputError: when a generated spec would be refused (a bug here, not bad input).
    """
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import parse_spec
    from arcus.runtime.harness.driver import schedule_of

    env = cp1.default_map()
    for level in levels:
        source = test.file_name(level)
        spec = parse_spec(json.loads(test.text(level)), source)
        spec.check_against(env, source)
        schedule_of(spec, source)


def write_specs(tests: list[GeneratedTest], out: Path, levels: tuple[str, ...] = SPEC_LEVELS) -> list[Path]:
    """Write each test's file of each level into ``out`` (created if missing); return the paths.

    Raises:
        InputError: when ``out`` is a file, or holds spec files of another draw (other names, or the same name
            with other content): a campaign runs every spec of a directory, so draws are never mixed.
    """
    if out.exists() and not out.is_dir():
        raise InputError(str(out), "", "not a directory")
    planned = [(out / t.file_name(level), t.text(level)) for t in tests for level in levels]
    names = {path.name for path, _ in planned}
    others = sorted(p.name for p in out.glob("*.json") if p.name not in names) if out.is_dir() else []
    if others:
        raise InputError(
            str(out), "", f"holds {len(others)} other spec files ({others[0]}, ...); generate into an empty directory"
        )
    for path, text in planned:
        if path.exists() and path.read_text(encoding="utf-8") != text:
            raise InputError(
                str(path), "", "exists with other content (another draw); generate into an empty directory"
            )
    out.mkdir(parents=True, exist_ok=True)
    for path, text in planned:
        path.write_text(text, encoding="utf-8")
    return [path for path, _ in planned]


def parse_levels(text: str) -> tuple[str, ...]:
    """Parse ``--levels`` (a subset of a, b, c, d; level o runs from c's file).

    Raises:
        InputError: naming the level that is not one of a, b, c, d.
    """
    return tuple(parse_level_list(text, SPEC_LEVELS))


def register(kinds: Any) -> None:
    """Add ``arcus harness generate``."""
    p = kinds.add_parser(
        "generate",
        help="write RoboTest-form test specs drawn by RoboTest's rules (seeded)",
        description="Draw COUNT tests by RoboTest's rules and write one spec file per test and level into OUT: "
        "B{budget}_{severity}P_{class}M{model}_{class}T{n}_{level}.json (P: mixed, OP: obstacles only, "
        "BP: battery sets only). The same seed gives the same files.",
    )
    p.add_argument("--count", type=int, required=True, metavar="N", help="the number of tests")
    p.add_argument("--seed", type=int, default=0, help="the draw's seed (default 0)")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="the directory to write (created if missing)")
    p.add_argument(
        "--perturbations",
        default="mixed",
        choices=(*KINDS, "all"),
        help="mixed: obstacles and battery sets (RoboTest's); obstacle or battery: one kind only; "
        "all: the three in turn (default mixed)",
    )
    p.add_argument("--levels", default="a,b,c,d", help="comma-separated levels to write files for (default a,b,c,d)")
    p.add_argument("--json", action="store_true", help="print each test (id, kind, budget, model, mission) as JSON")
    p.set_defaults(handler=_generate)


def _generate(args: argparse.Namespace) -> int:
    levels = parse_levels(args.levels)
    tests = generate(args.count, args.seed, args.perturbations)
    for test in tests:
        check_test(test, levels)
    paths = write_specs(tests, Path(args.out), levels)
    if args.json:
        rows = [
            {
                "id": t.id,
                "kind": t.kind,
                "severity": t.severity.lower(),
                "budget": t.budget,
                "power_model": t.power_model,
                "power_class": t.power_class.lower(),
                "start": t.start,
                "targets": list(t.targets),
                "perturbations": t.perturbation["nPerturbations"],
            }
            for t in tests
        ]
        print(json.dumps({"out": str(args.out), "files": len(paths), "tests": rows}, indent=2))
    else:
        print(f"wrote {len(paths)} spec files ({len(tests)} tests x {len(levels)} levels) to {args.out}")
    return 0
