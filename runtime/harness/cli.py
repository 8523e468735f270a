"""``arcus perturb``: inject obstacles and battery drops into a running mission over Zenoh; prints the reply.

It asks on its own keys (``perturb/<name>/perturber``), so the robot's report of the perturbation
(``perturb/report``) names it as the requester; on a secured run the hub admits it there and nowhere else. Each
perturbation sent, applied or refused, is also published on ``perturb/applied`` (source ``perturber``) with the
severity it was asked as, as the harness's driver does for a spec's.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from arcus.runtime.errors import BusError, InputError

if TYPE_CHECKING:
    from arcus.runtime.bus.zenoh_bus import ZenohBus
    from arcus.runtime.domain.envmap import EnvMap
    from arcus.runtime.model.knowledge import Knowledge

__all__ = ["COMPONENT", "register"]

#: The source of what ``arcus perturb`` publishes, and its identity on a secured run.
COMPONENT = "perturber"


def register(sub: Any) -> None:
    """Add ``arcus perturb``."""
    p = sub.add_parser("perturb", help="place or remove an obstacle, or drop the battery, in a running mission")
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--run", required=True, help="run id of the mission to perturb")
    p.add_argument("--robot", help="robot id (default from settings: bot)")
    p.add_argument(
        "--connect", action="append", help="Zenoh endpoint to connect to (default: the daemon's; tls/HOST:PORT: TLS)"
    )
    p.add_argument("--map", help="the mission's map, for --on-path (default: CP1's)")
    p.add_argument(
        "--credentials", metavar="FILE", help="join a secured run with its credentials (default $ARCUS_CREDENTIALS)"
    )
    kinds = p.add_subparsers(dest="kind", required=True, help="what to perturb")
    obstacle = kinds.add_parser("obstacle", help="place a 1.8 m box")
    where = obstacle.add_mutually_exclusive_group(required=True)
    where.add_argument("--at", metavar="X,Y", help="X,Y in metres (a negative X as in --at -21.0,11.0 is fine)")
    where.add_argument("--on-path", metavar="RATIO", help="on the planned path at RATIO (0..1) of what is left")
    # "-21.081,11.081" is a coordinate pair, not an option: argparse only knows plain negative numbers.
    obstacle._negative_number_matcher = _NEGATIVE
    remove = kinds.add_parser("remove", help="remove an obstacle")
    remove.add_argument("obstacle_id", help="the id the robot gave when it placed the obstacle")
    battery = kinds.add_parser("battery", help="set the battery (never above its charge)")
    level = battery.add_mutually_exclusive_group(required=True)
    level.add_argument("--charge", metavar="MWH", help="the charge to set, in mWh (0 or more)")
    level.add_argument("--ratio", help="RoboTest severity (0..1): charge - RATIO x (charge - 3255)")
    p.set_defaults(handler=_perturb)


_NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[\d.eE+-]*,[-\d.eE+]*$")


def _number(text: str, argument: str, low: float, high: float = math.inf) -> float:
    """Parse a finite number in ``low..high``.

    Raises:
        InputError: naming ``argument`` when ``text`` is not one (nan, inf, out of range, not a number).
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError("arguments", argument, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise InputError("arguments", argument, f"expected a finite number, got {text!r}")
    if not low <= value <= high:
        bound = f"from {low:g} to {high:g}" if math.isfinite(high) else f"{low:g} or more"
        raise InputError("arguments", argument, f"expected a number {bound}, got {text!r}")
    return value


def _xy(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise InputError("arguments", "--at", f"expected X,Y in metres, got {text!r}")
    return _number(parts[0], "--at", -math.inf), _number(parts[1], "--at", -math.inf)


@dataclass(frozen=True)
class _Asked:
    """What the command line asks for, its numbers checked: where (``--at``, ``--on-path``) or what charge."""

    at: tuple[float, float] | None
    on_path: float | None
    charge: float | None
    ratio: float | None

    @classmethod
    def of(cls, args: argparse.Namespace) -> _Asked:
        """Parse the numbers of ``args``.

        Raises:
            InputError: naming the argument whose number is not one (or out of range).
        """
        at = _xy(args.at) if args.kind == "obstacle" and args.at is not None else None
        on_path = _number(args.on_path, "--on-path", 0.0, 1.0) if getattr(args, "on_path", None) is not None else None
        charge = _number(args.charge, "--charge", 0.0) if getattr(args, "charge", None) is not None else None
        ratio = _number(args.ratio, "--ratio", 0.0, 1.0) if getattr(args, "ratio", None) is not None else None
        return cls(at, on_path, charge, ratio)


def _perturb(args: argparse.Namespace) -> int:
    from arcus.runtime.bus.security import CREDENTIALS_ENV, RunCredentials
    from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, member_settings
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.envmap import load_map
    from arcus.runtime.messages import Keys
    from arcus.runtime.settings import load_settings

    asked = _Asked.of(args)
    settings = load_settings(args.config)
    keys = Keys(args.run, args.robot or settings.robot)
    connect = args.connect or settings.zenoh.listen
    credentials = args.credentials or os.environ.get(CREDENTIALS_ENV)
    if credentials:
        network = member_settings(RunCredentials.read(credentials), "perturber", connect)
    else:
        network = ZenohSettings(
            connect=connect, allow_remote=settings.zenoh.allow_remote, insecure=settings.zenoh.insecure
        )
    env = load_map(args.map) if args.map else cp1.default_map()

    async def main() -> dict[str, Any]:
        async with ZenohBus(keys, network) as bus:
            await asyncio.sleep(0.3)  # let the session meet the others
            return await _send(bus, args, asked, env)

    result = asyncio.run(main())
    print(json.dumps(result, indent=2))
    return 0 if result["reply"]["ok"] else 2


async def _model(bus: ZenohBus) -> Knowledge:
    """The daemon's model, as it answers ``model/snapshot``."""
    from arcus.runtime.messages import Snapshot, SnapshotRequest, decode
    from arcus.runtime.model.knowledge import knowledge_from_json

    sample = await bus.query(bus.keys.key("model", "snapshot"), SnapshotRequest(sim_time=0.0), 5.0)
    return knowledge_from_json(decode(Snapshot, sample.payload, sample.key).model)


async def _send(bus: ZenohBus, args: argparse.Namespace, asked: _Asked, env: EnvMap) -> dict[str, Any]:
    """Ask the robot for the perturbation, publish what came of it on ``perturb/applied``; the request and reply."""
    from arcus.runtime.bus.security import perturb_key
    from arcus.runtime.harness.perturbations import battery_after, obstacle_on_path, remaining_route
    from arcus.runtime.messages import (
        EffectReply,
        Message,
        Perturbed,
        PlaceObstacle,
        RemoveObstacle,
        SetBattery,
        decode,
    )

    keys = bus.keys
    known = None
    with contextlib.suppress(BusError):  # the robot may be perturbed with no daemon to ask
        known = await _model(bus)
    request: Message
    record: dict[str, Any] = {"kind": "obstacle", "ratio": 0.0}
    if args.kind == "obstacle":
        if asked.at is None:
            if known is None:
                known = await _model(bus)
            spot = obstacle_on_path(remaining_route(env, known), asked.on_path or 0.0)
        else:
            spot = asked.at
        request, key = PlaceObstacle(sim_time=0.0, x=spot[0], y=spot[1]), "place_obstacle"
        record.update(label="cli_obstacle", ratio=asked.on_path or 0.0, x=spot[0], y=spot[1])
    elif args.kind == "remove":
        request, key = RemoveObstacle(sim_time=0.0, obstacle_id=args.obstacle_id), "remove_obstacle"
        record.update(label="cli_remove", obstacle_id=args.obstacle_id)
    else:
        charge = asked.charge
        if charge is None:
            if known is None:
                known = await _model(bus)
            charge = battery_after(known.robot.charge_mwh, asked.ratio or 0.0)
        request, key = SetBattery(sim_time=0.0, charge_mwh=charge), "set_battery"
        record.update(label="cli_battery", kind="battery", ratio=asked.ratio or 0.0, charge_mwh=charge)
    sample = await bus.query(keys.key(*perturb_key(key, COMPONENT).split("/", 1)), request, 5.0)
    reply = decode(EffectReply, sample.payload, sample.key)
    record.update(ok=reply.ok, cause=reply.cause, message=reply.message)
    if reply.obstacle_id:
        record["obstacle_id"] = reply.obstacle_id
    leg = known.mission.next_task if known is not None else 0
    applied = Perturbed(sim_time=reply.sim_time, leg=max(0, leg), **record)
    await bus.publish(keys.key("perturb", "applied"), applied, COMPONENT)
    with contextlib.suppress(BusError):  # a round trip after the record, so it has left before we close
        await _model(bus)
    return {"request": json.loads(request.to_bytes()), "reply": json.loads(reply.to_bytes())}
