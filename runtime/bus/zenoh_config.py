"""What a Zenoh session is told: its settings and their checks, the run's access control, and the config they make.

:class:`ZenohSettings` says how a session joins the network (an open peer, a run's hub, or one of its members);
:func:`access_control` turns a run's grants into the hub's Zenoh access control; :func:`session_config` writes it all
into the ``zenoh.Config`` that :class:`arcus.runtime.bus.zenoh_bus.ZenohBus` opens. Plain data and checks: it does not
import zenoh (the bus hands it the config object), so reading or checking settings loads no network library.
"""

from __future__ import annotations

import base64
import json
import os
import socket
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from arcus.runtime.bus.endpoints import check_endpoint
from arcus.runtime.bus.security import (
    HUB,
    RESERVED_TOKENS,
    RunCredentials,
    fleet_identity,
    grants_for,
    is_identity,
    write_secret,
)
from arcus.runtime.errors import InputError

__all__ = [
    "ZenohSettings",
    "access_control",
    "free_endpoint",
    "hub_settings",
    "is_tls",
    "member_settings",
    "on_loopback",
    "session_config",
]


def free_endpoint() -> str:
    """Return a TCP endpoint on a free loopback port (for a session that others will connect to)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


_LOOPBACK = ("127.0.0.1", "localhost", "[::1]")
_WILDCARD = ("0.0.0.0", "[::]")


def is_tls(endpoint: str) -> bool:
    """Whether ``endpoint`` is a TLS one (``tls/HOST:PORT``)."""
    return endpoint.split("/", 1)[0] == "tls"


def _host(endpoint: str) -> str:
    return endpoint.split("#", 1)[0].split("?", 1)[0].split("/", 1)[-1].rsplit(":", 1)[0]


def on_loopback(endpoint: str) -> bool:
    """Whether ``endpoint``'s host is this machine's loopback."""
    return _host(endpoint) in _LOOPBACK


@dataclass(frozen=True)
class ZenohSettings:
    """How a session joins the network. Endpoints must be on loopback unless ``allow_remote`` (and ``insecure``: an
    open session beyond loopback lets anyone who reaches it drive the robot) or the session is a secured one on TLS.

    Without ``credentials`` the session is an open peer (tests, replays, benchmarks). With them it is the run's hub
    (``identity`` ``"hub"``: a router holding every password) or a member (``identity`` one of
    ``arcus.runtime.bus.security.IDENTITIES``: a client holding its own, which keeps trying to reach the hub for
    ``join_timeout_s``, so the hub may start second, and is refused after that, also on a wrong password). Build
    these with :func:`hub_settings` and :func:`member_settings`.
    """

    listen: Sequence[str] = ()
    connect: Sequence[str] = ()
    allow_remote: bool = False
    credentials: RunCredentials | None = None
    identity: str = ""
    join_timeout_s: float = 10.0
    insecure: bool = False

    @property
    def tls(self) -> bool:
        """Whether this session's links are mutual TLS (its endpoints are ``tls/``)."""
        return any(is_tls(e) for e in (*self.listen, *self.connect))

    def check(self) -> None:
        """Refuse non-loopback endpoints unless asked for, and a secured session that cannot work.

        Raises:
            InputError: naming the endpoint or the field.
        """
        endpoints = [("listen", e) for e in self.listen] + [("connect", e) for e in self.connect]
        for kind, endpoint in endpoints:
            check_endpoint(endpoint, f"--{kind}")  # a port beyond 65535 is bad input, not a fault after start-up
        tls = [e for _, e in endpoints if is_tls(e)]
        if tls and self.credentials is None:
            kind = next(k for k, e in endpoints if is_tls(e))
            raise InputError(
                f"--{kind}", "", f"{tls[0]}: a TLS link needs the run's certificates: give --credentials (a bundle)"
            )
        if tls and len(tls) != len(endpoints):
            kind, other = next((k, e) for k, e in endpoints if not is_tls(e))
            raise InputError(f"--{kind}", "", f"{other}: a run's links are all tls/ or all tcp/ on loopback, not both")
        if self.credentials is not None:
            if self.identity == "hub":
                if not self.listen or self.connect:
                    raise InputError("zenoh", "listen", "the hub of a run listens and connects to nobody")
            elif is_identity(self.identity):
                self.credentials.password(self.identity)
                if self.listen or not self.connect:
                    raise InputError("zenoh", "connect", "a member of a run connects to its hub and listens on nothing")
            else:
                known = ", ".join(self.credentials.identities)
                raise InputError("zenoh", "identity", f"{self.identity!r} is not hub or one of {known}")
            if tls:
                self.credentials.certificate(HUB if self.identity == "hub" else self.identity)
                for endpoint in self.listen:
                    if _host(endpoint) in _WILDCARD:
                        raise InputError(
                            "--listen",
                            "",
                            f"{endpoint}: give the address members connect to (the hub's certificate names it, and "
                            "members check it), not a wildcard",
                        )
                return  # mutual TLS: the link is authenticated and encrypted both ways, wherever it goes
        elif self.allow_remote and not self.insecure:
            raise InputError(
                "zenoh",
                "allow_remote",
                "an open session beyond loopback lets anyone who reaches it drive the robot: secure the run "
                "(--credentials, tls/ endpoints) or say --insecure",
            )
        for kind, endpoint in endpoints:
            if on_loopback(endpoint):
                continue
            if self.credentials is not None:
                raise InputError(
                    f"--{kind}",
                    "",
                    f"{endpoint}: a secured run beyond loopback is mutual TLS: give tls/HOST:PORT "
                    "(user/password over plain TCP neither encrypts nor authenticates the hub)",
                )
            if not self.allow_remote:
                raise InputError("zenoh", kind, f"{endpoint!r} is not on loopback (set allow_remote)")


