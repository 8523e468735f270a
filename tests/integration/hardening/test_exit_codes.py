"""Exit codes as documented, and no silent success (issue 22, findings 10 and 11): bad input is one line and exit
2; an open daemon says it is open; a same-run replay that no session of the run would receive is refused."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, hub_settings
from arcus.runtime.messages import Keys

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]
GOLDEN = Path(__file__).resolve().parents[2] / "golden" / "a_default.mcap"


def _arcus(*argv: str, cwd: Path | None = None, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*ARCUS, *argv], capture_output=True, text=True, timeout=timeout, check=False, cwd=cwd)


class TestBadInputIsExitTwo:
    def test_a_live_port_beyond_65535(self, tmp_path: Path) -> None:
        """``run --live 99999``: a usage error naming the flag, nothing started."""
        done = _arcus("run", "--live", "99999", cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert "--live: 99999 is not a TCP port" in done.stderr  # a usage error (issue 23), exit 2 (issue 22)
        assert not (tmp_path / "runs").exists()

    def test_a_listen_endpoint_beyond_65535(self, tmp_path: Path) -> None:
        """``daemon --listen tcp/127.0.0.1:99999``: one line, exit 2, no credentials folder made."""
        done = _arcus("daemon", "--listen", "tcp/127.0.0.1:99999", "--credentials", str(tmp_path / "c"))
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines()[-1] == (
            "arcus: arguments: --listen: 'tcp/127.0.0.1:99999': 99999 is not a port number (0 to 65535)"
        )
        assert not (tmp_path / "c").exists()

    def test_a_daemon_on_a_port_already_taken(self) -> None:
        """Something listens on the port: one line naming it, exit 2 (it was exit 1 after start-up)."""
        with socket.create_server(("127.0.0.1", 0)) as taken:
            port = taken.getsockname()[1]
            done = _arcus("daemon", "--listen", f"tcp/127.0.0.1:{port}")
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines()[-1] == (
            f"arcus: arguments: --listen: cannot listen on tcp/127.0.0.1:{port}: Address already in use"
        )

    def test_a_run_id_too_long_for_a_file_name(self, tmp_path: Path) -> None:
        """A 300-character run id: refused before start-up (it was "File name too long" after), exit 2."""
        done = _arcus("run", "--run-id", "r" * 300, "--out", str(tmp_path / "runs"))
        assert done.returncode == 2, done.stderr
        assert done.stderr.strip().splitlines() == ["arcus: keys: run id: 300 characters; at most 128"]
        assert not (tmp_path / "runs").exists()


def test_an_open_daemon_says_so_on_its_first_line() -> None:
    """Without --credentials anyone on the host can drive the robot: the first line says OPEN."""
    endpoint = free_endpoint()
    daemon = subprocess.Popen(
        [*ARCUS, "daemon", "--run", "open-said", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert daemon.stdout is not None
        line = daemon.stdout.readline()
        assert "OPEN, any process on this host can drive the robot" in line
        assert "--credentials DIR" in line
    finally:
        daemon.terminate()
        _, err = daemon.communicate(timeout=15)
    assert "daemon_open" in err  # and in its log


class TestSameRunReplay:
    def test_onto_a_secured_run_is_refused(self) -> None:
        """The recorded run's keys on a secured hub: the open replayer is never admitted, so it says so in one line
        and exits 2 (it said "replayed 9763 messages", exit 0, while nothing reached a member)."""
        keys = Keys("golden-a_default")
        endpoint = free_endpoint()

        async def main() -> subprocess.CompletedProcess[str]:
            async with (
                ZenohBus(keys, hub_settings(RunCredentials.new(keys), [endpoint])) as hub,
                hub.subscribe(keys.all()),
            ):
                return await asyncio.to_thread(
                    _arcus, "replay", str(GOLDEN), "--same-run", "--rate", "0", "--connect", endpoint
                )

        done = asyncio.run(main())
        assert done.returncode == 2, done.stderr
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith("arcus: --same-run: no session of run golden-a_default subscribes to it: ")
        assert "a secured run's hub admits no replay" in last
        assert "replayed" not in done.stdout

    def test_onto_an_open_listener_is_delivered(self) -> None:
        """An open session of the recorded run listening: the replay goes through and reaches it, exit 0."""
        keys = Keys("golden-a_default")
        endpoint = free_endpoint()

        async def main() -> tuple[subprocess.CompletedProcess[str], int]:
            async with (
                ZenohBus(keys, ZenohSettings(listen=[endpoint])) as listener,
                listener.subscribe(keys.all()) as inbox,
            ):
                done = await asyncio.to_thread(
                    _arcus, "replay", str(GOLDEN), "--same-run", "--rate", "0", "--until", "3", "--connect", endpoint
                )
                return done, len(inbox.drain())

        done, received = asyncio.run(main())
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith("replayed ")
        assert received > 0
