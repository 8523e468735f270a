"""Validation at the edge: whatever bytes arrive, decoding gives a valid message or an InputError, nothing else."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arcus.runtime import messages
from arcus.runtime.errors import InputError
from arcus.runtime.messages import Message, decode

CLASSES = sorted(
    (c for c in vars(messages).values() if isinstance(c, type) and issubclass(c, Message) and c is not Message),
    key=lambda c: c.SCHEMA,
)

_NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, -1.0, 0.0, 2**63, -(2**63), 10**30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
)
_SCALARS = st.one_of(st.none(), st.booleans(), _NUMBERS, st.text(max_size=20))
_JSON = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)),
    max_leaves=20,
)


def _payload(cls: type[Message]) -> st.SearchStrategy[bytes]:
    """Objects with the class's own field names (so validators run), random values, sometimes a stray field."""
    names = st.sampled_from(sorted(cls.model_fields))
    body = st.dictionaries(st.one_of(names, st.text(max_size=8)), _JSON, max_size=len(cls.model_fields) + 2)
    raw = st.one_of(body, _JSON).map(lambda v: json.dumps(v, allow_nan=True).encode())
    return st.one_of(raw, st.binary(max_size=64))


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.SCHEMA)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_decoding_never_raises_anything_but_input_error(cls: type[Message], data: st.DataObject) -> None:
    """Every message type: random payloads (non-finite and huge numbers, wrong types, garbage bytes) are either a
    message with a finite, non-negative sim_time and this build's schema version, or an InputError."""
    payload = data.draw(_payload(cls))
    try:
        message = decode(cls, payload, "arcus/r/bot/x/y")
    except InputError:
        return
    assert math.isfinite(message.sim_time)
    assert message.sim_time >= 0
    assert message.schema_version == messages.SCHEMA_VERSION
