"""Instruction graphs in CP1's text form: build them from instructions and parse them back.

CP1's robot ran programs like::

    P(V(1, do MoveAbsH(-21.08, 11.08, 0.68, 3.1416) then 2),
    V(2, do MoveAbsH(-30.00, 11.08, 0.68, 3.1416) then 3)::
    V(3, end)::
    nil)

a chain of numbered vertices, each doing one instruction and naming the next, ending in ``end``. Arcus uses
the same form and adds two operations to its own:

- ``MoveAbsH(x, y, speed, theta)``: drive straight to (x, y) metres at ``speed`` m/s, then turn to ``theta``
  radians (counter-clockwise from +x).
- ``SetConfig(id)``: switch to the configuration whose id is ``id`` (the bitmask over the 20 options).
- ``Charge(until)``: charge at the station the robot stands on until the battery holds ``until`` mWh.

Numbers are written with CP1's precision (2 decimals; 4 for ``theta``) when that loses nothing, and with
every digit Python needs otherwise, so ``parse_graph(format_graph(x)) == x`` always holds and CP1's own graphs
format back to the same text.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from arcus.runtime.errors import InputError
from arcus.runtime.messages import Instruction

__all__ = ["ARITY", "Instruction", "format_graph", "parse_graph"]

#: The operations Arcus's robot executes and how many arguments each takes.
ARITY: dict[str, int] = {"MoveAbsH": 4, "SetConfig": 1, "Charge": 1}


def _number(value: float, decimals: int) -> str:
    text = f"{value:.{decimals}f}"
    return text if float(text) == value else repr(float(value))


def _format_instruction(ins: Instruction, index: int) -> str:
    where = f"instructions[{index}]"
    if ins.op not in ARITY:
        raise InputError("instructions", where, f"unknown operation {ins.op!r}; expected one of {sorted(ARITY)}")
    if len(ins.args) != ARITY[ins.op]:
        raise InputError("instructions", where, f"{ins.op} takes {ARITY[ins.op]} arguments, got {len(ins.args)}")
    if not all(math.isfinite(a) for a in ins.args):
        raise InputError("instructions", where, f"{ins.op} arguments must be finite, got {ins.args}")
    if ins.op == "SetConfig":
        (config,) = ins.args
        if config != int(config) or config < 0:
            raise InputError("instructions", where, f"SetConfig takes a configuration id, got {config}")
        body = str(int(config))
    elif ins.op == "MoveAbsH":
        x, y, speed, theta = ins.args
        body = ", ".join([_number(x, 2), _number(y, 2), _number(speed, 2), _number(theta, 4)])
    else:
        body = _number(ins.args[0], 2)
    return f"{ins.op}({body})"


def format_graph(instructions: Sequence[Instruction]) -> str:
    """Return the CP1 instruction-graph text that runs ``instructions`` in order and then ends.

    Raises:
        InputError: when an instruction has an unknown operation, the wrong number of arguments or a
            non-finite argument.
    """
    vertices = [
        f"V({k}, do {_format_instruction(ins, k - 1)} then {k + 1})" for k, ins in enumerate(instructions, start=1)
    ]
    vertices.append(f"V({len(instructions) + 1}, end)")
    first, rest = vertices[0], vertices[1:]
    return "P(" + first + ",\n" + "".join(v + "::\n" for v in rest) + "nil)"


_TOKEN = re.compile(
    r"\s*(?:(?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<punct>::|[(),]))"
)


class _Parser:
    """A recursive-descent reader over the token stream, reporting positions as line and column."""

    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self.pos = 0

    def fail(self, message: str, pos: int | None = None) -> InputError:
        at = self.pos if pos is None else pos
        while at < len(self.text) and self.text[at].isspace():
            at += 1
        line = self.text.count("\n", 0, at) + 1
        column = at - (self.text.rfind("\n", 0, at) + 1) + 1
        return InputError(self.source, f"line {line} column {column} (offset {at})", message)

    def peek(self) -> tuple[str, str] | None:
        match = _TOKEN.match(self.text, self.pos)
        if match is None or match.lastgroup is None:
            return None
        return match.lastgroup, match.group(match.lastgroup)

    def take(self) -> tuple[str, str, int]:
        match = _TOKEN.match(self.text, self.pos)
        if match is None or match.lastgroup is None:
            rest = self.text[self.pos :].strip()
            if not rest:
                raise self.fail("unexpected end of text")
            raise self.fail(f"unexpected character {rest[0]!r}")
        start = match.start(match.lastgroup)
        self.pos = match.end()
        return match.lastgroup, match.group(match.lastgroup), start

    def expect(self, kind: str, value: str | None = None) -> tuple[str, int]:
        before = self.pos
        got_kind, got, start = self.take()
        if got_kind != kind or (value is not None and got != value):
            self.pos = before
            raise self.fail(f"expected {value or kind!r}, got {got!r}", start)
        return got, start

    def integer(self) -> int:
        text, start = self.expect("number")
        if not re.fullmatch(r"\d+", text):
            raise self.fail(f"expected a vertex number, got {text!r}", start)
        return int(text)

    def vertex(self) -> tuple[int, int, Instruction | None, int | None]:
        """Read ``V(n, end)`` or ``V(n, do Op(args) then m)``; return (n, its offset, instruction, m)."""
        _, start = self.expect("name", "V")
        self.expect("punct", "(")
        number = self.integer()
        self.expect("punct", ",")
        word, word_at = self.expect("name")
        if word == "end":
            self.expect("punct", ")")
            return number, start, None, None
        if word != "do":
            raise self.fail(f"expected 'do' or 'end', got {word!r}", word_at)
        op, op_at = self.expect("name")
        if op not in ARITY:
            raise self.fail(f"unknown operation {op!r}; expected one of {sorted(ARITY)}", op_at)
        self.expect("punct", "(")
        args: list[float] = []
        if self.peek() != ("punct", ")"):
            while True:
                text, _ = self.expect("number")
                args.append(float(text))
                if self.peek() == ("punct", ")"):
                    break
                self.expect("punct", ",")
        self.expect("punct", ")")
        if len(args) != ARITY[op]:
            raise self.fail(f"{op} takes {ARITY[op]} arguments, got {len(args)}", op_at)
        if op == "SetConfig" and (args[0] != int(args[0]) or args[0] < 0):
            raise self.fail(f"SetConfig takes a configuration id, got {args[0]}", op_at)
        if op == "Charge" and args[0] < 0:
            raise self.fail(f"Charge takes a non-negative charge in mWh, got {args[0]}", op_at)
        self.expect("name", "then")
        following = self.integer()
        self.expect("punct", ")")
        return number, start, Instruction(op, args), following  # type: ignore[arg-type]  # op checked above

    def graph(self) -> list[Instruction]:
        self.expect("name", "P")
        self.expect("punct", "(")
        vertices = [self.vertex()]
        self.expect("punct", ",")
        while self.peek() != ("name", "nil"):
            vertices.append(self.vertex())
            self.expect("punct", "::")
        self.expect("name", "nil")
        self.expect("punct", ")")
        if self.text[self.pos :].strip():
            raise self.fail("unexpected text after the graph")
        out: list[Instruction] = []
        for k, (number, start, instruction, following) in enumerate(vertices, start=1):
            if number != k:
                raise self.fail(f"expected vertex {k}, got vertex {number}", start)
            last = k == len(vertices)
            if instruction is None:
                if not last:
                    raise self.fail(f"vertex {k} ends the graph but vertices follow it", start)
                continue
            if last:
                raise self.fail(f"the last vertex ({k}) must be 'end'", start)
            if following != k + 1:
                raise self.fail(f"vertex {k} continues to {following}; expected {k + 1}", start)
            out.append(instruction)
        return out


def parse_graph(text: str, source: str = "graph") -> list[Instruction]:
    """Return the instructions of a CP1-form instruction graph, in execution order.

    Accepts any whitespace between tokens. The graph must be a chain: vertices numbered 1..n, each continuing
    to the next, the last one ``end``.

    Raises:
        InputError: naming the line, column and offset of the first problem.
    """
    return _Parser(text, source).graph()
