"""Run credentials and who owns which keys: the pure half of closing a run's bus to outsiders.

Each run gets a :class:`RunCredentials`: a random password per *identity* (``robot``, ``daemon``, ``harness``,
``perturber``). One session of the run, the *hub*, listens and knows every password; the others are *members* that
connect to it with their own identity and are refused without the right password. :data:`GRANTS` says what each
identity may do under ``arcus/<run>/<robot>/``; :func:`grants_for` turns it into key expressions of one run. The hub
enforces them on everything it receives (``runtime/bus/zenoh_config.py`` translates them into Zenoh access control),
so a member that holds the ``perturber`` password still cannot publish ``sim/*`` or ask ``effect/*``.

Passwords never appear in ``repr``, logs or command lines: they travel in a file only its owner can read
(:meth:`RunCredentials.write`, mode 0600) whose path is passed to child processes.

Beyond loopback the links are mutual TLS (issue 25): :meth:`RunCredentials.with_authority` adds the run's own
certificate authority and a certificate per identity (``runtime/bus/authority.py``), and each member's file becomes a
*bundle*: its password, its certificate and key, and the run's CA certificate. The hub then grants by the
certificate's common name what it grants by user name on loopback.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import secrets
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from arcus.runtime.errors import InputError
from arcus.runtime.messages import Keys

__all__ = [
    "ACTIONS",
    "COMMAND_OF",
    "COMPONENTS",
    "CREDENTIALS_ENV",
    "GRANTS",
    "HUB",
    "IDENTITIES",
    "MEMBER_FILES",
    "RESERVED_TOKENS",
    "Action",
    "Certificate",
    "Grant",
    "RunCredentials",
    "fleet_identities",
    "fleet_identity",
    "grants_for",
    "is_identity",
    "perturb_key",
    "private_folder",
    "remove_member_files",
    "requester_of",
    "write_secret",
]

#: The common name of the hub's own TLS certificate (a server's; no member identity is called that).
HUB = "hub"

#: Environment variable a child process may read the path of its credentials file from.
CREDENTIALS_ENV = "ARCUS_CREDENTIALS"

#: The loop's components that can run in processes of their own (``arcus component NAME``), each its own identity.
#: Per component: what it publishes besides its frontier and logs, and what it asks besides the model's snapshot.
_PROBES = {"battery_probe": "battery", "location_probe": "location", "ig_probe": "ig", "scan_probe": "obstacle"}
COMPONENTS: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    **{name: ((f"probe/{key}", "probe/heartbeat"), ()) for name, key in _PROBES.items()},
    **{f"{kind}_gauge": (("gauge/ops", "gauge/heartbeat"), ()) for kind in ("battery", "location", "ig", "obstacle")},
    "model_manager": (("model/changes",), ()),
    "analysis": (("analysis/**",), ()),
    "planner": (("plan/**",), ()),
    "executor": (("tactic/**", "mission/status", "mission/done"), ("effect/**",)),
}
#: The identities of a run's sessions.
IDENTITIES = ("robot", "daemon", "harness", "perturber", *COMPONENTS)

Action = Literal["publish", "serve", "query", "token"]
#: What a grant can allow: publish samples, answer queries (declare a queryable and reply), send queries, hold a
#: liveliness token. Subscribing (samples and liveliness) is open to every identity of the run.
ACTIONS: tuple[Action, ...] = ("publish", "serve", "query", "token")

_PASSWORD_BYTES = 32


@dataclass(frozen=True)
class Grant:
    """One permission: ``identity`` may do ``action`` on the run-relative key expressions ``keys``."""

    identity: str
    action: Action
    keys: tuple[str, ...]


#: Who owns what, relative to ``arcus/<run>/<robot>/``. Anything not granted here is refused by the hub.
def _apart(name: str) -> tuple[Grant, ...]:
    """What component ``name`` may do in a process of its own: publish its outputs, its frontier and its logs, ask
    for the model's snapshot (and, the executor, the robot's effects), hold its token."""
    outputs, asks = COMPONENTS[name]
    return (
        Grant(name, "publish", (*outputs, f"frontier/{name}", "log/**")),
        Grant(name, "query", ("model/snapshot", *asks)),
        Grant(name, "token", (f"alive/{name}",)),
    )


GRANTS: tuple[Grant, ...] = (
    # The robot alone reports telemetry, answers effects and perturbations, and reports each perturbation it
    # answered, with who asked (perturb/report).
    Grant("robot", "publish", ("sim/**", "perturb/report")),
    Grant("robot", "serve", ("effect/**", "perturb/**")),
    Grant("robot", "token", ("alive/robot_sim",)),
    # The daemon's components publish their layers (and the loop's record of its inputs, and its lockstep marker),
    # answer the model snapshot and mission start, and drive the robot.
    Grant(
        "daemon",
        "publish",
        (
            "probe/**",
            "gauge/**",
            "model/**",
            "analysis/**",
            "plan/**",
            "tactic/**",
            "mission/**",
            "log/**",
            "loop/**",
            "turn/**",
            "lockstep/consumed",
        ),
    ),
    Grant("daemon", "serve", ("model/**", "mission/**")),
    Grant("daemon", "query", ("effect/**",)),
    Grant("daemon", "token", ("alive/*",)),
    # The harness (recorder, CP1's test harness, the perturbation driver) places the robot, starts the mission and
    # perturbs it, records what it applied, and releases the robot's next lockstep tick.
    Grant("harness", "publish", ("perturb/applied", "lockstep/release")),
    # Its perturbations go to perturb/<name> (or perturb/<name>/harness): the robot names the harness as their
    # requester, and no other identity may ask there.
    Grant("harness", "query", ("effect/reset", "mission/start", "model/snapshot", "perturb/*", "perturb/*/harness")),
    # `arcus perturb`: perturbations on its own keys (perturb/<name>/perturber, so the robot's report names it), the
    # snapshot they are placed from, and the record of what it did.
    Grant("perturber", "publish", ("perturb/applied",)),
    Grant("perturber", "query", ("model/snapshot", "perturb/*/perturber")),
    # `arcus component NAME`: a component in a process of its own publishes its outputs and how far it has
    # consumed, starts from the daemon's model snapshot, and holds its own token (docs/architecture.md).
    *(grant for name in COMPONENTS for grant in _apart(name)),
)

#: Liveliness tokens no identity but the owner may hold, even under a broader grant (``daemon: alive/*``).
RESERVED_TOKENS: Mapping[str, str] = {"alive/robot_sim": "robot"}


#: The file each member identity's credentials go in, inside the folder ``arcus daemon --credentials`` makes, and
#: the command that is given it: ``robot`` for ``arcus sim``, ``harness`` for ``arcus run --attach`` and
#: ``serve-cp1``-style harnesses, ``perturber`` for ``arcus perturb``.
MEMBER_FILES: Mapping[str, str] = {
    "robot": "robot.credentials",
    "harness": "harness.credentials",
    "perturber": "perturber.credentials",
    **{name: f"{name}.credentials" for name in COMPONENTS},
}


#: The command each member identity's file is given to.
COMMAND_OF: Mapping[str, str] = {
    "robot": "arcus sim",
    "harness": "arcus run --attach",
    "perturber": "arcus perturb",
    **{name: f"arcus component {name}" for name in COMPONENTS},
}

#: Who asks on the plain ``perturb/<name>`` key (the only identity granted it).
_PLAIN_REQUESTER = "harness"


def perturb_key(name: str, identity: str) -> str:
    """Return the run-relative key on which ``identity`` asks for the perturbation ``name``.

    Each identity may ask only on its own (:data:`GRANTS`), so the robot learns from the key who asked, and on a
    secured run the hub has proven it.
    """
    return f"perturb/{name}/{identity}"


def requester_of(relative: str) -> str | None:
    """Return who asked for a perturbation from the run-relative key of the query, None if the key names nobody.

    ``perturb/<name>`` is the harness's; ``perturb/<name>/<identity>`` is ``identity``'s (one of
    :data:`IDENTITIES`); anything else (a wildcard, another chunk, an unknown identity) is no one's.
    """
    parts = relative.split("/")
    if len(parts) < 2 or parts[0] != "perturb" or "*" in parts[1]:
        return None
    if len(parts) == 2:
        return _PLAIN_REQUESTER
    if len(parts) == 3 and is_identity(parts[2]):
        return parts[2]
    return None


#: The identities of one robot of a fleet (``robot@bot2``); the others serve the whole fleet.
PER_ROBOT = ("robot", *COMPONENTS)


def fleet_identity(identity: str, robot: str) -> str:
    """Robot ``robot``'s own name for ``identity`` in a fleet (``robot@bot2``): an identity of one robot is
    granted that robot's keys only; the daemon, the harness and the perturber serve every robot."""
    return f"{identity}@{robot}" if identity in PER_ROBOT else identity


