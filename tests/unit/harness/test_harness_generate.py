"""``arcus harness generate``: RoboTest's rules, seeded, files Arcus and RoboTest both read."""

from __future__ import annotations

import itertools
import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from arcus.runtime.cli.main import main
from arcus.runtime.domain import cp1
from arcus.runtime.domain.spec import load_spec
from arcus.runtime.evaluation.generate import (
    BUDGETS,
    SEVERITIES,
    TARGET_CLASSES,
    GeneratedTest,
    generate,
    power_classes,
    write_specs,
)
from arcus.runtime.harness.driver import schedule_of

NAME = re.compile(
    r"^B(?P<budget>\d+)_(?P<sev>Easy|Medium|Hard)(?P<tag>P|OP|BP)_(?P<pclass>Easy|Medium|Hard)M(?P<model>\d+)"
    r"_(?P<tclass>Easy|Medium|Hard)T(?P<n>\d+)_(?P<level>[abcd])\.json$"
)


@pytest.fixture(scope="module")
def grid() -> list[GeneratedTest]:
    """189 tests, the three kinds in turn: every (budget, model class, target class, severity) cell once."""
    return generate(189, 7, "all")


def labels(test: GeneratedTest) -> dict[str, list[str]]:
    """Each target's perturbation types, in order."""
    return {t: [e["type"] for e in entries] for t, entries in test.perturbation["perturbSeqs"].items()}


class TestDeterminism:
    """The same seed gives the same files byte for byte; another seed another draw."""

    def test_same_seed_same_bytes(self, tmp_path: Path) -> None:
        """Two runs of ``generate --count 20 --seed 3`` write identical directories."""
        for name in ("one", "two"):
            assert main(["harness", "generate", "--count", "20", "--seed", "3", "-o", str(tmp_path / name)]) == 0
        one = {p.name: p.read_bytes() for p in (tmp_path / "one").iterdir()}
        two = {p.name: p.read_bytes() for p in (tmp_path / "two").iterdir()}
        assert len(one) == 80
        assert one == two

    def test_another_seed_another_draw(self) -> None:
        """Seeds 3 and 4 draw different tests."""
        assert [t.id for t in generate(20, 3)] != [t.id for t in generate(20, 4)]

    def test_a_larger_count_extends_a_smaller_one(self) -> None:
        """The first 5 of 30 tests are the 5 of ``--count 5``: a campaign can grow."""
        assert generate(30, 9)[:5] == generate(5, 9)


