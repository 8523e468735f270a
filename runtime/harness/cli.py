"""``arcus perturb``: inject obstacles and battery drops into a running mission over Zenoh; prints the reply."""

from __future__ import annotations

import argparse
import asyncio
import json
from typing import Any

from runtime.errors import InputError

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add ``arcus perturb``."""
    p = sub.add_parser("perturb", help="place or remove an obstacle, or drop the battery, in a running mission")
    p.add_argument("--config", help="arcus.toml settings file")
    p.add_argument("--run", required=True, help="run id of the mission to perturb")
    p.add_argument("--robot", help="robot id (default from settings: bot)")
    p.add_argument("--connect", action="append", help="Zenoh endpoint to connect to (default: the daemon's)")
    p.add_argument("--map", help="the mission's map, for --on-path (default: CP1's)")
    kinds = p.add_subparsers(dest="kind", required=True, help="what to perturb")
    obstacle = kinds.add_parser("obstacle", help="place a 1.8 m box")
    where = obstacle.add_mutually_exclusive_group(required=True)
    where.add_argument("--at", help="X,Y in metres")
    where.add_argument("--on-path", type=float, metavar="RATIO", help="on the planned path at RATIO of what is left")
    remove = kinds.add_parser("remove", help="remove an obstacle")
    remove.add_argument("obstacle_id", help="the id the robot gave when it placed the obstacle")
    battery = kinds.add_parser("battery", help="set the battery (never above its charge)")
    level = battery.add_mutually_exclusive_group(required=True)
    level.add_argument("--charge", type=float, metavar="MWH", help="the new charge, mWh")
    level.add_argument("--ratio", type=float, help="RoboTest severity: charge - RATIO x (charge - 3255)")
    p.set_defaults(handler=_perturb)


def _xy(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError("arguments", "--at", f"expected X,Y in metres, got {text!r}") from None
    return x, y


def _perturb(args: argparse.Namespace) -> int:
    from runtime.domain import cp1
    from runtime.domain.envmap import load_map
    from runtime.harness.perturbations import battery_after, obstacle_on_path, remaining_route
    from runtime.messages import (
        EffectReply,
        Keys,
        Message,
        PlaceObstacle,
        RemoveObstacle,
        SetBattery,
        Snapshot,
        SnapshotRequest,
        decode,
    )
    from runtime.model.knowledge import knowledge_from_json
    from runtime.settings import load_settings
    from runtime.zenoh_bus import ZenohBus, ZenohSettings

    settings = load_settings(args.config)
    keys = Keys(args.run, args.robot or settings.robot)
    network = ZenohSettings(connect=args.connect or settings.zenoh.listen, allow_remote=settings.zenoh.allow_remote)
    at = _xy(args.at) if args.kind == "obstacle" and args.at else None
    env = load_map(args.map) if args.map else cp1.default_map()

    async def main() -> dict[str, Any]:
        async with ZenohBus(keys, network) as bus:
            await asyncio.sleep(0.3)  # let the session meet the others

            async def model() -> Any:
                sample = await bus.query(keys.key("model", "snapshot"), SnapshotRequest(sim_time=0.0), 5.0)
                return knowledge_from_json(decode(Snapshot, sample.payload, sample.key).model)

            request: Message
            if args.kind == "obstacle":
                x, y = at if at is not None else obstacle_on_path(remaining_route(env, await model()), args.on_path)
                request, key = PlaceObstacle(sim_time=0.0, x=x, y=y), "place_obstacle"
            elif args.kind == "remove":
                request, key = RemoveObstacle(sim_time=0.0, obstacle_id=args.obstacle_id), "remove_obstacle"
            else:
                charge = args.charge
                if charge is None:
                    charge = battery_after((await model()).robot.charge_mwh, args.ratio)
                if charge < 0:
                    raise InputError("arguments", "--charge", "must be 0 or more")
                request, key = SetBattery(sim_time=0.0, charge_mwh=charge), "set_battery"
            sample = await bus.query(keys.key("perturb", key), request, 5.0)
            reply = decode(EffectReply, sample.payload, sample.key)
            return {"request": json.loads(request.to_bytes()), "reply": json.loads(reply.to_bytes())}

    result = asyncio.run(main())
    print(json.dumps(result, indent=2))
    return 0 if result["reply"]["ok"] else 2
