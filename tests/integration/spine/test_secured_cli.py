"""`arcus daemon --credentials DIR`: one file per member; the run's bus admits `arcus sim` and `arcus perturb` holding
their own file, no one else; secret files are written only new."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from arcus.runtime.bus.security import COMPONENTS
from arcus.runtime.bus.zenoh_bus import free_endpoint
from arcus.runtime.cli.children import stop_children

pytestmark = pytest.mark.integration

ARCUS = [sys.executable, "-m", "arcus"]


def _perturb(endpoint: str, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*ARCUS, "perturb", "--run", "locked", "--connect", endpoint, *args],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
        env=env,
    )


def _members(folder: Path) -> dict[str, dict[str, str]]:
    """identity -> the passwords its file holds."""
    members = ("robot", "harness", "perturber", *COMPONENTS)  # and each component that can run apart
    return {i: json.loads((folder / f"{i}.credentials").read_text())["passwords"] for i in members}


def _secured_daemon(run: str, endpoint: str, credentials: Path) -> subprocess.Popen[str]:
    """`arcus daemon` of ``run`` listening on ``endpoint``, its member files written to ``credentials``; its first
    line on stdout."""
    return subprocess.Popen(
        [*ARCUS, "daemon", "--run", run, "--listen", endpoint, "--credentials", str(credentials)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )


def test_only_holders_of_the_run_credentials_reach_the_robot(tmp_path: Path) -> None:
    """The daemon makes a private folder with one 0600 file per member, each holding only its own identity, and
    prints no password; the robot joins with its file; a perturbation with the perturber's file reaches the robot
    (it obeys), one without credentials finds nobody to answer; the folder is gone once the daemon stops."""
    endpoint = free_endpoint()
    credentials = tmp_path / "locked.credentials"
    daemon = _secured_daemon("locked", endpoint, credentials)
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        line = daemon.stdout.readline()
        assert f"credentials in {credentials}" in line
        assert f"{credentials / 'perturber.credentials'} for arcus perturb" in line
        assert credentials.stat().st_mode & 0o777 == 0o700
        members = _members(credentials)
        assert {i: sorted(p) for i, p in members.items()} == {i: [i] for i in members}  # each holds itself only
        assert sorted(f.name for f in credentials.iterdir()) == sorted(f"{i}.credentials" for i in members)
        for identity in members:
            assert (credentials / f"{identity}.credentials").stat().st_mode & 0o777 == 0o600
        assert not any(p in line for held in members.values() for p in held.values())
        # sim reads the path from the environment
        env = {**os.environ, "ARCUS_CREDENTIALS": str(credentials / "robot.credentials")}
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", "locked", "--connect", endpoint],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
        )
        deadline = time.monotonic() + 60
        perturber = str(credentials / "perturber.credentials")
        while True:  # wait for the robot process to come up: its queryable answers
            held = _perturb(endpoint, "--credentials", perturber, "battery", "--charge", "100")
            if held.stdout.strip() or time.monotonic() > deadline:
                break
        assert json.loads(held.stdout)["reply"]["ok"] is True, held.stderr  # the robot answered and obeyed
        outsider = _perturb(endpoint, "battery", "--charge", "0")
        assert outsider.returncode == 1
        assert "no answer on arcus/locked/bot/perturb/set_battery" in outsider.stderr
        wrong = _perturb(endpoint, "--credentials", str(credentials / "robot.credentials"), "battery", "--charge", "0")
        assert wrong.returncode == 2  # the robot's file holds no perturber: one line, nothing sent
        assert wrong.stderr.strip().splitlines() == [
            "arcus: credentials: perturber: not in these credentials (they hold robot)"
        ]
    finally:
        stop_children(robot, daemon)
    assert not credentials.exists()  # the run's passwords went with its hub


class TestSecretFilesAreWrittenSafely:
    def test_a_credentials_path_that_exists_is_refused_and_left_alone(self, tmp_path: Path) -> None:
        """A folder someone made beforehand (they would own it, and read what goes in): exit 2, one line, untouched;
        a symlink to another folder: the same, nothing written through it."""
        planted = tmp_path / "planted"
        planted.mkdir(mode=0o777)
        target = tmp_path / "elsewhere"
        target.mkdir()
        link = tmp_path / "link"
        link.symlink_to(target)
        for path in (planted, link):
            daemon = subprocess.run(
                [*ARCUS, "daemon", "--run", "planted", "--listen", free_endpoint(), "--credentials", str(path)],
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            assert daemon.returncode == 2, daemon.stderr
            assert daemon.stderr.strip().splitlines() == [
                f"arcus: {path}: already exists: give a new path for the credentials folder"
            ]
        assert list(planted.iterdir()) == []
        assert list(target.iterdir()) == []

    def test_write_secret_creates_exclusively_without_following_links(self, tmp_path: Path) -> None:
        """A secret file is new, 0600 from creation; an existing file or a symlink (even to nothing) is refused, and
        the file or the link's target keeps what it had."""
        from arcus.runtime.bus.security import RunCredentials, write_secret
        from arcus.runtime.errors import InputError
        from arcus.runtime.messages import Keys

        fresh = write_secret(tmp_path / "new", "s3cret")
        assert fresh.stat().st_mode & 0o777 == 0o600
        theirs = tmp_path / "theirs"
        theirs.write_text("mine")
        theirs.chmod(0o666)
        victim = tmp_path / "victim"
        victim.write_text("keep")
        dangling = tmp_path / "dangling"
        dangling.symlink_to(tmp_path / "nothing-yet")
        pointing = tmp_path / "pointing"
        pointing.symlink_to(victim)
        credentials = RunCredentials.new(Keys("safe"))
        for path in (theirs, dangling, pointing):
            with pytest.raises(InputError, match="already exists"):
                credentials.write(path)
        assert theirs.read_text() == "mine"
        assert victim.read_text() == "keep"
        assert not (tmp_path / "nothing-yet").exists()


