"""Decoding: the schema registry (name -> class) and ``decode``, which refuses non-finite numbers at the edge."""

from __future__ import annotations

import json
import math
from types import ModuleType
from typing import Any, TypeVar

from pydantic import ValidationError

from arcus.runtime.errors import InputError
from arcus.runtime.messages import effects, foxglove, mission, model, plans, records, telemetry
from arcus.runtime.messages.base import Message

__all__ = ["decode", "schema_class"]


def _messages(*modules: ModuleType) -> tuple[type[Message], ...]:
    """The message classes (schemas) the modules export, in their order."""
    exported = (getattr(module, name) for module in modules for name in module.__all__)
    return tuple(cls for cls in exported if isinstance(cls, type) and issubclass(cls, Message))


#: Arcus's own messages (``arcus.*`` schemas and ``foxglove.Log``): every message a module of the contract exports.
_ALL = _messages(telemetry, effects, model, mission, records, plans)


M = TypeVar("M", bound=Message)


_BY_SCHEMA: dict[str, type[Message]] = {cls.SCHEMA: cls for cls in _ALL}


def schema_class(name: str) -> type[Message] | None:
    """Return the message class of a schema name, or None if it is not ours."""
    return _BY_SCHEMA.get(name)


class _NotFinite:
    """A number in a payload that is no finite float (NaN, Infinity, or a literal beyond the float range)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


def _finite(text: str) -> float | _NotFinite:
    value = float(text)
    return value if math.isfinite(value) else _NotFinite(text)


def _first_not_finite(value: Any, path: tuple[str, ...] = ()) -> tuple[tuple[str, ...], str] | None:
    """The path and text of the first number that is not finite in a parsed payload, None if there is none."""
    if isinstance(value, _NotFinite):
        return path, value.text
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for name, inner in items:
        found = _first_not_finite(inner, (*path, str(name)))
        if found is not None:
            return found
    return None


#: What a JSON text must hold for one of its numbers not to be finite: a NaN or Infinity literal, an exponent of three
#: digits or more, or a literal of 300 digits or more (beyond the float range). Seen through _FOLD (digits and signs
#: as 0, E as e) the last two are "e000" and a run of 300 zeros. A payload without any of these cannot carry a number
#: that is not finite, so it skips the parse-and-walk of _refuse_not_finite (most of decode's cost: a scan's ranges).
#: Byte searches, not a regular expression: ``re`` took 40 us on a scan, these 5.
_FOLD = bytes.maketrans(b"123456789+-E", b"00000000000e")


_FOLDED_NOT_FINITE = (b"e000", b"0" * 300)


def _maybe_not_finite(payload: bytes) -> bool:
    """Whether ``payload`` could hold a number that is not finite (False: it cannot)."""
    if b"NaN" in payload or b"Infinity" in payload:
        return True
    folded = payload.translate(_FOLD)
    return _FOLDED_NOT_FINITE[0] in folded or _FOLDED_NOT_FINITE[1] in folded


def decode(cls: type[M], payload: bytes, key: str = "") -> M:
    """Parse a payload as ``cls``. Every number in it must be finite (no message of ours carries NaN or Infinity:
    they serialise as null), wherever it is: a pose at x NaN would reach every component.

    Raises:
        InputError: naming the key and the first field that is wrong.
    """
    if _maybe_not_finite(payload):
        _refuse_not_finite(cls, payload, key)
    try:
        return cls.model_validate_json(payload)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = ".".join(str(p) for p in first["loc"]) or "payload"
        raise InputError(key or cls.SCHEMA, field, first["msg"]) from None


def _refuse_not_finite(cls: type[Message], payload: bytes, key: str) -> None:
    """Raise InputError naming the first number of ``payload`` that is not finite, if there is one."""
    try:
        parsed = json.loads(payload, parse_float=_finite, parse_constant=_NotFinite)
    except (ValueError, RecursionError):
        pass  # not JSON at all: decode's validation names what is wrong
    else:
        try:
            found = _first_not_finite(parsed)
        except RecursionError:
            found = ((), "a payload nested this deep")
        if found is not None:
            raise InputError(key or cls.SCHEMA, ".".join(found[0]) or "payload", f"{found[1]} is not a finite number")


_BY_SCHEMA.update({cls.SCHEMA: cls for cls in _messages(foxglove)})
