"""The daemon's wait for a component apart (runtime/loop/apart.py ApartOutputs), without a bus: what it routes, in
which order, and what it drops."""

from __future__ import annotations

import asyncio

import structlog

from arcus.runtime.bus.security import COMPONENTS
from arcus.runtime.cli.component_command import APART_CHOICES
from arcus.runtime.loop.apart import APART_KEYS, ApartOutputs
from arcus.runtime.loop.dataflow import APART
from arcus.runtime.loop.flow import Answered, Await
from arcus.runtime.loop.member import Inbox
from arcus.runtime.messages import Battery, Frontier, Message, PlanMessage, Problem, Produced, Turn
from arcus.runtime.ports import LivelinessChange, Sample

KEY = "arcus/r/bot/"


def _sample(key: str, message: Message) -> Sample:
    return Sample(KEY + key, message.model_dump_json().encode(), message.SCHEMA, 0)


def _problem(seq: int) -> Problem:
    return Problem(sim_time=1.0, kind="energy", graph_id="p1", detail="", version=3, seq=seq, source="energy_predictor")


def _plan(seq: int, graph: str) -> PlanMessage:
    return PlanMessage(
        sim_time=1.0,
        trigger="energy",
        for_graph="p1",
        graph_id=graph,
        status="ok",
        planning_wall_s=0.0,
        problem_sim_time=1.0,
        seq=seq,
        source="planner",
    )


def _frontier(consumed: Problem, *outputs: PlanMessage) -> Frontier:
    produced = [Produced(key="plan/plans", source=o.source, seq=o.seq) for o in outputs]
    return Frontier(
        sim_time=1.0,
        consumed_key="analysis/problems",
        consumed_source=consumed.source,
        consumed_seq=consumed.seq,
        outputs=produced,
        source="planner",
        seq=1,
    )


def _apart(lost: list[str] | None = None) -> ApartOutputs:
    apart = ApartOutputs(frozenset({"planner"}), (lost if lost is not None else []).append)
    apart.liveliness("planner", LivelinessChange("arcus/r/bot/alive/planner", alive=True))
    return apart


def test_the_outputs_come_once_the_frontier_and_each_listed_output_have() -> None:
    """The frontier may overtake its plan (another key): the wait returns only once both are there."""
    apart = _apart()
    problem, plan = _problem(7), _plan(1, "p2")

    async def scenario() -> object:
        waiting = asyncio.create_task(apart.wait(Await("planner", "analysis/problems", problem)))
        apart.take(_sample("frontier/planner", _frontier(problem, plan)), "frontier/planner")
        await asyncio.sleep(0)
        assert not waiting.done()  # the plan it lists has not come
        apart.take(_sample("plan/plans", plan), "plan/plans")
        return await waiting

    outputs = asyncio.run(scenario())
    assert outputs == Answered([("plan/plans", plan)])


def test_a_frontier_with_no_outputs_is_an_empty_answer() -> None:
    """A merged problem: the planner published nothing for it."""
    apart = _apart()
    problem = _problem(8)
    apart.take(_sample("frontier/planner", _frontier(problem)), "frontier/planner")
    assert asyncio.run(apart.wait(Await("planner", "analysis/problems", problem))) == Answered([])


def test_a_component_that_goes_away_is_said_once_and_ends_the_wait() -> None:
    """Its token drops while the loop waits: the wait answers None, the loss is told once."""
    lost: list[str] = []
    apart = _apart(lost)

    async def scenario() -> object:
        waiting = asyncio.create_task(apart.wait(Await("planner", "analysis/problems", _problem(9))))
        await asyncio.sleep(0)
        apart.liveliness("planner", LivelinessChange("arcus/r/bot/alive/planner", alive=False))
        return await waiting

    assert asyncio.run(scenario()) is None
    assert lost == ["planner"]
    assert apart.missing() == ["planner"]


def test_bad_samples_are_logged_with_key_and_source_and_dropped() -> None:
    """Bytes that are no frontier, and a frontier signed by another component: logged, dropped, nothing routed."""
    apart = _apart()
    problem = _problem(10)
    forged = _frontier(problem).model_copy(update={"source": "executor"})
    with structlog.testing.capture_logs() as logs:
        apart.take(Sample(KEY + "frontier/planner", b"{not json", "arcus.Frontier", 0), "frontier/planner")
        apart.take(_sample("frontier/planner", forged), "frontier/planner")
        apart.rejections.flush()
    rejected = [e for e in logs if e["event"] == "apart_rejected"]
    assert [e["key"] for e in rejected][:2] == [KEY + "frontier/planner"] * 2
    assert any("executor" in str(e) for e in rejected)

    async def bounded() -> object:
        async with asyncio.timeout(0.2):
            return await apart.wait(Await("planner", "analysis/problems", problem))

    try:
        asyncio.run(bounded())
        raise AssertionError("a forged frontier was taken")
    except TimeoutError:
        pass


def test_the_cli_the_loop_and_the_runner_name_the_same_components() -> None:
    """`arcus component`'s choices (named without importing the loop) are the loop's, the runner's and the
    security table's (each its own identity and grants; the bus layer cannot import the loop's table)."""
    assert set(APART_CHOICES) == set(APART) == set(APART_KEYS) == set(COMPONENTS)
    for name, (_, outputs) in APART_KEYS.items():  # every key a component publishes apart is granted to it
        granted = COMPONENTS[name][0]
        assert all(any(g == k or (g.endswith("/**") and k.startswith(g[:-2])) for g in granted) for k in outputs)


def _turn(key: str, source: str, seq: int) -> Turn:
    return Turn(sim_time=1.0, call="step", input_key=key, input_source=source, input_seq=seq, now=1.0, seq=1)


def test_a_turn_taker_handles_what_it_is_handed_and_drops_what_the_loop_passed_by() -> None:
    """A probe apart holds the robot's messages: the one a turn names comes out (waiting for it if it is still on
    its way), and those before it on the same key that the loop never handed over are dropped, not handled later."""
    inbox = Inbox()

    def battery(seq: int) -> Battery:
        return Battery(
            sim_time=float(seq),
            seq=seq,
            source="robot_sim",
            charge_mwh=1.0,
            capacity_mwh=2.0,
            charging=False,
            power_w=1.0,
            config=0,
        )

    async def scenario() -> list[int]:
        for seq in (1, 2, 3):
            inbox.put("sim/battery", battery(seq))
        got = [(await inbox.take(_turn("sim/battery", "robot_sim", 3))).seq]  # 1 and 2 were passed by
        waiting = asyncio.create_task(inbox.take(_turn("sim/battery", "robot_sim", 4)))
        await asyncio.sleep(0)
        assert not waiting.done()  # not come yet
        inbox.put("sim/battery", battery(4))
        got.append((await waiting).seq)
        late = asyncio.create_task(inbox.take(_turn("sim/battery", "robot_sim", 2)))
        await asyncio.sleep(0)
        assert not late.done()  # dropped: it never comes out
        late.cancel()
        return got

    assert asyncio.run(scenario()) == [3, 4]
