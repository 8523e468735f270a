"""How Foxglove Studio and Lichtblick read a channel's JSON Schema, as a small Python reader for the tests.

It accepts what their ``parseJsonSchema`` accepts and nothing more: an object at the root; per property either a
``oneOf`` of numeric constants (an enum) or one ``type`` among boolean, string (no ``contentEncoding`` but base64),
number, integer, object (with ``properties``, read recursively) and array (with a typed ``items``, not an array of
arrays); no ``$ref`` is followed; ``patternProperties`` are passed by. It returns the datatypes it would build:
type name -> [(field, type)].
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

__all__ = ["ViewerError", "forbidden_keywords", "viewer_datatypes"]


class ViewerError(Exception):
    """The viewer would refuse the schema (with its message)."""


def viewer_datatypes(schema: dict[str, Any], root: str) -> dict[str, list[tuple[str, str]]]:
    """Return the datatypes the viewers build from ``schema``, or raise :class:`ViewerError` as they would."""
    datatypes: dict[str, list[tuple[str, str]]] = {}

    def read(node: dict[str, Any], name: str, path: list[str]) -> None:
        if node.get("type") != "object":
            raise ViewerError(f'Expected "type": "object" for schema {name}, got {node.get("type")!r}')
        properties = node.get("properties")
        if not isinstance(properties, dict):
            raise ViewerError(f"{name}: an object without properties")
        fields: list[tuple[str, str]] = []
        for field, sub in properties.items():
            where = ".".join([*path, field])
            if isinstance(sub.get("oneOf"), list):
                consts = [alt.get("const") for alt in sub["oneOf"]]
                if not all(isinstance(c, int | float) and not isinstance(c, bool) for c in consts):
                    raise ViewerError(f"Unsupported type for {where}: oneOf alternatives must have number values")
                fields.append((field, "uint32"))
                continue
            fields.append((field, _field_type(sub, f"{name}.{field}", [*path, field], read)))
        datatypes[name] = fields

    read(schema, root, [])
    return datatypes


def _field_type(sub: dict[str, Any], nested: str, path: list[str], read: Any) -> str:
    where = ".".join(path)
    kind = sub.get("type")
    if kind == "boolean":
        return "bool"
    if kind == "string":
        if sub.get("contentEncoding") not in (None, "base64"):
            raise ViewerError(f"Unsupported contentEncoding in {where}")
        return "string"
    if kind in ("number", "integer"):
        return "float64"
    if kind == "object":
        read(sub, nested, path)
        return nested
    if kind == "array":
        items = sub.get("items")
        if not isinstance(items, dict):
            raise ViewerError(f"Unsupported type {None!r} for array item {where}")
        item_kind = items.get("type")
        if item_kind == "string" and items.get("contentEncoding") is not None:
            raise ViewerError(f"Unsupported contentEncoding for array item {where}")
        if item_kind in ("boolean", "string", "number", "integer"):
            return f"{item_kind}[]"
        if item_kind == "object":
            read(items, nested, path)
            return f"{nested}[]"
        raise ViewerError(f"Unsupported type {item_kind!r} for array item {where}")
    raise ViewerError(f"Unsupported type {kind!r} for {where}")


def forbidden_keywords(node: Any, where: str = "$") -> Iterator[str]:
    """Yield where a document uses what the viewers cannot follow: ``$ref``, ``$defs``, ``definitions``, ``anyOf``."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("$ref", "$defs", "definitions", "anyOf"):
                yield f"{where}.{key}"
            yield from forbidden_keywords(value, f"{where}.{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from forbidden_keywords(value, f"{where}[{i}]")
