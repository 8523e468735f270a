"""Two hosts on one machine, for what crosses a network: Linux network namespaces joined by a veth pair.

Used by the remote-robot test and ``benchmarks/robustness.py --netns`` (root and ``ip`` from iproute2 needed;
:func:`unavailable` says why not). :class:`TwoHosts` makes two namespaces with names unique to this process, a veth
pair between them with the addresses it assigns, and removes them whatever happens; :meth:`TwoHosts.run` prefixes a
command with ``ip netns exec`` (which execs it: the process's pid is the command's own). ``python -m
arcus.runtime.bus.netns capture IFACE FILE`` records every frame on an interface with a raw ``AF_PACKET`` socket (no
tcpdump), until SIGTERM.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["TwoHosts", "capture", "two_hosts", "unavailable"]

_IP_TIMEOUT_S = 10.0


def unavailable() -> str | None:
    """Why namespaces cannot be made here (None when they can): not root, or no ``ip``."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "network namespaces need ip (Debian's iproute2)"
    return None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=_IP_TIMEOUT_S)


@dataclass(frozen=True)
class TwoHosts:
    """Two namespaces ``a`` and ``b`` joined by a veth pair: ``a`` has ``address_a`` on ``iface_a``, ``b`` the other."""

    a: str
    b: str
    iface_a: str
    iface_b: str
    address_a: str
    address_b: str

    def run(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside namespace ``host`` (``a`` or ``b``, or a namespace name)."""
        name = {"a": self.a, "b": self.b}.get(host, host)
        return ["ip", "netns", "exec", name, *argv]


@contextlib.contextmanager
def two_hosts(tag: str = "arcus", subnet: str = "10.77.0") -> Iterator[TwoHosts]:
    """Make two namespaces joined by a veth pair (``subnet``.1 and .2, /24), loopback up in each; remove them on exit.

    Names carry this process's pid, so two runs at once do not meet; addresses live inside the namespaces only.

    Raises:
        OSError: when ``ip`` refuses (the reason in the message); what was made is removed first.
    """
    pid = os.getpid()
    hosts = TwoHosts(
        a=f"{tag}-a-{pid}",
        b=f"{tag}-b-{pid}",
        iface_a=f"va{pid}"[:15],
        iface_b=f"vb{pid}"[:15],
        address_a=f"{subnet}.1",
        address_b=f"{subnet}.2",
    )
    made: list[str] = []
    try:
        for ns in (hosts.a, hosts.b):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip(
            "link",
            "add",
            hosts.iface_a,
            "netns",
            hosts.a,
            "type",
            "veth",
            "peer",
            "name",
            hosts.iface_b,
            "netns",
            hosts.b,
        )
        for ns, iface, address in (
            (hosts.a, hosts.iface_a, hosts.address_a),
            (hosts.b, hosts.iface_b, hosts.address_b),
        ):
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", iface)
            _ip("-n", ns, "link", "set", iface, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield hosts
    except subprocess.CalledProcessError as exc:
        raise OSError(f"ip {' '.join(exc.cmd[1:])}: {exc.stderr.decode(errors='replace').strip()}") from None
    finally:
        for ns in reversed(made):  # deleting a namespace deletes the veth end inside it, and so the pair
            with contextlib.suppress(subprocess.SubprocessError, OSError):
                _ip("netns", "delete", ns)


def capture(iface: str, out: Path) -> None:
    """Write every frame seen on ``iface`` to ``out`` (raw bytes, concatenated) until SIGTERM or SIGINT."""
    eth_p_all = 0x0003
    stop = False

    def finish(_signum: int, _frame: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, finish)
    signal.signal(signal.SIGINT, finish)
    with socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(eth_p_all)) as raw, out.open("wb") as sink:
        raw.bind((iface, 0))
        raw.settimeout(0.2)
        print("capturing", flush=True)  # the caller waits for this line: frames from here on are seen
        while not stop:
            try:
                sink.write(raw.recv(65535))
            except TimeoutError:
                continue
            except InterruptedError:
                continue


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] != "capture":
        sys.exit("usage: python -m arcus.runtime.bus.netns capture IFACE FILE")
    capture(sys.argv[2], Path(sys.argv[3]))