def test_a_mission_runs_on_a_secured_daemon(tmp_path: Path) -> None:
    """Daemon and robot as processes on a secured run, the harness joining as `harness`: l1 -> l2 at-goal, recorded.
    (What `arcus run --attach --credentials FILE` is to do.)"""
    import asyncio

    from arcus.runtime.bus.security import RunCredentials
    from arcus.runtime.bus.zenoh_bus import member_settings
    from arcus.runtime.cli.app import run_mission
    from arcus.runtime.domain import cp1
    from arcus.runtime.domain.spec import MissionSpec
    from arcus.runtime.harness.levels import truth_of
    from arcus.runtime.settings import ArcusSettings

    endpoint = free_endpoint()
    credentials = tmp_path / "mission.credentials"
    daemon = _secured_daemon("mission", endpoint, credentials)
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        assert "credentials in" in daemon.stdout.readline()
        robot = subprocess.Popen(
            [
                *ARCUS,
                "sim",
                "--run",
                "mission",
                "--connect",
                endpoint,
                "--credentials",
                str(credentials / "robot.credentials"),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        spec = MissionSpec(start="l1", targets=("l2",))
        harness = member_settings(RunCredentials.read(credentials / "harness.credentials"), "harness", [endpoint])
        summary = asyncio.run(
            run_mission(
                spec,
                cp1.default_map(),
                truth_of(spec),
                ArcusSettings(),
                run_id="mission",
                out_dir=tmp_path,
                attach=harness,
            )
        )
        assert summary.outcome == "at-goal"
        assert summary.messages_recorded > 100
    finally:
        stop_children(robot, daemon)


class TestBeyondLoopback:
    """What `arcus daemon` refuses before it starts anything (issue 25): one line, exit 2, no file written."""

    @staticmethod
    def _daemon(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*ARCUS, "daemon", "--run", "far", *args], capture_output=True, text=True, timeout=60, check=False, cwd=cwd
        )

    def test_tls_without_credentials_is_refused(self) -> None:
        done = self._daemon("--listen", "tls/127.0.0.1:7447")
        assert done.returncode == 2
        assert done.stderr.strip().splitlines() == [
            "arcus: --listen: tls/127.0.0.1:7447: a TLS link needs the run's certificates: "
            "give --credentials (a bundle)"
        ]

    def test_allow_remote_without_security_is_refused_unless_insecure(self, tmp_path: Path) -> None:
        """zenoh.allow_remote on an open daemon: refused; with --insecure it starts, and its first line says it is
        open to anyone who reaches it."""
        config = tmp_path / "arcus.toml"
        port = free_endpoint().rsplit(":", 1)[1]  # 127.0.0.2: beyond the loopback Arcus accepts, yet on lo
        config.write_text(f'[zenoh]\nallow_remote = true\nlisten = ["tcp/127.0.0.2:{port}"]\n')
        done = self._daemon("--config", str(config))
        assert done.returncode == 2
        assert done.stderr.strip().splitlines() == [
            "arcus: zenoh: allow_remote: an open session beyond loopback lets anyone who reaches it drive the robot: "
            "secure the run (--credentials, tls/ endpoints) or say --insecure"
        ]
        daemon = subprocess.Popen(
            [*ARCUS, "daemon", "--run", "far", "--config", str(config), "--insecure"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        try:
            assert daemon.stdout is not None
            assert "OPEN, anyone who reaches it (--insecure) can drive the robot" in daemon.stdout.readline()
        finally:
            daemon.terminate()
            daemon.wait(15)
            daemon.stdout.close()  # type: ignore[union-attr]

    def test_a_wildcard_tls_address_is_refused_and_no_file_written(self, tmp_path: Path) -> None:
        folder = tmp_path / "far.credentials"
        done = self._daemon("--listen", "tls/0.0.0.0:7447", "--credentials", str(folder))
        assert done.returncode == 2
        assert "not a wildcard" in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
        assert not folder.exists()


def test_a_mission_runs_over_mutual_tls_and_the_bundles_say_so(tmp_path: Path) -> None:
    """A secured daemon on tls/127.0.0.1: each member file is a bundle (its password, its certificate, the run's
    CA; 0600), the daemon's first line says mutual TLS and until when; `arcus sim` and `arcus run --attach` with
    their bundles run l1 -> l2 to at-goal over TLS; `arcus perturb` without its bundle is refused at once."""
    endpoint = free_endpoint().replace("tcp/", "tls/")
    credentials = tmp_path / "tls.credentials"
    daemon = _secured_daemon("tlsrun", endpoint, credentials)
    robot: subprocess.Popen[str] | None = None
    try:
        assert daemon.stdout is not None
        line = daemon.stdout.readline()
        assert "mutual TLS (this run's authority, certificates valid until" in line
        member = {i: credentials / f"{i}.credentials" for i in ("robot", "harness")}
        bundle = json.loads(member["robot"].read_text())
        assert sorted(bundle) == ["authority", "certificates", "passwords", "robot", "run"]
        assert sorted(bundle["certificates"]) == ["robot"]
        assert "PRIVATE KEY" in bundle["certificates"]["robot"]["private_key"]
        assert "PRIVATE KEY" not in line
        robot = subprocess.Popen(
            [*ARCUS, "sim", "--run", "tlsrun", "--connect", endpoint, "--credentials", str(member["robot"])],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps({"test_configuration": {"level": "a", "start-loc": "l1", "target-locs": ["l2"]}}))
        harness = str(member["harness"])
        run = subprocess.run(
            [*ARCUS, "run", str(spec), "--attach", "tlsrun", "--connect", endpoint, "--credentials", harness, "--json"],
            cwd=tmp_path,  # the recording goes to runs/ there
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert run.returncode == 0, run.stderr[-2000:]
        assert json.loads(run.stdout)["outcome"] == "at-goal"
        bare = _perturb(endpoint, "battery", "--charge", "0")
        assert bare.returncode == 2
        assert "a TLS link needs the run's certificates" in bare.stderr
    finally:
        stop_children(robot, daemon)
