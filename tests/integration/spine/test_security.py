"""A run's bus closed to outsiders: real Zenoh sessions on 127.0.0.1, a hub with the run's credentials, members."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
from collections.abc import AsyncIterator

import pytest

from arcus.runtime.bus.security import RunCredentials
from arcus.runtime.bus.zenoh_bus import ZenohBus, ZenohSettings, free_endpoint, hub_settings, member_settings
from arcus.runtime.errors import BusError, InputError
from arcus.runtime.messages import EffectReply, IgEvent, Keys, Perturbed, RunGraph, SetBattery, decode
from arcus.runtime.ports import Sample

pytestmark = pytest.mark.integration


def _ig(text: str) -> IgEvent:
    return IgEvent(sim_time=1.0, graph_id="g", index=0, status="succeeded", reason=text, x=0.0, y=0.0, charge_mwh=1.0)


def _applied(text: str) -> Perturbed:
    return Perturbed(sim_time=1.0, label=text, kind="battery", ratio=0.0, leg=0, ok=True)


_GRAPH = RunGraph(sim_time=0, graph_id="g", graph="{}")


async def _answer(_sample: Sample) -> EffectReply:
    return EffectReply(sim_time=1.0, ok=True, message="obeyed")


@contextlib.asynccontextmanager
async def _run(name: str) -> AsyncIterator[tuple[Keys, RunCredentials, str, ZenohBus, ZenohBus]]:
    """A hub, and a robot member answering effect/run_graph and perturb/set_battery."""
    keys = Keys(name)
    credentials = RunCredentials.new(keys)
    endpoint = free_endpoint()
    async with (
        ZenohBus(keys, hub_settings(credentials, [endpoint])) as hub,
        ZenohBus(keys, member_settings(credentials, "robot", [endpoint])) as robot,
        robot.serve(keys.key("effect", "run_graph"), _answer),
        robot.serve(keys.key("perturb", "set_battery"), _answer),
        robot.serve(keys.key("perturb", "set_battery") + "/*", _answer),
    ):
        yield keys, credentials, endpoint, hub, robot


async def _until(inbox: object, wanted: str) -> list[str]:
    """Collect the ``reason``/``label`` of samples until ``wanted`` arrives (a barrier on one member's link)."""
    seen: list[str] = []
    async with asyncio.timeout(10):
        async for sample in inbox:  # type: ignore[attr-defined]
            text = sample.payload.decode()
            seen.append(next(w for w in ("forged", "robot-ig", "perturber-applied", "outsider") if w in text))
            if wanted in text:
                return seen
    return seen


class TestRunCredentials:
    def test_credentials_file_is_private_and_round_trips(self, tmp_path: object) -> None:
        """Written 0600, read back equal; repr shows no password; a file others can read, or one that cannot be
        written, is refused naming the file."""
        from pathlib import Path

        credentials = RunCredentials.new(Keys("sec"))
        path = credentials.only("robot").write(Path(str(tmp_path)) / "c.json")
        assert path.stat().st_mode & 0o777 == 0o600
        back = RunCredentials.read(path)
        assert back.password("robot") == credentials.password("robot")
        assert credentials.password("robot") not in repr(credentials)
        with pytest.raises(InputError, match="daemon"):
            back.password("daemon")
        path.chmod(0o644)
        with pytest.raises(InputError, match="readable by others"):
            RunCredentials.read(path)
        with pytest.raises(InputError, match="cannot write credentials"):
            credentials.write(Path(str(tmp_path)) / "no" / "such" / "folder")

    def test_secured_settings_refuse_what_cannot_work(self) -> None:
        """Credentials over plain TCP beyond loopback (that is TLS's), a TLS endpoint without credentials or without a
        certificate, tls/ mixed with tcp/, a hub on a wildcard TLS address, an open session with allow_remote but not
        insecure, a member that listens and an unknown identity are refused."""
        credentials = RunCredentials.new(Keys("sec"))
        remote = ZenohSettings(connect=["tcp/10.0.0.1:7447"], allow_remote=True, credentials=credentials)
        with pytest.raises(InputError, match="mutual TLS: give tls/HOST:PORT"):
            dataclasses.replace(remote, identity="robot").check()
        with pytest.raises(InputError, match="needs the run's certificates"):
            ZenohSettings(connect=["tls/10.0.0.1:7447"]).check()
        with pytest.raises(InputError, match="no TLS certificate"):
            ZenohSettings(connect=["tls/10.0.0.1:7447"], credentials=credentials, identity="robot").check()
        with_ca = credentials.with_authority(lifetime_s=60, hub_hosts=["10.0.0.1"])
        with pytest.raises(InputError, match="all tls/ or all tcp/"):
            ZenohSettings(listen=["tls/10.0.0.1:1", "tcp/127.0.0.1:2"], credentials=with_ca, identity="hub").check()
        with pytest.raises(InputError, match="not a wildcard"):
            ZenohSettings(listen=["tls/0.0.0.0:7447"], credentials=with_ca, identity="hub").check()
        ZenohSettings(connect=["tls/10.0.0.1:7447"], credentials=with_ca, identity="robot").check()  # no allow_remote
        with pytest.raises(InputError, match="say --insecure"):
            ZenohSettings(connect=["tcp/10.0.0.1:7447"], allow_remote=True).check()
        ZenohSettings(connect=["tcp/10.0.0.1:7447"], allow_remote=True, insecure=True).check()
        with pytest.raises(InputError, match="listens on nothing"):
            ZenohSettings(listen=["tcp/127.0.0.1:7447"], credentials=credentials, identity="robot").check()
        with pytest.raises(InputError, match="identity"):
            ZenohSettings(connect=["tcp/127.0.0.1:7447"], credentials=credentials, identity="root").check()


class TestAccessControl:
    async def test_a_session_without_the_credential_reaches_nothing(self) -> None:
        """An open peer on the hub's port neither reaches the subscribers nor the robot's queryables."""
        async with (
            _run("sec-outsider") as (keys, _, endpoint, hub, robot),
            hub.subscribe(keys.key("sim", "*")) as inbox,
        ):
            async with ZenohBus(keys, ZenohSettings(connect=[endpoint])) as outsider:
                await outsider.publish(keys.key("sim", "ig"), _ig("outsider"), "mallory")
                with pytest.raises(BusError, match="no answer"):
                    await outsider.query(keys.key("effect", "run_graph"), _GRAPH, 1.0)
                with pytest.raises(BusError, match="no answer"):
                    await outsider.query(keys.key("perturb", "set_battery"), SetBattery(sim_time=0, charge_mwh=0), 1.0)
            await robot.publish(keys.key("sim", "ig"), _ig("robot-ig"), "robot_sim")
            assert await _until(inbox, "robot-ig") == ["robot-ig"]

    async def test_a_wrong_password_cannot_open_a_session(self) -> None:
        """A member whose password is not the run's is refused at open, with an error that holds no password."""
        async with _run("sec-wrong") as (keys, _, endpoint, _hub, _robot):
            stolen = RunCredentials("sec-wrong", "bot", {"daemon": "0" * 64})
            with pytest.raises(BusError) as refused:
                async with ZenohBus(keys, member_settings(stolen, "daemon", [endpoint], join_timeout_s=0.5)):
                    pass
            assert "0" * 64 not in str(refused.value)

    async def test_each_identity_may_only_use_the_keys_it_owns(self) -> None:
        """The perturber's forged sim/ig is dropped and effect/* is closed to it; it perturbs on its own keys only
        (perturb/<name>/perturber: the robot's report names it, and it cannot ask as the harness); the daemon may
        drive the robot."""
        async with (
            _run("sec-grants") as (keys, credentials, endpoint, hub, _robot),
            hub.subscribe(keys.all()) as inbox,
            ZenohBus(keys, member_settings(credentials, "perturber", [endpoint])) as perturber,
            ZenohBus(keys, member_settings(credentials, "daemon", [endpoint])) as daemon,
        ):
            await perturber.publish(keys.key("sim", "ig"), _ig("forged"), "perturber")
            await perturber.publish(keys.key("gauge", "ops"), _ig("forged"), "perturber")
            await perturber.publish(keys.key("perturb", "applied"), _applied("perturber-applied"), "perturber")
            assert await _until(inbox, "perturber-applied") == ["perturber-applied"]
            with pytest.raises(BusError, match="no answer"):
                await perturber.query(keys.key("effect", "run_graph"), _GRAPH, 1.0)
            own = keys.key("perturb", "set_battery/perturber")
            reply = await perturber.query(own, SetBattery(sim_time=0, charge_mwh=9))
            assert decode(EffectReply, reply.payload).ok
            for claimed in ("set_battery", "set_battery/harness"):  # the harness's keys: it cannot pass for it
                with pytest.raises(BusError, match="no answer"):
                    await perturber.query(keys.key("perturb", claimed), SetBattery(sim_time=0, charge_mwh=9), 1.0)
            reply = await daemon.query(keys.key("effect", "run_graph"), _GRAPH, 5.0)
            assert decode(EffectReply, reply.payload).message == "obeyed"

    async def test_only_the_robot_holds_the_robots_liveliness_token(self) -> None:
        """A daemon declaring alive/robot_sim is not seen as the robot; its own component's token is."""
        async with (
            _run("sec-alive") as (keys, credentials, endpoint, hub, _robot),
            hub.watch_alive(keys.alive("*")) as changes,
            ZenohBus(keys, member_settings(credentials, "daemon", [endpoint])) as daemon,
            daemon.alive("robot_sim"),
            daemon.alive("executor"),
        ):
            seen = []
            async with asyncio.timeout(10):
                async for change in changes:
                    seen.append(change.key.rsplit("/", 1)[-1])
                    if "executor" in seen:
                        break
            assert "robot_sim" not in seen


_LAYERS = ("sim/ig", "probe/ig", "gauge/ops", "model/changes", "analysis/problems", "plan/plans", "tactic/ops")
_LAYERS += ("mission/done", "log/x", "perturb/applied", "perturb/report", "effect/run_graph", "alive/x")
_OWN = {"robot": "sim/clock", "daemon": "gauge/ops", "harness": "perturb/applied", "perturber": "perturb/applied"}
_OWNED = {
    "robot": ("sim/", "perturb/report"),
    "daemon": ("probe/", "gauge/", "model/", "analysis/", "plan/", "tactic/", "mission/", "log/"),
    "harness": ("perturb/applied",),
    "perturber": ("perturb/applied",),
}


@pytest.mark.parametrize("link", ["tcp", "tls"])
@pytest.mark.parametrize("identity", sorted(_OWN))
async def test_no_identity_can_forge_another_layer(identity: str, link: str) -> None:
    """Each identity publishes on every layer: only its own samples reach the others (the forged outcome, graph,
    plan and telemetry of the issue among the refused), granted by user name on loopback TCP and by the
    certificate's common name over mutual TLS alike."""
    keys = Keys(f"sec-forge-{identity}-{link}")
    credentials = RunCredentials.new(keys)
    endpoint = free_endpoint()
    if link == "tls":
        credentials = credentials.with_authority(lifetime_s=600, hub_hosts=["127.0.0.1"])
        endpoint = endpoint.replace("tcp/", "tls/")
    async with (
        ZenohBus(keys, hub_settings(credentials, [endpoint])) as hub,
        hub.subscribe(keys.all()) as inbox,
        ZenohBus(keys, member_settings(credentials, identity, [endpoint])) as member,
    ):
        for layer in _LAYERS:
            await member.publish(keys.key(*layer.split("/")), _ig("forged"), identity)
        await member.publish(keys.key(*_OWN[identity].split("/")), _ig("barrier"), identity)
        arrived = []
        async with asyncio.timeout(10):
            async for sample in inbox:
                arrived.append(keys.relative(sample.key))
                if b"barrier" in sample.payload:
                    break
    assert arrived[:-1] == [layer for layer in _LAYERS if layer.startswith(_OWNED[identity])]


async def test_a_member_may_start_before_its_hub() -> None:
    """A robot member opened first keeps trying, and joins once the hub listens."""
    keys = Keys("sec-order")
    credentials = RunCredentials.new(keys)
    endpoint = free_endpoint()
    robot = asyncio.create_task(ZenohBus(keys, member_settings(credentials, "robot", [endpoint])).__aenter__())
    await asyncio.sleep(0.5)  # the member is retrying by now
    async with ZenohBus(keys, hub_settings(credentials, [endpoint])) as hub, hub.subscribe(keys.all()) as inbox:
        member = await asyncio.wait_for(robot, 15)
        try:
            await member.publish(keys.key("sim", "ig"), _ig("robot-ig"), "robot_sim")
            assert await _until(inbox, "robot-ig") == ["robot-ig"]
        finally:
            await member.aclose()


@pytest.mark.parametrize("held", ["perturber", "robot", "harness"])
async def test_a_member_file_cannot_log_in_as_the_daemon(held: str) -> None:
    """The password in a member's own file, offered as ``daemon`` (or as any identity but its own), opens no session:
    the hub refuses it, so whoever may perturb cannot publish ``mission/done``, and the robot's file forges no
    ``daemon`` output (issue 22, finding 1)."""
    keys = Keys(f"sec-as-daemon-{held}")
    credentials = RunCredentials.new(keys)
    endpoint = free_endpoint()
    password = credentials.password(held)
    async with ZenohBus(keys, hub_settings(credentials, [endpoint])):
        for claimed in ("daemon", *(i for i in ("robot", "harness", "perturber") if i != held)):
            forged = RunCredentials(keys.run_id, keys.robot, {claimed: password})
            with pytest.raises(BusError):
                async with ZenohBus(keys, member_settings(forged, claimed, [endpoint], join_timeout_s=1.0)):
                    pass


class TestMutualTls:
    """The run's links over TLS: members show a certificate of the run's authority, and check the hub's."""

    @staticmethod
    def _run(name: str, hub_hosts: tuple[str, ...] = ("127.0.0.1",)) -> tuple[Keys, RunCredentials, str]:
        keys = Keys(name)
        credentials = RunCredentials.new(keys).with_authority(lifetime_s=600, hub_hosts=hub_hosts)
        return keys, credentials, free_endpoint().replace("tcp/", "tls/")

    def test_a_bundle_round_trips_and_refuses_what_is_not_its_own(self, tmp_path: object) -> None:
        """A member's bundle holds its password, its certificate and the CA, no other identity's, no secret in repr;
        a certificate from another run's authority, someone else's certificate, or an expired one is refused on
        reading, naming the file."""
        import datetime
        import json
        from pathlib import Path

        folder = Path(str(tmp_path))
        keys, credentials, _ = self._run("sec-bundle")
        path = credentials.only("robot").write(folder / "robot.credentials")
        back = RunCredentials.read(path)
        assert list(back.certificates) == ["robot"]
        assert back.certificate("robot") == credentials.certificate("robot")
        assert credentials.certificate("robot").private_key not in repr(credentials) + repr(back.certificate("robot"))
        other = RunCredentials.new(keys).with_authority(lifetime_s=600, hub_hosts=[])  # the same run id, another CA
        for n, (authority, held) in enumerate(
            [
                (credentials.authority, other.certificate("robot")),
                (credentials.authority, credentials.certificate("perturber")),
            ]
        ):
            data = json.loads(path.read_text())
            data["authority"] = authority
            data["certificates"] = {"robot": {"certificate": held.certificate, "private_key": held.private_key}}
            forged = folder / f"forged-{n}"
            forged.write_text(json.dumps(data))
            forged.chmod(0o600)
            with pytest.raises(InputError, match=f"{forged}: certificates: robot: not issued by|someone else's"):
                RunCredentials.read(forged)
        then = datetime.datetime(2020, 1, 1, tzinfo=datetime.UTC)
        old = RunCredentials.new(keys).with_authority(lifetime_s=3600, hub_hosts=[], now=then)
        with pytest.raises(InputError, match="expired at 2020-01-01 01:00 UTC"):
            RunCredentials.read(old.only("robot").write(folder / "old.credentials"))

    async def test_sessions_without_the_runs_certificate_cannot_open(self) -> None:
        """No certificate, or one from another run's authority (named for the same run), opens no session."""
        keys, credentials, endpoint = self._run("sec-tls-refused")
        other = RunCredentials.new(keys).with_authority(lifetime_s=600, hub_hosts=["127.0.0.1"])
        async with ZenohBus(keys, hub_settings(credentials, [endpoint])) as hub, hub.subscribe(keys.all()) as inbox:
            with pytest.raises(BusError):
                async with ZenohBus(keys, member_settings(other, "robot", [endpoint], join_timeout_s=1.0)):
                    pass
            no_certificate = dataclasses.replace(credentials.only("robot"), certificates={})
            with pytest.raises(InputError, match="no TLS certificate"):
                ZenohBus(keys, member_settings(no_certificate, "robot", [endpoint]))
            async with ZenohBus(keys, member_settings(credentials, "robot", [endpoint])) as robot:
                await robot.publish(keys.key("sim", "ig"), _ig("robot-ig"), "robot_sim")
                assert await _until(inbox, "robot-ig") == ["robot-ig"]

    @pytest.mark.parametrize("posing", ["a member's certificate", "a hub certificate for another host"])
    async def test_a_member_refuses_a_hub_that_is_not_the_runs(self, posing: str) -> None:
        """Whoever binds the hub's port first (with the perturber's certificate, or a hub certificate naming another
        host) does not receive the robot: the robot checks the hub's certificate and does not join."""
        keys, credentials, endpoint = self._run("sec-tls-fake-hub", hub_hosts=("10.9.9.9",))
        if posing == "a member's certificate":
            fake = dataclasses.replace(credentials, certificates={"hub": credentials.certificate("perturber")})
        else:
            fake = credentials  # its hub certificate names 10.9.9.9, the robot connects to 127.0.0.1
        async with ZenohBus(keys, hub_settings(fake, [endpoint])):
            with pytest.raises(BusError):
                async with ZenohBus(keys, member_settings(credentials, "robot", [endpoint], join_timeout_s=1.0)):
                    pass
