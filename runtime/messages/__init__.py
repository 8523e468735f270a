"""The wire contract: every message on the bus, its schema name, and the key it travels on.

Keys are ``arcus/<run>/<robot>/<layer>/<name>``. Payloads are the JSON of these frozen pydantic models
(``extra="forbid"``), encoding ``application/json`` with the schema name (``arcus.Battery``, or a Foxglove
well-known name such as ``foxglove.PoseInFrame`` where one fits, so recordings open in Foxglove).

Every message carries what orders it: ``sim_time`` (seconds of simulated time it is about), ``seq`` (a
per-publisher sequence number, set by the bus) and ``source`` (the publishing component).

The types live in modules by what they carry, all re-exported here (``from arcus.runtime.messages import X``):
:mod:`~arcus.runtime.messages.base` (``Frozen``, ``Message``), :mod:`~arcus.runtime.messages.foxglove`,
:mod:`~arcus.runtime.messages.telemetry`, :mod:`~arcus.runtime.messages.effects`, :mod:`~arcus.runtime.messages.plans`,
:mod:`~arcus.runtime.messages.model`, :mod:`~arcus.runtime.messages.mission`, :mod:`~arcus.runtime.messages.records`,
:mod:`~arcus.runtime.messages.keys` and :mod:`~arcus.runtime.messages.codec` (the registry and ``decode``). A module
imports only the ones before it in that list.

May import: :mod:`arcus.runtime.errors` only; every layer imports these.
"""

from __future__ import annotations

from arcus.runtime.messages import base, codec, effects, foxglove, keys, mission, model, plans, records, telemetry

# Each module's __all__ is the list of its names; these imports take exactly those, so no name is listed twice.
from arcus.runtime.messages.base import *  # noqa: F403 - the wire contract re-exported whole
from arcus.runtime.messages.codec import *  # noqa: F403
from arcus.runtime.messages.effects import *  # noqa: F403
from arcus.runtime.messages.foxglove import *  # noqa: F403
from arcus.runtime.messages.keys import *  # noqa: F403
from arcus.runtime.messages.mission import *  # noqa: F403
from arcus.runtime.messages.model import *  # noqa: F403
from arcus.runtime.messages.plans import *  # noqa: F403
from arcus.runtime.messages.records import *  # noqa: F403
from arcus.runtime.messages.telemetry import *  # noqa: F403

__all__: list[str] = []
__all__ += base.__all__
__all__ += codec.__all__
__all__ += effects.__all__
__all__ += foxglove.__all__
__all__ += keys.__all__
__all__ += mission.__all__
__all__ += model.__all__
__all__ += plans.__all__
__all__ += records.__all__
__all__ += telemetry.__all__
