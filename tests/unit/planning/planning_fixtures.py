"""Small problems shared by the planning unit tests (imported by name: pytest puts this folder on sys.path)."""

from __future__ import annotations

import random
from collections.abc import Sequence
from pathlib import Path

from hypothesis import strategies as st

from arcus.runtime.domain.cp1 import default_map
from arcus.runtime.domain.envmap import EnvMap, load_map
from arcus.runtime.planning.problem import FrontConfig, OperationsView, PlanningProblem, PowerView, build_problem

DATA = Path(__file__).parent / "data"


def paper_map() -> EnvMap:
    """The paper's 5-location map (l1..l5, no stations)."""
    return load_map(DATA / "paper_map.json")


def cp1_map() -> EnvMap:
    """CP1's 12-waypoint map with 4 stations."""
    return default_map()


def synthetic_front(n: int, seed: int) -> list[FrontConfig]:
    """A seeded front: speed uniform in [0.3, 1.0] m/s, power rising with speed squared (W)."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        v = rng.uniform(0.3, 1.0)
        out.append(FrontConfig(i, 15 + 60 * v * v * rng.uniform(0.8, 1.2), v, i << 3))
    return out


def problem(
    env: EnvMap,
    front: Sequence[FrontConfig],
    start: str,
    targets: Sequence[str],
    charge: float,
    *,
    reconfs: int = 1,
    floor: float = 3255.0,
    capacity: float = 32560.0,
    quantum: float = 0.0,
    reconf_time: float = 5.0,
    heading: float = 0.0,
    blocked: Sequence[tuple[str, str]] = (),
) -> PlanningProblem:
    """Build a problem with Arcus's default rates."""
    return build_problem(
        env,
        front,
        start,
        targets,
        charge,
        reconfs=reconfs,
        heading=heading,
        blocked=blocked,
        operations=OperationsView(0.3, reconf_time, 69.9555),
        power=PowerView(capacity, floor, quantum),
    )


@st.composite
def cp1_problems(
    draw: st.DrawFn,
    start: str,
    stops: str,
    *,
    configs: int,
    charge: tuple[float, float],
    reconfs: int,
    targets: int,
    quantums: Sequence[float] = (0.0,),
    reconf_times: Sequence[float] = (5.0,),
) -> PlanningProblem:
    """Random problems on CP1's map from ``start``: 1 to ``targets`` targets drawn from ``stops`` (waypoint names
    with spaces between), a seeded front of 1 to ``configs`` configurations, a charge in ``charge``, 0 to
    ``reconfs`` reconfigurations, and a quantum and a reconfiguration time (mWh, s) drawn from those given."""
    front = synthetic_front(draw(st.integers(1, configs)), draw(st.integers(0, 10_000)))
    return problem(
        cp1_map(),
        front,
        start,
        draw(st.lists(st.sampled_from(stops.split()), min_size=1, max_size=targets)),
        draw(st.floats(*charge)),
        reconfs=draw(st.integers(0, reconfs)),
        quantum=float(draw(st.sampled_from(list(quantums)))),
        reconf_time=float(draw(st.sampled_from(list(reconf_times)))),
    )