class TestRoboTestRules:
    """Budgets, classes, target counts, severities and perturbation counts as RoboTest drew them."""

    def test_every_grid_cell_once(self, grid: list[GeneratedTest]) -> None:
        """189 tests cover the 7 budgets x 3 model classes x 3 target classes x 3 severities exactly once."""
        cells = Counter((t.budget, t.power_class, t.targets_class, t.severity) for t in grid)
        assert len(cells) == 189
        assert set(cells.values()) == {1}
        assert {t.budget for t in grid} == set(BUDGETS)

    def test_models_and_target_counts_of_their_class(self, grid: list[GeneratedTest]) -> None:
        """The model is of its class in ``power_model_difficulty.json``; the count of targets of its class."""
        classes = power_classes()
        assert sorted(len(ids) for ids in classes.values()) == [14, 33, 53]
        for t in grid:
            assert t.power_model in classes[t.power_class]
            assert len(t.targets) in TARGET_CLASSES[t.targets_class]

    def test_waypoints(self, grid: list[GeneratedTest]) -> None:
        """Never l11 or l12; the first target is not the start; neighbouring targets differ."""
        for t in grid:
            route = [t.start, *t.targets]
            assert not {"l11", "l12"} & set(route)
            assert all(a != b for a, b in itertools.pairwise(route))

    def test_perturbation_counts_per_test_and_per_target(self, grid: list[GeneratedTest]) -> None:
        """1 x (1 + n // 4) obstacles and 3 x (1 + n // 4) battery sets (those of the kind), one severity, at most
        one obstacle and three battery sets per target, ratios of the severity."""
        for t in grid:
            n = len(t.targets)
            seqs = labels(t)
            every = [x for entries in seqs.values() for x in entries]
            sev = t.severity.lower()
            want_op = 1 + n // 4 if t.kind in ("mixed", "obstacle") else 0
            want_bp = 3 * (1 + n // 4) if t.kind in ("mixed", "battery") else 0
            assert Counter(every) == Counter({f"op_{sev}": want_op, f"bp_{sev}": want_bp}) - Counter()
            assert all(entries.count(f"op_{sev}") <= 1 and entries.count(f"bp_{sev}") <= 3 for entries in seqs.values())
            ratios = {e["ratio"] for entries in t.perturbation["perturbSeqs"].values() for e in entries}
            assert ratios <= set(SEVERITIES[t.severity])
            assert t.perturbation["nPerturbations"] == want_op + want_bp
            assert t.perturbation["Obstacles"][f"op_{sev}"] == want_op
            assert t.perturbation["BatterySets"][f"bp_{sev}"] == want_bp
            assert sum(t.perturbation["Obstacles"].values()) + sum(t.perturbation["BatterySets"].values()) == len(every)

    def test_each_targets_list_is_shuffled(self, grid: list[GeneratedTest]) -> None:
        """Where a target has an obstacle and battery sets, the obstacle comes first in some and later in others."""
        places = {entries.index(x) for t in grid for entries in labels(t).values() for x in entries if x[:2] == "op"}
        mixed = [e for t in grid for e in labels(t).values() if len({x[:2] for x in e}) == 2]
        assert mixed
        assert len(places) > 1


class TestFiles:
    """One file per level in RoboTest's form, read by ``load_spec`` and ``schedule_of``; ids by kind."""

    def test_files_read_back_and_agree_across_levels(self, grid: list[GeneratedTest], tmp_path: Path) -> None:
        """Every file parses, passes the map's checks and gives a schedule; b, c and d hold the same perturbations
        and the same mission as a, which has none (as in RoboTest)."""
        paths = write_specs(grid, tmp_path)
        assert len(paths) == 4 * len(grid)
        env = cp1.default_map()
        by_test: dict[str, dict[str, Any]] = {}
        for path in paths:
            match = NAME.match(path.name)
            assert match, path.name
            spec = load_spec(path)
            spec.check_against(env, str(path))
            schedule = schedule_of(spec, str(path))
            assert spec.level == match["level"]
            assert (spec.discharge_budget, spec.power_model) == (int(match["budget"]), int(match["model"]))
            assert len(spec.targets) == int(match["n"])
            by_test.setdefault(path.stem.rpartition("_")[0], {})[spec.level] = (spec, len(schedule))
        assert len(by_test) == len(grid)
        for levels in by_test.values():
            a, _ = levels["a"]
            assert a.perturbation == {}
            for level in "bcd":
                spec, n = levels[level]
                assert (spec.start, spec.targets, spec.perturbation) == (
                    a.start,
                    a.targets,
                    levels["b"][0].perturbation,
                )
                assert n == spec.perturbation["nPerturbations"]

    def test_kind_in_the_name_and_in_the_content(self, grid: list[GeneratedTest]) -> None:
        """P mixed, OP obstacles only, BP battery sets only; the counts of b's file say the same; no two ids equal."""
        tags = {"mixed": "P", "obstacle": "OP", "battery": "BP"}
        for t in grid:
            match = NAME.match(t.file_name("b"))
            assert match
            assert match["tag"] == tags[t.kind]
            body = json.loads(t.text("b"))["perturbation"]
            has = (sum(body["Obstacles"].values()) > 0, sum(body["BatterySets"].values()) > 0)
            assert has == {"mixed": (True, True), "obstacle": (True, False), "battery": (False, True)}[t.kind]
        assert len({t.id for t in grid}) == len(grid)

    def test_same_layout_as_robotests_own_spec(self, cp1_reference: Path) -> None:
        """The keys, at every depth, are those of RoboTest's ``b_M71_B100_1T_EasyP.json``."""

        def shape(x: Any) -> Any:
            if isinstance(x, dict):
                return {k: shape(v) for k, v in x.items() if not k.startswith("Target")}
            return type(x).__name__ if not isinstance(x, float) else "int"

        theirs = json.loads((cp1_reference / "test_specs" / "b_M71_B100_1T_EasyP.json").read_text())
        ours = json.loads(generate(1, 0, "mixed")[0].text("b"))
        assert shape(ours) == shape(theirs)
        assert list(ours["perturbation"]) == list(theirs["perturbation"])


class TestBadInput:
    """One line naming the problem, exit 2."""

    @pytest.mark.parametrize(
        ("args", "needle"),
        [
            (["--count", "0"], "--count: expected 1 or more"),
            (["--count", "2", "--levels", "a,o"], "--levels: unknown level 'o'"),
        ],
    )
    def test_bad_arguments(
        self, args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
    ) -> None:
        """A count below 1 or a level without a spec file of its own is refused."""
        assert main(["harness", "generate", *args, "-o", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        assert needle in err[0]
        assert not (tmp_path / "out").exists()

    def test_another_draw_in_the_directory_is_refused(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """Rerunning the same draw is fine; another seed into the same directory would mix two campaigns."""
        out = str(tmp_path)
        assert main(["harness", "generate", "--count", "2", "--seed", "1", "-o", out]) == 0
        assert main(["harness", "generate", "--count", "2", "--seed", "1", "-o", out]) == 0
        before = sorted(p.name for p in tmp_path.iterdir())
        assert main(["harness", "generate", "--count", "2", "--seed", "2", "-o", out]) == 2
        assert "other spec files" in capsys.readouterr().err
        assert sorted(p.name for p in tmp_path.iterdir()) == before