def is_identity(name: str) -> bool:
    """Whether ``name`` is an identity of some run: one of :data:`IDENTITIES`, or one robot's of a fleet."""
    base, at, robot = name.partition("@")
    return name in IDENTITIES or (bool(at) and base in PER_ROBOT and bool(robot) and "/" not in robot)


def fleet_identities(robots: Sequence[str]) -> tuple[str, ...]:
    """Every identity of a run of ``robots`` (plain names for one robot)."""
    if len(robots) <= 1:
        return IDENTITIES
    shared = tuple(i for i in IDENTITIES if i not in PER_ROBOT)
    return (*shared, *(fleet_identity(i, r) for r in robots for i in PER_ROBOT))


def grants_for(keys: Keys, robots: Sequence[str] = ()) -> list[Grant]:
    """Return :data:`GRANTS` with absolute key expressions of ``keys``' run, for its robot or each of a fleet's
    ``robots`` (each robot's own identities on its own keys; the daemon also publishes the fleet's ``fleet/**``)."""
    fleet = list(robots) if len(robots) > 1 else [keys.robot]
    out = []
    for robot in fleet:
        prefix = f"{keys.root}/{robot}/"
        for g in GRANTS:
            identity = fleet_identity(g.identity, robot) if len(fleet) > 1 else g.identity
            out.append(Grant(identity, g.action, tuple(prefix + k for k in g.keys)))
    if len(fleet) > 1:
        out.append(Grant("daemon", "publish", (f"{keys.root}/fleet/**",)))
    return out


