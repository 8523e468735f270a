"""Endpoints and ports given on the command line, checked before anything starts (bad input is exit 2).

Zenoh refuses a port beyond 65535 or one that is taken only once a session opens, with a message of its own and
after start-up work; these checks say it first, in one line naming the flag.
"""

from __future__ import annotations

import socket
from collections.abc import Iterable

from arcus.runtime.errors import InputError

__all__ = ["check_endpoint", "check_port", "check_port_free"]


def check_port(port: int, flag: str, *, zero: bool = True) -> int:
    """Return ``port`` if it is a TCP port number (0, a free one, only when ``zero``).

    Raises:
        InputError: naming ``flag`` when it is not.
    """
    low = 0 if zero else 1
    if not low <= port <= 65535:
        raise InputError("arguments", flag, f"{port} is not a port number ({low} to 65535)")
    return port


def check_endpoint(endpoint: str, flag: str) -> tuple[str, str, int]:
    """Return ``(protocol, host, port)`` of a Zenoh endpoint ``tcp/HOST:PORT`` (or udp, tls, quic).

    Raises:
        InputError: naming ``flag`` and the endpoint when it is not of that form or its port is out of range.
    """
    protocol, _, address = endpoint.split("#", 1)[0].split("?", 1)[0].partition("/")
    host, _, port_text = address.rpartition(":")
    if not protocol or not host or not port_text.isdigit():
        raise InputError("arguments", flag, f"{endpoint!r} is not an endpoint of the form tcp/HOST:PORT")
    port = int(port_text)
    if port > 65535:
        raise InputError("arguments", flag, f"{endpoint!r}: {port} is not a port number (0 to 65535)")
    return protocol, host, port


def check_port_free(endpoints: Iterable[str], flag: str) -> None:
    """Refuse a TCP (or TLS) endpoint to listen on whose port something else already listens on.

    Raises:
        InputError: naming ``flag`` and the endpoint.
    """
    for endpoint in endpoints:
        protocol, host, port = check_endpoint(endpoint, flag)
        if protocol not in ("tcp", "tls") or port == 0:  # TLS listens on TCP too
            continue
        bare = host.strip("[]")
        family = socket.AF_INET6 if ":" in bare else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a port in TIME_WAIT is free to listen on
            try:
                probe.bind((bare, port))
            except OSError as exc:
                raise InputError("arguments", flag, f"cannot listen on {endpoint}: {exc.strerror or exc}") from None
