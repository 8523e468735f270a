"""One hierarchy for broken infrastructure and bad input.

Expected outcomes (a mission that runs out of battery, an instruction that fails) are values, not exceptions.
These are raised only when something is wrong with what Arcus was given or with what it runs on::

    ArcusError
     +-- InputError        a file, spec, setting or message that does not parse or does not make sense
     +-- BusError          the Zenoh session could not be opened, or a query found nobody to answer
     +-- SimulatorError    the robot process or PyBullet failed
     +-- RecordingError    an MCAP file could not be written or read
          +-- DamagedRecording  a recording's CRCs or records say it is damaged where it was needed (exit 4)
"""

from __future__ import annotations

__all__ = ["ArcusError", "BusError", "DamagedRecording", "InputError", "RecordingError", "SimulatorError"]


class ArcusError(Exception):
    """Base of every error Arcus raises on purpose."""


class InputError(ArcusError):
    """Raised when a file, spec, setting or message is malformed; names the source and the field.

    Args:
        source: where the input came from (a file path, a key, "spec").
        field: the field or position inside it that is wrong ("" when the whole input is).
        message: what is wrong, in a few words.
    """

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = source
        self.field = field
        self.message = message
        where = f"{source}: {field}" if field else source
        super().__init__(f"{where}: {message}")


class BusError(ArcusError):
    """Raised when the message bus cannot be opened or a query finds nobody to answer it."""


class SimulatorError(ArcusError):
    """Raised when the robot process or the physics engine fails."""


class RecordingError(ArcusError):
    """Raised when a recording cannot be written or read back."""


class DamagedRecording(RecordingError):
    """Raised when a recording is damaged (a CRC that fails, a record that does not parse) where a command needed it.

    The message says where; the command exits 4 (the file is damaged or cut short), never with a decision difference.
    """
