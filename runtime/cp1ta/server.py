"""CP1's test-adapter REST API (``cp1-ta.yaml``) on FastAPI: the only module that imports it.

Every path and body is the contract's. Whatever goes wrong with a request (a body that is not the schema, a path or
method the contract has not, a request the test cannot take now) is a 4xx whose JSON body carries ``cause`` and
``message``, never a 5xx: FastAPI's own 422 for a bad body is answered as the contract's 400, and the served OpenAPI
document says 400 too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import structlog
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from arcus.runtime.cp1ta.adapter import BAD_COORDINATES, Refused, TestAdapter
from arcus.runtime.cp1ta.contract import (
    BatteryError,
    BatteryParams,
    BatteryReply,
    ErrorReply,
    Observation,
    PlaceError,
    PlaceParams,
    PlaceReply,
    RemoveError,
    RemoveParams,
    RemoveReply,
    StartReply,
)

__all__ = ["build_app"]

log = structlog.get_logger(component="cp1ta")


def _errors(model: type[Any]) -> dict[int | str, dict[str, Any]]:
    return {400: {"model": model, "description": "an error was encountered: nothing was changed"}}


def _refused(status: int, cause: str, message: str) -> JSONResponse:
    return JSONResponse(ErrorReply(cause=cause, message=message).body(), status_code=status)


def _first_error(exc: RequestValidationError) -> tuple[str, str]:
    """(the field, what is wrong with it) of the first validation error."""
    errors = exc.errors()
    if not errors:
        return "", "the body does not match the schema"
    first = errors[0]
    loc = [str(p) for p in first.get("loc", ()) if p != "body"]
    return ".".join(loc), str(first.get("msg", "invalid"))


#: What each path does, as the served OpenAPI document describes it.
_DESCRIPTIONS = {
    "/start": "start the turtlebot on the mission",
    "/observe": "observe the robot now: position, battery, sim time, and the plan to the next target",
    "/perturb/place-obstacle": "if the test is running, place an obstacle on the map (at the next lockstep tick)",
    "/perturb/remove-obstacle": "if the test is running, remove a previously placed obstacle",
    "/perturb/battery": "set the battery of the running test (no more than its charge: a little more is clamped)",
}

Route = Callable[[Callable[..., Any]], Callable[..., Any]]


def _route(method: Callable[..., Route], path: str, reply: type[Any], error: type[Any], **extra: Any) -> Route:
    """``method`` (``app.get``, ``app.post``) on ``path``: ``reply`` on success, ``error`` as its 400."""
    return method(path, response_model=reply, responses=_errors(error), description=_DESCRIPTIONS[path], **extra)


def build_app(adapter: TestAdapter) -> FastAPI:
    """The API over one test's adapter."""
    app = FastAPI(
        title="cmu mars brass ta: phase 2, cp1 (arcus)",
        version="0.1",
        description="CP1's test-adapter API, served by Arcus (docs/cp1-adapter.md)",
        docs_url=None,
        redoc_url=None,
    )
    _answer_errors_as_the_contract(app)

    @_route(app.post, "/start", StartReply, ErrorReply)
    async def start() -> dict[str, Any]:
        adapter.start()
        return StartReply().body()

    @_route(app.get, "/observe", Observation, ErrorReply)
    async def observe() -> dict[str, Any]:
        return adapter.observe().body()

    @_route(app.post, "/perturb/place-obstacle", PlaceReply, PlaceError)
    async def place_obstacle(params: PlaceParams) -> dict[str, Any]:
        return (await adapter.place_obstacle(params.x, params.y)).body()

    @_route(app.post, "/perturb/remove-obstacle", RemoveReply, RemoveError)
    async def remove_obstacle(params: RemoveParams) -> dict[str, Any]:
        return (await adapter.remove_obstacle(params.obstacleid)).body()

    @_route(app.post, "/perturb/battery", BatteryReply, BatteryError, response_model_exclude_none=True)
    async def battery(params: BatteryParams) -> dict[str, Any]:
        return (await adapter.set_battery(params.charge)).body()

    app.openapi = lambda: _contract_openapi(app)  # type: ignore[method-assign]
    return app


def _answer_errors_as_the_contract(app: FastAPI) -> None:
    """Every request that goes wrong gets the contract's 4xx with ``cause`` and ``message``: a body that is not the
    schema (FastAPI's 422) is a 400, as are a path or method the contract has not and a request the test refuses."""

    @app.exception_handler(RequestValidationError)
    async def bad_body(request: Request, exc: RequestValidationError) -> JSONResponse:
        field, what = _first_error(exc)
        path = request.url.path
        cause = "other-error"
        if path == "/perturb/place-obstacle" and field in ("x", "y"):
            cause = BAD_COORDINATES
        elif path == "/perturb/battery" and field == "charge":
            cause = "bad-charge"
        message = f"{path}: {field}: {what}" if field else f"{path}: {what}"
        log.info("request_refused", path=path, cause=cause, message=message)
        return _refused(400, cause, message)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        status = exc.status_code if 400 <= exc.status_code < 500 else 400
        return _refused(status, "other-error", f"{request.method} {request.url.path}: {exc.detail}")

    @app.exception_handler(Refused)
    async def refused(request: Request, exc: Refused) -> JSONResponse:
        log.info("request_refused", path=request.url.path, cause=exc.cause, message=exc.message)
        return _refused(400, exc.cause, exc.message)


def _contract_openapi(app: FastAPI) -> dict[str, Any]:
    """The document FastAPI makes, with the contract's 400 in place of FastAPI's 422 (made once, then kept)."""
    if app.openapi_schema is None:
        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        for operations in schema.get("paths", {}).values():
            for operation in operations.values():
                operation.get("responses", {}).pop("422", None)
        schemas = schema.get("components", {}).get("schemas", {})
        for name in ("HTTPValidationError", "ValidationError"):
            schemas.pop(name, None)
        app.openapi_schema = schema
    return app.openapi_schema