def hub_settings(credentials: RunCredentials, listen: Sequence[str]) -> ZenohSettings:
    """Return the settings of a run's hub: listens on ``listen``, admits the run's identities, enforces the grants."""
    return ZenohSettings(listen=tuple(listen), credentials=credentials, identity="hub")


def member_settings(
    credentials: RunCredentials, identity: str, connect: Sequence[str], join_timeout_s: float = 10.0
) -> ZenohSettings:
    """Return the settings of a session of the run that joins the hub at ``connect`` as ``identity``.

    Only ``identity``'s password is kept, so these settings can be handed down without the others.
    """
    return ZenohSettings(
        connect=tuple(connect), credentials=credentials.only(identity), identity=identity, join_timeout_s=join_timeout_s
    )


_MESSAGES = {
    "publish": ["put", "delete"],
    "serve": ["declare_queryable", "reply"],
    "query": ["query"],
    "token": ["liveliness_token"],
}
_ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]


def access_control(credentials: RunCredentials, *, tls: bool = False) -> dict[str, Any]:
    """Return the hub's Zenoh ``access_control`` config for the run: default deny, each identity its grants.

    Every identity may subscribe (samples and liveliness) under the run's root; what the hub sends is not filtered
    (it goes only to sessions that authenticated). Rules apply to what the hub *receives* from each member. A member
    is known by its user name, or with ``tls`` by its certificate's common name (the run's authority issued it).
    """
    keys = credentials.keys
    rules: list[dict[str, Any]] = [
        {"id": "egress", "permission": "allow", "flows": ["egress"], "messages": _ALL_MESSAGES, "key_exprs": ["**"]},
        {
            "id": "read",
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": [keys.all()],
        },
    ]
    identities = credentials.identities
    policies: dict[str, list[str]] = {i: ["egress", "read"] for i in identities}
    for n, grant in enumerate(grants_for(keys, credentials.fleet)):
        rule_id = f"{grant.identity}-{grant.action}-{n}"
        rules.append(
            {
                "id": rule_id,
                "permission": "allow",
                "flows": ["ingress"],
                "messages": _MESSAGES[grant.action],
                "key_exprs": list(grant.keys),
            }
        )
        policies[grant.identity].append(rule_id)
    for robot in credentials.fleet or (keys.robot,):
        prefix = f"{keys.root}/{robot}/"
        for relative, owner in RESERVED_TOKENS.items():
            rule_id = f"reserved-{robot}-{relative}"
            rules.append(
                {
                    "id": rule_id,
                    "permission": "deny",
                    "flows": ["ingress"],
                    "messages": ["liveliness_token"],
                    "key_exprs": [prefix + relative],
                }
            )
            mine = fleet_identity(owner, robot) if credentials.fleet else owner
            for identity in identities:
                if identity != mine:
                    policies[identity].append(rule_id)
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": i, ("cert_common_names" if tls else "usernames"): [i]} for i in identities],
        "policies": [{"rules": r, "subjects": [i]} for i, r in policies.items()],
    }


