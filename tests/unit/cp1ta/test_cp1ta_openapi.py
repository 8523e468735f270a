"""The served OpenAPI document says what CP1's ``cp1-ta.yaml`` says: the same paths and methods, and for each the same
request and response fields, types, required lists, bounds and enums. What Arcus adds is listed here, by name."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from arcus.runtime.cp1ta.adapter import TestAdapter
from arcus.runtime.cp1ta.server import build_app
from arcus.runtime.domain import cp1

#: What Arcus's document has beyond the contract: (path, method, response code or "body") -> extra properties.
EXTENSIONS = {
    ("/observe", "get", "200"): {"plan"},
    ("/perturb/battery", "post", "200"): {"message"},
    ("/perturb/battery", "post", "400"): {"cause"},
    ("/start", "post", "200"): {"message"},
    ("/start", "post", "400"): {"cause"},
    ("/observe", "get", "400"): {"cause", "message"},
}


@pytest.fixture(scope="module")
def contract(cp1_reference: Path) -> dict[str, Any]:
    """cp1-ta.yaml, as CMU wrote it (Swagger 2.0)."""
    data: dict[str, Any] = yaml.safe_load((cp1_reference / "api" / "cp1-ta.yaml").read_text())
    return data


@pytest.fixture(scope="module")
def served() -> dict[str, Any]:
    """The OpenAPI document the adapter serves."""
    app = build_app(TestAdapter(cp1.default_map(), 32560.0, lambda status: None))
    return app.openapi()


def _resolve(doc: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        schema = doc["components"]["schemas"][name]
    return schema


def _type(schema: dict[str, Any]) -> str | None:
    if "type" in schema:
        return str(schema["type"])
    types = {s.get("type") for s in schema.get("anyOf", [])} - {"null"}
    return types.pop() if len(types) == 1 else None


def _compare(where: str, theirs: dict[str, Any], ours: dict[str, Any], extra: set[str]) -> None:
    assert ours.get("type", "object") == theirs.get("type", "object"), where
    their_props, our_props = theirs.get("properties", {}), ours.get("properties", {})
    assert set(our_props) - set(their_props) == extra, f"{where}: fields beyond the contract"
    assert set(their_props) <= set(our_props), f"{where}: fields of the contract missing"
    # What the contract requires, Arcus requires (sends) too; it may always send what the contract leaves optional.
    assert set(theirs.get("required", [])) <= set(ours.get("required", [])), f"{where}: required"
    for name, their in their_props.items():
        our = our_props[name]
        assert _type(our) == their["type"], f"{where}.{name}: type"
        for bound in ("minimum", "maximum", "enum"):
            if bound in their:
                assert our.get(bound) == their[bound], f"{where}.{name}: {bound}"


def _paths(doc: dict[str, Any]) -> set[tuple[str, str]]:
    return {(path, method) for path, ops in doc["paths"].items() for method in ops}


class TestServedDocument:
    def test_the_same_paths_and_methods(self, contract: dict[str, Any], served: dict[str, Any]) -> None:
        """Every path and method of cp1-ta.yaml is served, and nothing else."""
        assert _paths(served) == _paths(contract)

    def test_request_bodies_match(self, contract: dict[str, Any], served: dict[str, Any]) -> None:
        """Each body parameter of the contract is the served request body, field for field."""
        for path, method in sorted(_paths(contract)):
            theirs = [p for p in contract["paths"][path][method].get("parameters", []) if p["in"] == "body"]
            ours = served["paths"][path][method].get("requestBody")
            if not theirs:
                assert ours is None, f"{path}: a body the contract does not have"
                continue
            assert ours is not None, path
            assert ours["required"] is True, path
            schema = _resolve(served, ours["content"]["application/json"]["schema"])
            _compare(f"{method} {path} body", theirs[0]["schema"], schema, set())
            assert set(schema["required"]) == set(theirs[0]["schema"]["required"]), f"{path}: a body requires no more"

    def test_responses_match(self, contract: dict[str, Any], served: dict[str, Any]) -> None:
        """Each response of the contract (200, 400) is served with its fields; no 422 (a bad body is a 400)."""
        for path, method in sorted(_paths(contract)):
            their_responses = contract["paths"][path][method]["responses"]
            our_responses = served["paths"][path][method]["responses"]
            assert set(our_responses) == set(their_responses), f"{method} {path}: response codes"
            for code, their in their_responses.items():
                ours = _resolve(served, our_responses[code]["content"]["application/json"]["schema"])
                extra = EXTENSIONS.get((path, method, code), set())
                _compare(f"{method} {path} {code}", their.get("schema", {}), ours, extra)

    def test_extensions_are_the_documented_ones(self) -> None:
        """Every extension named here is written down in docs/cp1-adapter.md."""
        doc = (Path(__file__).resolve().parents[3] / "docs" / "cp1-adapter.md").read_text()
        for (path, _, _), fields in EXTENSIONS.items():
            for name in fields:
                assert f"`{name}`" in doc, f"{path}: {name} is not documented"
