"""Native planner against Storm: the same optimum on a grid of small problems (CP1 map and the paper's map)."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from arcus.runtime.cli.main import main
from arcus.runtime.domain.cp1 import default_map
from arcus.runtime.domain.envmap import EnvMap, load_map
from arcus.runtime.planning.native import plan_native
from arcus.runtime.planning.plan import evaluate
from arcus.runtime.planning.problem import FrontConfig, OperationsView, PlanningProblem, PowerView, build_problem
from arcus.runtime.planning.storm_backend import plan_storm

pytestmark = pytest.mark.integration

DATA = Path(__file__).resolve().parents[2] / "unit" / "planning" / "data"


def front(n: int, seed: int) -> list[FrontConfig]:
    """A seeded synthetic front: speed in [0.3, 1.0] m/s, power rising with speed squared."""
    rng = random.Random(seed)
    return [
        FrontConfig(i, 15 + 60 * v * v * rng.uniform(0.8, 1.2), v, i) for i in range(n) for v in [rng.uniform(0.3, 1)]
    ]


def paper() -> EnvMap:
    """The paper's 5-location map."""
    return load_map(DATA / "paper_map.json")


def make(env: EnvMap, seed: int) -> PlanningProblem:
    """A random small problem; on CP1's map half of them start low on charge so charging matters."""
    rng = random.Random(seed)
    cp1 = "l10" in env.waypoints
    nodes = sorted(env.waypoints)
    floor, cap, unit = (3255.0, 8000.0, 200.0) if cp1 else (500.0, 3000.0, 50.0)
    charge = rng.uniform(floor, floor + 900) if cp1 and seed % 2 else rng.uniform(floor, cap)
    return build_problem(
        env,
        front(rng.randint(1, 4), seed),
        rng.choice(nodes),
        [rng.choice(nodes) for _ in range(rng.randint(1, 2))],
        charge,
        reconfs=rng.randint(0, 2),
        heading=rng.uniform(-3.14, 3.14),
        operations=OperationsView(0.3, rng.choice([0.0, 2.0, 5.0]), 69.9555),
        power=PowerView(cap, floor, unit),
    )


def assert_agree(p: PlanningProblem) -> None:
    native, storm = plan_native(p), plan_storm(p)
    assert native.status == storm.status, (native.reason, storm.reason)
    if native.status == "ok":
        assert native.time_s == pytest.approx(storm.stats["storm_value"], rel=1e-6)
        # The scheduler read back is a valid plan with that same time.
        assert storm.time_s == pytest.approx(storm.stats["storm_value"], rel=1e-6)
        assert evaluate(p, storm.actions).status == "ok"


@pytest.mark.parametrize("seed", range(12))
def test_paper_map(seed: int) -> None:
    """On the paper's 5-location map, native and Storm find the same minimum expected time."""
    assert_agree(make(paper(), seed))


@pytest.mark.parametrize("seed", range(100, 112))
def test_cp1_map(seed: int) -> None:
    """On CP1's map with its stations (charging in play), native and Storm agree."""
    assert_agree(make(default_map(), seed))


def test_paper_experiment_shape() -> None:
    """The paper's set-up (l1 to l5, 10 configurations, 2 reconfigurations): same optimum."""
    p = build_problem(paper(), front(10, 7), "l1", ["l5"], 1100, reconfs=2, power=PowerView(32560, 500, 10))
    assert_agree(p)


def test_infeasible_agrees() -> None:
    """Too little charge and no station: both say infeasible."""
    p = build_problem(paper(), front(3, 1), "l1", ["l5"], 520, power=PowerView(32560, 500, 10))
    assert plan_native(p).status == plan_storm(p).status == "infeasible"


def test_cli_storm_backend(capsys: pytest.CaptureFixture[str]) -> None:
    """``arcus plan --backend storm --json`` prints Storm's plan with the same time as native."""
    args = ["plan", "--map", str(DATA / "paper_map.json"), "--configs", str(DATA / "config_list.json"),
            "--start", "l1", "--targets", "l5", "--charge", "1500", "--floor", "500", "--reconfs", "1",
            "--quantum", "20", "--json"]  # fmt: skip
    assert main([*args, "--backend", "storm"]) == 0
    storm = json.loads(capsys.readouterr().out)
    assert main([*args, "--backend", "native"]) == 0
    native = json.loads(capsys.readouterr().out)
    assert storm["status"] == native["status"] == "ok"
    assert storm["time_s"] == pytest.approx(native["time_s"], rel=1e-6)


@pytest.mark.parametrize("k", [0, 1, 2, 3])
@pytest.mark.parametrize("seed", [200, 201, 202])
def test_cp1_charge_limited_several_k(k: int, seed: int) -> None:
    """Low on charge on CP1's map (charging stops needed), native and Storm agree for K = 0..3."""
    rng = random.Random(seed)
    nodes = sorted(default_map().waypoints)
    p = build_problem(
        default_map(),
        front(rng.randint(3, 5), seed),
        "l1",
        [rng.choice(nodes) for _ in range(3)],
        3255.0 + rng.uniform(100, 600),
        reconfs=k,
        operations=OperationsView(0.3, 5.0, 69.9555),
        power=PowerView(8000.0, 3255.0, 200.0),
    )
    native = plan_native(p)
    assert any(s.kind == "charge" for s in native.steps) or native.status == "infeasible"
    assert_agree(p)


def test_cp1_many_configs_charge_limited() -> None:
    """Twenty configurations, K = 2, charging needed on CP1's map: native and Storm find the same optimum."""
    p = build_problem(default_map(), front(20, 9), "l1", ["l10", "l5"], 3700, reconfs=2,
                      power=PowerView(8000.0, 3255.0, 100.0))  # fmt: skip
    assert_agree(p)