def _tls(config: Any, credentials: RunCredentials, identity: str) -> None:
    """Mutual TLS on ``config``: the run's CA is the only root, this session presents its own certificate.

    The PEMs go into the config in memory (Zenoh's ``*_base64`` fields, which it keeps as secrets), never onto a
    disk or an argv. The hub asks every member for its certificate (``enable_mtls``) and grants by its common name; a
    member presents its own and checks the hub's name against the host it connects to (Zenoh's default).
    """

    def pem(text: str) -> str:
        return json.dumps(base64.b64encode(text.encode()).decode())

    mine = credentials.certificate(HUB if identity == "hub" else identity)
    side = "listen" if identity == "hub" else "connect"
    config.insert_json5("transport/link/protocols", '["tls"]')
    config.insert_json5("transport/link/tls/root_ca_certificate_base64", pem(credentials.authority))
    config.insert_json5(f"transport/link/tls/{side}_certificate_base64", pem(mine.certificate))
    config.insert_json5(f"transport/link/tls/{side}_private_key_base64", pem(mine.private_key))
    config.insert_json5("transport/link/tls/enable_mtls", "true")
    config.insert_json5("transport/link/tls/verify_name_on_connect", "true")
    if identity == "hub":
        config.insert_json5("access_control", json.dumps(access_control(credentials, tls=True)))


def session_config(config: Any, settings: ZenohSettings, private: str) -> None:
    """Write ``settings`` into a fresh ``zenoh.Config``: scouting off, the session's mode and endpoints, and a secured
    run's authentication (the hub's password dictionary goes into ``private``, a folder only this user reads, which
    must outlive the session's opening) and access control."""
    config.insert_json5("scouting/multicast/enabled", "false")
    # No shared-memory transport: our messages are small JSON over loopback TCP, and the wheel's default (on, a
    # 16 MiB pool made lazily for any message over 3 KiB, mapped by every peer that receives from it) added about
    # 18 MB to each long-lived process on its second mission (the soak's memory step, docs/security.md).
    config.insert_json5("transport/shared_memory/enabled", "false")
    config.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
    if settings.credentials is None:
        config.insert_json5("mode", '"peer"')
        # A peer that only connects still listens on a free loopback port, so that gossip can link peers
        # that met through a third one directly (peers do not route for each other).
        config.insert_json5("listen/endpoints", json.dumps(list(settings.listen) or ["tcp/127.0.0.1:0"]))
    elif settings.identity == "hub":
        config.insert_json5("mode", '"router"')
        config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
        config.insert_json5("scouting/gossip/enabled", "false")
        # A router waits scouting/delay (500 ms) in open for scouting to find peers; a hub scouts for nobody
        # (multicast and gossip off: its members connect to it), so that was half a second of every run.
        config.insert_json5("scouting/delay", "0")
    else:
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/timeout_ms", str(round(settings.join_timeout_s * 1000)))
        config.insert_json5("listen/endpoints", "[]")
    held = settings.credentials
    if held is not None and settings.tls:  # beyond loopback: certificates, granted by common name
        _tls(config, held, settings.identity)
    elif held is not None and settings.identity == "hub":  # loopback: user/password, granted by user name
        dictionary = os.path.join(private, "users")
        users = "".join(f"{i}:{p}\n" for i, p in held.passwords.items())
        write_secret(dictionary, users, what="the hub's passwords", durable=False)  # new, 0600, no link followed
        config.insert_json5("transport/auth/usrpwd", json.dumps({"dictionary_file": dictionary}))
        config.insert_json5("access_control", json.dumps(access_control(held)))
    elif held is not None:
        auth = {"user": settings.identity, "password": held.password(settings.identity)}
        config.insert_json5("transport/auth/usrpwd", json.dumps(auth))
