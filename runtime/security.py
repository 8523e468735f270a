"""Run credentials and who owns which keys: the pure half of closing a run's bus to outsiders.

Each run gets a :class:`RunCredentials`: a random password per *identity* (``robot``, ``daemon``, ``harness``,
``perturber``). One session of the run, the *hub*, listens and knows every password; the others are *members* that
connect to it with their own identity and are refused without the right password. :data:`GRANTS` says what each
identity may do under ``arcus/<run>/<robot>/``; :func:`grants_for` turns it into key expressions of one run. The hub
enforces them on everything it receives (``runtime/zenoh_bus.py`` translates them into Zenoh access control), so a
member that holds the ``perturber`` password still cannot publish ``sim/*`` or ask ``effect/*``.

Passwords never appear in ``repr``, logs or command lines: they travel in a file only its owner can read
(:meth:`RunCredentials.write`, mode 0600) whose path is passed to child processes.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from runtime.errors import InputError
from runtime.messages import Keys

__all__ = [
    "ACTIONS",
    "CREDENTIALS_ENV",
    "GRANTS",
    "IDENTITIES",
    "RESERVED_TOKENS",
    "Action",
    "Grant",
    "RunCredentials",
    "grants_for",
    "perturb_key",
    "requester_of",
]

#: Environment variable a child process may read the path of its credentials file from.
CREDENTIALS_ENV = "ARCUS_CREDENTIALS"

#: The identities of a run's sessions.
IDENTITIES = ("robot", "daemon", "harness", "perturber")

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
)

#: Liveliness tokens no identity but the owner may hold, even under a broader grant (``daemon: alive/*``).
RESERVED_TOKENS: Mapping[str, str] = {"alive/robot_sim": "robot"}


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
    if len(parts) == 3 and parts[2] in IDENTITIES:
        return parts[2]
    return None


def grants_for(keys: Keys) -> list[Grant]:
    """Return :data:`GRANTS` with absolute key expressions of ``keys``' run and robot."""
    prefix = f"{keys.root}/{keys.robot}/"
    return [Grant(g.identity, g.action, tuple(prefix + k for k in g.keys)) for g in GRANTS]


@dataclass(frozen=True)
class RunCredentials:
    """The secrets of one run: a random password per identity. ``repr`` never shows them.

    Make one per run with :meth:`new`; hand a member only its own entry (:meth:`only`), in a file (:meth:`write`).
    """

    run_id: str
    robot: str
    passwords: Mapping[str, str] = field(repr=False)

    @classmethod
    def new(cls, keys: Keys) -> RunCredentials:
        """Return fresh credentials for every identity of ``keys``' run (``secrets``, 256 bits each)."""
        return cls(keys.run_id, keys.robot, {i: secrets.token_hex(_PASSWORD_BYTES) for i in IDENTITIES})

    @property
    def keys(self) -> Keys:
        """The run's keys."""
        return Keys(self.run_id, self.robot)

    def password(self, identity: str) -> str:
        """Return ``identity``'s password.

        Raises:
            InputError: when these credentials do not hold that identity.
        """
        try:
            return self.passwords[identity]
        except KeyError:
            raise InputError("credentials", identity, f"not held here (held: {', '.join(self.passwords)})") from None

    def only(self, *identities: str) -> RunCredentials:
        """Return these credentials restricted to ``identities`` (what one child process needs)."""
        return RunCredentials(self.run_id, self.robot, {i: self.password(i) for i in identities})

    def write(self, path: str | Path) -> Path:
        """Write the credentials to ``path``, readable by its owner only (0600; created so, never widened).

        Raises:
            InputError: naming the file when it cannot be written.
        """
        path = Path(path)
        data = json.dumps({"run": self.run_id, "robot": self.robot, "passwords": dict(self.passwords)})
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            with os.fdopen(fd, "w") as f:
                os.fchmod(f.fileno(), 0o600)
                f.write(data)
        except OSError as exc:
            raise InputError(str(path), "", f"cannot write credentials: {exc.strerror}") from None
        return path

    @classmethod
    def read(cls, path: str | Path) -> RunCredentials:
        """Read credentials written by :meth:`write`.

        Raises:
            InputError: naming the file and what is wrong (missing, readable by others, malformed).
        """
        path = Path(path)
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
        unknown = sorted(set(passwords) - set(IDENTITIES))
        if unknown:
            raise InputError(str(path), "passwords", f"unknown identities {unknown}")
        Keys(run, robot)  # refuse a run or robot id that is no key segment
        return cls(run, robot, dict(passwords))