@dataclass(frozen=True)
class Certificate:
    """One identity's TLS certificate and private key (PEM), issued by its run's authority. ``repr`` shows neither."""

    certificate: str = field(repr=False)
    private_key: str = field(repr=False)


@dataclass(frozen=True)
class RunCredentials:
    """The secrets of one run: a random password per identity and, with :meth:`with_authority`, the run's CA
    certificate and a TLS certificate per identity. ``repr`` never shows a secret.

    Make one per run with :meth:`new`; hand a member only its own entry (:meth:`only`), in a file (:meth:`write`).
    """

    run_id: str
    robot: str
    passwords: Mapping[str, str] = field(repr=False)
    #: The run's CA certificate (PEM); empty when the run has no authority (loopback only).
    authority: str = field(default="", repr=False)
    certificates: Mapping[str, Certificate] = field(default_factory=dict, repr=False)
    #: A fleet's robots, in order (empty: one robot, ``robot``); each has its own identities (``robot@bot2``).
    fleet: tuple[str, ...] = ()

    @classmethod
    def new(cls, keys: Keys, fleet: Sequence[str] = ()) -> RunCredentials:
        """Return fresh credentials for every identity of ``keys``' run, or of a fleet of robots ``fleet``
        (``secrets``, 256 bits each)."""
        robots = tuple(fleet) if len(fleet) > 1 else ()
        passwords = {i: secrets.token_hex(_PASSWORD_BYTES) for i in fleet_identities(robots)}
        return cls(keys.run_id, keys.robot, passwords, fleet=robots)

    @property
    def identities(self) -> tuple[str, ...]:
        """The identities the run's hub admits."""
        return fleet_identities(self.fleet)

    def with_authority(
        self, *, lifetime_s: float, hub_hosts: Sequence[str], now: datetime.datetime | None = None
    ) -> RunCredentials:
        """Return these credentials with a new certificate authority for the run and a certificate for each of their
        identities and for the hub (named for ``hub_hosts``), valid ``lifetime_s`` from ``now`` (the wall clock:
        certificates are about hosts' time, not the mission's)."""
        from arcus.runtime.bus.authority import issue

        when = now or datetime.datetime.now(datetime.UTC)
        ca, issued = issue(self.keys, self.passwords, lifetime_s=lifetime_s, hub_hosts=hub_hosts, now=when)
        certificates = {i: Certificate(cert, key) for i, (cert, key) in issued.items()}
        return RunCredentials(self.run_id, self.robot, self.passwords, ca, certificates, self.fleet)

    @property
    def keys(self) -> Keys:
        """The run's keys."""
        return Keys(self.run_id, self.robot)

    def certificate(self, identity: str) -> Certificate:
        """Return ``identity``'s TLS certificate (``hub`` for the hub's).

        Raises:
            InputError: when these credentials hold none for it (made for loopback only, or another identity's).
        """
        try:
            return self.certificates[identity]
        except KeyError:
            held = ", ".join(self.certificates) or "none"
            why = f"they hold {held}" if self.certificates else "they were made without a certificate authority"
            raise InputError("credentials", identity, f"no TLS certificate in these credentials ({why})") from None

    def valid_until(self) -> datetime.datetime | None:
        """When the certificates end (None without an authority)."""
        if not self.authority:
            return None
        from arcus.runtime.bus.authority import valid_until

        return valid_until(self.authority)

    def password(self, identity: str) -> str:
        """Return ``identity``'s password.

        Raises:
            InputError: when these credentials do not hold that identity.
        """
        try:
            return self.passwords[identity]
        except KeyError:
            held = ", ".join(self.passwords) or "none"
            raise InputError("credentials", identity, f"not in these credentials (they hold {held})") from None

    def only(self, *identities: str) -> RunCredentials:
        """Return these credentials restricted to ``identities`` (what one child process needs); those of one
        robot of a fleet (``robot@bot2``) are made out for that robot."""
        passwords = {i: self.password(i) for i in identities}
        certificates = {i: self.certificates[i] for i in identities if i in self.certificates}
        robots = {i.partition("@")[2] for i in identities if "@" in i}
        robot = robots.pop() if len(robots) == 1 else self.robot
        return RunCredentials(self.run_id, robot, passwords, self.authority, certificates)

    def write(self, path: str | Path) -> Path:
        """Write the credentials to a new file ``path``, readable by its owner only (mode 0600 from creation).

        The file is created exclusively and without following a symlink (``write_secret``): a path that already
        exists, a file or a link planted by someone else, is refused rather than written through.

        Raises:
            InputError: naming the file when it exists or cannot be written.
        """
        data: dict[str, object] = {"run": self.run_id, "robot": self.robot, "passwords": dict(self.passwords)}
        if self.authority:
            data["authority"] = self.authority
            data["certificates"] = {
                i: {"certificate": c.certificate, "private_key": c.private_key} for i, c in self.certificates.items()
            }
        return write_secret(path, json.dumps(data), what="credentials")

    def write_members(self, folder: str | Path) -> dict[str, Path]:
        """Write one file per member identity into a new private ``folder``; return identity -> path.

        Each file holds that identity's password only (:data:`MEMBER_FILES`): whoever is given the perturber's file
        cannot log in as the daemon or the robot. The hub's own identities (``daemon``) are not written: the hub
        keeps them in memory. ``folder`` is created with mode 0700 and must not exist (``private_folder``).

        Raises:
            InputError: naming the folder when it exists or cannot be made, or a file that cannot be written.
        """
        made = private_folder(folder, what="credentials folder")
        return {i: self.only(i).write(made / name) for i, name in MEMBER_FILES.items() if i in self.passwords}

    @classmethod
    def read(cls, path: str | Path) -> RunCredentials:
        """Read credentials written by :meth:`write`.

        Raises:
            InputError: naming the file and what is wrong (missing, readable by others, malformed).
        """
        path = Path(path)
        if path.is_dir():
            files = ", ".join(f"{name} for {COMMAND_OF[i]}" for i, name in MEMBER_FILES.items() if i not in COMPONENTS)
            files += ", <name>.credentials for arcus component <name>"
            raise InputError(
                str(path), "", f"a folder, not a credentials file: give the file of your command ({files})"
            )
        try:
            mode = path.stat().st_mode
            text = path.read_text()
        except OSError as exc:
            raise InputError(str(path), "", f"cannot read credentials: {exc.strerror}") from None
        if mode & 0o077:
            raise InputError(str(path), "", f"credentials readable by others (mode {mode & 0o777:o}): chmod 600")
        try:
            data = json.loads(text)
            run, robot, passwords = data["run"], data["robot"], data["passwords"]
        except (ValueError, KeyError, TypeError):
            raise InputError(str(path), "", "not an arcus credentials file") from None
        if not (isinstance(passwords, dict) and all(isinstance(v, str) and v for v in passwords.values())):
            raise InputError(str(path), "passwords", "expected {identity: password}")
        unknown = sorted(i for i in passwords if not is_identity(i))
        if unknown:
            raise InputError(str(path), "passwords", f"unknown identities {unknown}")
        keys = Keys(run, robot)  # refuse a run or robot id that is no key segment
        authority = data.get("authority", "")
        raw = data.get("certificates", {})
        if not isinstance(authority, str) or not isinstance(raw, dict) or bool(authority) != bool(raw):
            raise InputError(str(path), "certificates", "expected the run's authority and {identity: certificate}")
        certificates: dict[str, Certificate] = {}
        if authority:
            from arcus.runtime.bus.authority import check

            now = datetime.datetime.now(datetime.UTC)
            for identity, held in raw.items():
                if identity not in passwords or not isinstance(held, dict):
                    raise InputError(str(path), "certificates", f"{identity}: no such identity in this bundle")
                cert, key = held.get("certificate"), held.get("private_key")
                if not (isinstance(cert, str) and isinstance(key, str)):
                    raise InputError(str(path), "certificates", f"{identity}: expected a certificate and a private key")
                check(keys, authority, identity, cert, key, source=str(path), now=now)
                certificates[identity] = Certificate(cert, key)
        return cls(run, robot, dict(passwords), authority, certificates)


