"""decode's fast path: a payload skips the parse-and-walk for non-finite numbers only when it cannot hold one."""

from __future__ import annotations

import json
import math

from hypothesis import given
from hypothesis import strategies as st

from arcus.runtime.messages.codec import _maybe_not_finite

_NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers().map(str),
    st.from_regex(r"-?(0|[1-9][0-9]{0,399})(\.[0-9]{1,20})?([eE][-+]?[0-9]{1,4})?", fullmatch=True),
)


@given(st.lists(_NUMBER_TEXT, min_size=1, max_size=20))
def test_a_payload_said_clean_holds_only_finite_numbers(numbers: list[str]) -> None:
    """Whatever the literals (long, with exponents of any size), a payload not flagged parses to finite numbers only."""
    payload = ("{" + '"source": "robot_sim", "ranges": [' + ", ".join(numbers) + "]}").encode()
    if not _maybe_not_finite(payload):
        values = json.loads(payload)["ranges"]
        assert all(math.isfinite(float(v)) for v in values)


def test_every_non_finite_literal_is_flagged() -> None:
    """NaN, the infinities and literals beyond the float range all take the slow path that names them."""
    for text in ("NaN", "Infinity", "-Infinity", "1e400", "1E+309", "-2.5e-400", "1" * 310, "9" * 400 + ".5"):
        assert _maybe_not_finite(f'{{"x": {text}}}'.encode()), text


def test_our_own_messages_take_the_fast_path() -> None:
    """A typical scan, as the robot writes it, is not flagged."""
    payload = json.dumps({"sim_time": 12.34, "ranges": [1.2345678 * i for i in range(61)], "source": "robot_sim"})
    assert not _maybe_not_finite(payload.encode())
