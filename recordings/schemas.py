"""The schema document of each channel, in the shape Foxglove's JSON-Schema reader accepts.

A recording's viewers (Foxglove Studio, its open-source fork Lichtblick) read a channel's JSON Schema to learn the
message's fields, and their reader knows only plain typed trees: every property has one ``type`` (``object`` with
``properties``, ``array`` with typed ``items``, ``string``, ``number``, ``integer``, ``boolean``), or is a ``oneOf``
of numeric constants (an enum). It follows no ``$ref``, takes no ``anyOf``, and rejects a property without a type.

So, at this edge:

- a ``foxglove.*`` schema name gets the official document for that name, as Foxglove publishes it (a copy in
  ``runtime/data/foxglove/``, with its provenance beside it);
- every Arcus message gets its pydantic JSON Schema flattened: references inlined, a discriminated union of objects
  written as one object holding every variant's properties (the discriminator an enum of the variants' names), and a
  free-form ``dict`` as an object with no declared properties;
- a field that may be null (``X | None``) is typed as JSON Schema types it, ``"type": ["number", "null"]``, and
  declared under ``patternProperties`` (``"^reached_at$"``) rather than ``properties``: a standard validator
  (Draft 2020-12) applies both alike, while the viewers' reader, which reads ``properties`` only and takes a single
  ``type`` string there (it refuses the whole channel on ``["number", "null"]``), passes it by. The viewers still
  show the field in every message (JSON is decoded whole); they only do not list it among the channel's typed fields.

Pure: json and importlib.resources only, so the recorder and a live view share it.
"""

from __future__ import annotations

import json
import re
from functools import cache
from importlib import resources
from typing import Any

from arcus.runtime.errors import RecordingError
from arcus.runtime.messages import schema_class

__all__ = ["FOXGLOVE_SCHEMAS", "channel_schema", "flatten", "foxglove_schema"]

#: The Foxglove well-known schemas Arcus writes, each shipped as its official JSON Schema document.
FOXGLOVE_SCHEMAS = (
    "foxglove.FrameTransform",
    "foxglove.LaserScan",
    "foxglove.Log",
    "foxglove.PoseInFrame",
    "foxglove.PosesInFrame",
    "foxglove.SceneUpdate",
)

#: Keys of a pydantic node that say nothing a viewer or a validator needs once the node is inlined.
_DROP = frozenset({"$defs", "discriminator"})

#: Marks, while flattening, a node that may also be null; :func:`_admit_nulls` rewrites what it marks.
_NULL = "x-arcus-null"


def foxglove_schema(name: str) -> dict[str, Any]:
    """Return the official JSON Schema document of a Foxglove well-known schema (``foxglove.PoseInFrame``).

    Raises:
        RecordingError: when ``name`` is not one of :data:`FOXGLOVE_SCHEMAS`.
    """
    document: dict[str, Any] = json.loads(_foxglove_text(name))
    return document


@cache
def _foxglove_text(name: str) -> str:
    if name not in FOXGLOVE_SCHEMAS:
        raise RecordingError(f"no Foxglove schema document for {name!r}")
    short = name.removeprefix("foxglove.")
    return resources.files("arcus.runtime").joinpath("data", "foxglove", f"{short}.json").read_text(encoding="utf-8")


@cache
def channel_schema(name: str) -> bytes:
    """Return the schema document (JSON bytes) for a channel whose messages carry schema ``name``.

    Official for ``foxglove.*`` names, flattened from the message class for Arcus's own, and an open object for a
    name that is neither (a raw sample from outside).
    """
    if name in FOXGLOVE_SCHEMAS:
        return json.dumps(foxglove_schema(name), separators=(",", ":")).encode()
    cls = schema_class(name)
    if cls is None:
        document: dict[str, Any] = {"title": name or "json", "type": "object", "properties": {}}
    else:
        document = flatten(cls.model_json_schema(mode="serialization"))
        document["title"] = name
    return json.dumps(document, separators=(",", ":")).encode()


def flatten(schema: dict[str, Any]) -> dict[str, Any]:
    """Return a pydantic JSON Schema as one self-contained typed tree (see the module docstring).

    Raises:
        RecordingError: on a shape the viewers cannot read and this cannot rewrite (a property without a type, a
            union of different types, a recursive model).
    """
    defs: dict[str, Any] = schema.get("$defs", {})
    return _admit_nulls(_node(schema, defs, (), "$"), "$")


