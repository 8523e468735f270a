"""Front files, views and the aggregator: validated once, at the edge."""

from __future__ import annotations

from typing import Any

import pytest
from planning_fixtures import DATA, cp1_map, paper_map, problem, synthetic_front

from arcus.runtime.errors import InputError
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.plan import plan_instructions
from arcus.runtime.planning.problem import MWH_PER_JOULE, load_front, parse_front


class TestFront:
    def test_cp1_config_list(self) -> None:
        """CP1's config_list.json reads: watts, m/s, and the id as bitmask when none is given."""
        front = load_front(DATA / "config_list.json")
        assert len(front) == 14
        assert front[0].id == 1
        assert front[0].bitmask == 1
        assert front[0].drain == pytest.approx(front[0].power_w * MWH_PER_JOULE)

    def test_bitmask_from_options(self) -> None:
        """An entry's options give its configuration bitmask."""
        data = {"configurations": [{"config_id": 0, "power_load_w": 5, "speed": 1, "options": {"kinect": 1, "gps": 0}}]}
        assert parse_front(data)[0].bitmask == 2

    @pytest.mark.parametrize(
        ("data", "words"),
        [
            ({"configurations": []}, "empty"),
            ({}, "configurations"),
            ({"configurations": [{"config_id": 0, "power_load_w": -1, "speed": 1}]}, ">= 0"),
            ({"configurations": [{"config_id": 0, "power_load_w": 1, "speed": 0}]}, "> 0"),
            ({"configurations": [{"config_id": 0, "speed": 1}]}, "power_load"),
            ({"configurations": [{"config_id": 0, "power_load_w": 1, "speed": 1}] * 2}, "twice"),
            ({"configurations": [{"config_id": 0, "power_load_w": 1, "speed": 1, "options": {"x": 1}}]}, "unknown"),
        ],
    )
    def test_bad_front(self, data: dict[str, Any], words: str) -> None:
        """A malformed front raises InputError naming what is wrong."""
        with pytest.raises(InputError, match=words):
            parse_front(data)


class TestAggregate:
    @pytest.mark.parametrize(
        ("kwargs", "words"),
        [
            ({"start": "zz"}, "unknown waypoint"),
            ({"targets": ["l2", "zz"]}, "unknown waypoint"),
            ({"targets": []}, "no targets"),
            ({"charge": -1.0}, ">= 0"),
            ({"charge": 40000.0}, "above the capacity"),
            ({"floor": 40000.0}, "floor"),
            ({"reconfs": -1}, "reconfs"),
        ],
    )
    def test_rejects(self, kwargs: dict[str, Any], words: str) -> None:
        """Unknown waypoints, impossible charges and negative K are input errors."""
        args: dict[str, Any] = {"start": "l1", "targets": ["l2"], "charge": 9000.0} | kwargs
        with pytest.raises(InputError, match=words):
            problem(
                cp1_map(), synthetic_front(2, 0), args.pop("start"), args.pop("targets"), args.pop("charge"), **args
            )

    def test_quantum_rounds_conservatively(self) -> None:
        """On a battery grid the charge and capacity round down and the floor rounds up."""
        p = problem(paper_map(), synthetic_front(2, 0), "l1", ["l5"], 1234.0, floor=101, capacity=5050, quantum=100)
        assert (p.charge, p.floor, p.capacity) == (1200, 200, 5000)


def test_plan_instructions() -> None:
    """A plan becomes SetConfig with the bitmask, MoveAbsH per edge at the configuration's speed, and Charge."""
    front = synthetic_front(4, 7)
    p = problem(cp1_map(), front, "l1", ["l4", "l8"], 4000, reconfs=1)
    plan = plan_native(p)
    ins = plan_instructions(p, plan)
    moves = [i for i in ins if i.op == "MoveAbsH"]
    assert len(moves) == sum(len(leg.path) - 1 for leg in plan.legs)
    assert {i.op for i in ins} <= {"SetConfig", "MoveAbsH", "Charge"}
    assert any(i.op == "Charge" for i in ins)
    for i in ins:
        if i.op == "SetConfig":
            assert int(i.args[0]) in {c.bitmask for c in front}
    last = p.map.waypoints["l8"]
    assert moves[-1].args[:2] == (last.x, last.y)
