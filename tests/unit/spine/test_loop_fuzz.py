"""One input never breaks the loop: every inbound telemetry type, generated and mutated, fed to a running mission.

`test_decode_fuzz.py` checks the edge (whatever bytes arrive, a valid message or an InputError). This checks what is
behind it: a message that passes the edge, signed as the robot's, is consumed by the probes, gauges, model,
analyzers, planner and executor of a mission under way without any of them raising. Bounded here;
`benchmarks/robustness.py --parts fuzz --full` sends 1,000 of each over Zenoh to a running daemon.
"""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arcus.runtime.clock import ManualClock
from arcus.runtime.domain import cp1
from arcus.runtime.errors import InputError
from arcus.runtime.evaluation.fuzzing import INBOUND, Inbound, payloads
from arcus.runtime.loop.dataflow import Loop, build_loop
from arcus.runtime.loop.flow import Offload, Publish, Query, run_flow
from arcus.runtime.messages import EffectReply, MissionStart, decode
from arcus.runtime.settings import ArcusSettings

TELEMETRY = [i for i in INBOUND if i.kind == "telemetry"]


def _answer(request: Any) -> Any:
    """The robot obeys every query; offloaded work runs here."""
    if isinstance(request, Query):
        return EffectReply(sim_time=request.request.sim_time, ok=True)
    if isinstance(request, Offload):
        return request.work()
    assert isinstance(request, Publish)
    return None


def _mission() -> Loop:
    loop = build_loop(cp1.default_map(), ArcusSettings(), ManualClock())
    reply = run_flow(loop.start(MissionStart(sim_time=0.0, spec=cp1.default_spec().to_json())), _answer)
    assert reply.ok
    return loop


@pytest.mark.parametrize("inbound", TELEMETRY, ids=lambda i: i.key)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_message_past_the_edge_never_raises_in_the_loop(inbound: Inbound, data: st.DataObject) -> None:
    """Each telemetry type: generated and mutated payloads signed as the robot's are refused at the edge or consumed
    by a mission under way; no component raises, and the model's time stays finite."""
    loop = _mission()
    batch = st.lists(payloads(inbound, source="robot_sim"), min_size=1, max_size=3)
    for payload in data.draw(batch):
        try:
            message = decode(inbound.cls, payload, inbound.key)
        except InputError:
            continue
        run_flow(loop.feed(inbound.key, message), _answer)
    assert loop.sim_time < 1e9
