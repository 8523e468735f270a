"""Instruction graphs: CP1's text form, built and parsed back."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from arcus.runtime.errors import InputError
from arcus.runtime.planning.instructions import Instruction, format_graph, parse_graph

CP1_INSTRUCTIONS = Path(__file__).parent / "data" / "instructions-all.json"

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
instruction = st.one_of(
    st.builds(lambda a: Instruction("MoveAbsH", a), st.tuples(finite, finite, finite, finite)),
    st.builds(lambda c: Instruction("SetConfig", (float(c),)), st.integers(0, (1 << 20) - 1)),
    st.builds(lambda m: Instruction("Charge", (m,)), st.floats(0, 1e5)),
)


class TestFormat:
    def test_cp1_example(self) -> None:
        """Two moves format exactly as CP1 wrote l10_to_l1."""
        text = format_graph(
            [
                Instruction("MoveAbsH", (-21.08, 11.08, 0.68, 3.1416)),
                Instruction("MoveAbsH", (-30.0, 11.08, 0.68, 3.1416)),
            ]
        )
        assert text == (
            "P(V(1, do MoveAbsH(-21.08, 11.08, 0.68, 3.1416) then 2),\n"
            "V(2, do MoveAbsH(-30.00, 11.08, 0.68, 3.1416) then 3)::\n"
            "V(3, end)::\nnil)"
        )

    def test_arcus_operations(self) -> None:
        """SetConfig writes the configuration id as an integer and Charge the target charge in mWh."""
        text = format_graph([Instruction("SetConfig", (1047552.0,)), Instruction("Charge", (32560.0,))])
        assert "do SetConfig(1047552) then 2" in text
        assert "do Charge(32560.00) then 3" in text

    def test_empty_graph(self) -> None:
        """No instructions is a graph with only its end vertex, and it parses back to nothing."""
        assert parse_graph(format_graph([])) == []

    @pytest.mark.parametrize(
        "bad",
        [
            Instruction("Charge", (1.0, 2.0)),
            Instruction("SetConfig", (1.5,)),
            Instruction("MoveAbsH", (math.nan, 0.0, 0.0, 0.0)),
        ],
    )
    def test_rejects_bad_instruction(self, bad: Instruction) -> None:
        """A wrong arity, fractional id or non-finite number is an InputError."""
        with pytest.raises(InputError):
            format_graph([bad])

    def test_an_instruction_of_an_unknown_operation_cannot_be_made(self) -> None:
        """The one instruction type names the robot's three operations: anything else is refused as it is built."""
        with pytest.raises(ValidationError, match="MoveAbsH"):
            Instruction("Fly", (1.0,))  # type: ignore[arg-type]

    def test_an_instruction_travels_as_op_and_args(self) -> None:
        """On the wire (a plan's ``instructions``) an instruction is its operation and a list of numbers."""
        ins = Instruction("MoveAbsH", (1, 2.5, 0.68, 3.1416))
        assert ins.model_dump(mode="json") == {"op": "MoveAbsH", "args": [1.0, 2.5, 0.68, 3.1416]}
        assert Instruction.model_validate({"op": "MoveAbsH", "args": [1.0, 2.5, 0.68, 3.1416]}) == ins


class TestParse:
    def test_every_cp1_graph(self) -> None:
        """Every graph in CP1's instructions-all.json parses and formats back to the identical text."""
        data = json.loads(CP1_INSTRUCTIONS.read_text())
        assert len(data) == 132
        for name, entry in data.items():
            parsed = parse_graph(entry["instructions"], name)
            assert len(parsed) == len(entry["path"]) - 1
            assert all(i.op == "MoveAbsH" for i in parsed)
            assert format_graph(parsed) == entry["instructions"]

    def test_whitespace_is_free(self) -> None:
        """Tokens may be separated by any whitespace."""
        text = "P( V(1,do SetConfig( 3 )then 2) ,V(2 , end) :: nil )"
        assert parse_graph(text) == [Instruction("SetConfig", (3.0,))]

    @pytest.mark.parametrize(
        ("text", "where"),
        [
            ("", "line 1 column 1"),
            ("P(V(1, end),\nnil", "line 2 column 4"),
            ("P(V(1, do Foo(1) then 2),\nV(2, end)::\nnil)", "line 1 column 11"),
            ("P(V(1, do MoveAbsH(1, 2) then 2),\nV(2, end)::\nnil)", "line 1 column 11"),
            ("P(V(1, do Charge(1) then 3),\nV(2, end)::\nnil)", "line 1 column 3"),
            ("P(V(1, do Charge(-1) then 2),\nV(2, end)::\nnil)", "line 1 column 11"),
            ("P(V(2, end),\nnil)", "line 1 column 3"),
            ("P(V(1, end),\nV(2, end)::\nnil)", "line 1 column 3"),
            ("P(V(1, do Charge(1) then 2),\nnil)", "line 1 column 3"),
            ("P(V(1, end),\nnil) junk", "line 2 column 6"),
            ("P(V(1, end),\nnil) $", "line 2 column 6"),
        ],
    )
    def test_bad_text_names_position(self, text: str, where: str) -> None:
        """Malformed text raises InputError naming the line and column of the first problem."""
        with pytest.raises(InputError) as info:
            parse_graph(text, "ig.txt")
        assert info.value.source == "ig.txt"
        assert info.value.field.startswith(where)

    @given(st.lists(instruction, max_size=8))
    def test_round_trip(self, instructions: list[Instruction]) -> None:
        """Parsing a formatted graph gives back exactly the instructions it was built from."""
        assert parse_graph(format_graph(instructions)) == instructions