def private_folder(folder: str | Path, *, what: str = "folder") -> Path:
    """Create ``folder`` for secrets: new, mode 0700, ours (never an existing folder or a symlink to one).

    Raises:
        InputError: naming the folder when it exists (say so: it may be someone else's) or cannot be made.
    """
    folder = Path(folder)
    try:
        os.mkdir(folder, 0o700)  # fails on anything already there, a symlink included
    except FileExistsError:
        raise InputError(str(folder), "", f"already exists: give a new path for the {what}") from None
    except OSError as exc:
        raise InputError(str(folder), "", f"cannot make the {what}: {exc.strerror}") from None
    os.chmod(folder, 0o700)  # whatever the umask took away, never more
    return folder


def write_secret(path: str | Path, text: str, *, what: str = "secret", durable: bool = True) -> Path:
    """Write ``text`` to a new file ``path`` with mode 0600: exclusive create, no symlink followed.

    A file that exists already (pre-created by another user, who would keep owning it and reading it) or a
    symlink (whose target would be overwritten) is refused, never written through.

    Raises:
        InputError: naming the file when it exists or cannot be written.
    """
    path = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise InputError(str(path), "", f"already exists: {what} are written only to a new file") from None
    except OSError as exc:
        raise InputError(str(path), "", f"cannot write {what}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            os.fchmod(f.fileno(), 0o600)
            f.write(text)
            f.flush()
            if durable:  # a file handed to another process; a private temporary one need not reach the disk
                os.fsync(f.fileno())
    except OSError as exc:
        with contextlib.suppress(OSError):
            path.unlink()
        raise InputError(str(path), "", f"cannot write {what}: {exc.strerror}") from None
    return path


def remove_member_files(folder: Path) -> None:
    """Remove what :meth:`RunCredentials.write_members` wrote into ``folder``, then the folder if it is empty."""
    for name in MEMBER_FILES.values():
        with contextlib.suppress(OSError):
            (folder / name).unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()