def _admit_nulls(node: dict[str, Any], where: str) -> dict[str, Any]:
    """Rewrite every node marked nullable in a flattened tree: ``null`` among its types (and its values, if it lists
    them); an object's nullable properties move to ``patternProperties`` under their exact names."""
    out = {k: v for k, v in node.items() if k != _NULL}
    if "properties" in out:
        properties = {k: _admit_nulls(v, f"{where}.{k}") for k, v in out["properties"].items()}
        out["properties"] = {k: v for k, v in properties.items() if not out["properties"][k].get(_NULL)}
        moved = {f"^{re.escape(k)}$": v for k, v in properties.items() if _marked(node, k)}
        if moved:
            out["patternProperties"] = moved
    if isinstance(out.get("items"), dict):
        out["items"] = _admit_nulls(out["items"], f"{where}[]")
    if isinstance(out.get("additionalProperties"), dict):
        out["additionalProperties"] = _admit_nulls(out["additionalProperties"], f"{where}.*")
    if not node.get(_NULL):
        return out
    kind = out.get("type")
    if not isinstance(kind, str):
        raise RecordingError(f"{where}: a nullable property without one type")
    out["type"] = [kind, "null"]
    if "const" in out:
        out["enum"] = [out.pop("const")]
    if isinstance(out.get("enum"), list) and None not in out["enum"]:
        out["enum"] = [*out["enum"], None]
    return out


def _marked(node: dict[str, Any], name: str) -> bool:
    """Whether property ``name`` of ``node`` was marked nullable."""
    return bool(node["properties"][name].get(_NULL))


def _node(node: dict[str, Any], defs: dict[str, Any], seen: tuple[str, ...], where: str) -> dict[str, Any]:
    if "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        if name in seen:
            raise RecordingError(f"{where}: recursive model {name} cannot be inlined")
        inlined = _node(defs[name], defs, (*seen, name), where)
        return _annotate(inlined, node)
    for key in ("anyOf", "oneOf"):
        if key in node:
            tag = node.get("discriminator", {}).get("propertyName")
            return _annotate(_union(node[key], defs, seen, where, tag), node)
    if "allOf" in node and len(node["allOf"]) == 1:
        return _annotate(_node(node["allOf"][0], defs, seen, where), node)
    kind = node.get("type")
    out = {k: v for k, v in node.items() if k not in _DROP}
    if kind == "object":
        properties = node.get("properties", {})
        out["properties"] = {k: _node(v, defs, seen, f"{where}.{k}") for k, v in properties.items()}
        extra = node.get("additionalProperties")
        if isinstance(extra, dict):
            out["additionalProperties"] = _node(extra, defs, seen, f"{where}.*") if extra else True
    elif kind == "array":
        if "prefixItems" in node or not isinstance(node.get("items"), dict):
            raise RecordingError(f"{where}: an array needs one typed item schema")
        out["items"] = _node(node["items"], defs, seen, f"{where}[]")
    elif kind not in ("string", "number", "integer", "boolean"):
        raise RecordingError(f"{where}: a property without a type the viewers read ({kind!r})")
    return out


def _annotate(inlined: dict[str, Any], wrapper: dict[str, Any]) -> dict[str, Any]:
    """Carry a wrapper's own words (description, title, default) onto the node it pointed to."""
    out = dict(inlined)
    for key in ("description", "title", "default"):
        if key in wrapper:
            out[key] = wrapper[key]
    return out


def _union(
    alternatives: list[dict[str, Any]], defs: dict[str, Any], seen: tuple[str, ...], where: str, tag: str | None
) -> dict[str, Any]:
    present = [a for a in alternatives if a.get("type") != "null"]
    nodes = [_node(a, defs, seen, where) for a in present]
    if len(nodes) == 1:
        merged = nodes[0]
    elif all(n.get("type") == "object" for n in nodes):
        merged = _merge_objects(nodes, where, tag)
    else:
        raise RecordingError(f"{where}: a union of different types the viewers cannot read")
    if len(present) < len(alternatives):
        merged = {**merged, _NULL: True}
    return merged


def _merge_objects(variants: list[dict[str, Any]], where: str, tag: str | None) -> dict[str, Any]:
    """One object with every variant's properties; what all variants require, and the tag, stay required."""
    properties: dict[str, dict[str, Any]] = {}
    for variant in variants:
        for name, prop in variant["properties"].items():
            known = properties.get(name)
            properties[name] = prop if known is None else _merge_property(known, prop, f"{where}.{name}")
    required = set.intersection(*(set(v.get("required", ())) for v in variants)) | ({tag} if tag else set())
    out: dict[str, Any] = {"type": "object", "properties": properties}
    if required:
        out["required"] = [name for name in properties if name in required]
    return out


def _merge_property(a: dict[str, Any], b: dict[str, Any], where: str) -> dict[str, Any]:
    if a.get("type") != b.get("type"):
        raise RecordingError(f"{where}: variants disagree on the type ({a.get('type')} and {b.get('type')})")
    values_a, values_b = _values(a), _values(b)
    if values_a is None or values_b is None:
        return a
    merged = {k: v for k, v in a.items() if k not in ("const", "enum", "default", "title")}
    merged["enum"] = values_a + [v for v in values_b if v not in values_a]
    return merged


def _values(prop: dict[str, Any]) -> list[Any] | None:
    if "const" in prop:
        return [prop["const"]]
    enum = prop.get("enum")
    return list(enum) if isinstance(enum, list) else None
