"""The base of every wire type: ``Frozen`` (frozen, no unknown fields) and ``Message`` (what orders a bus message)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["MAX_SIM_TIME_S", "SCHEMA_VERSION", "Frozen", "Message"]


class Frozen(BaseModel):
    """Base of every wire type: frozen (immutable, hashable) and refusing fields it does not know."""

    model_config = ConfigDict(extra="forbid", frozen=True)


#: Version of the message schemas. 2: per-publisher seq across keys, ``ModelChange.op_sim_time``, lockstep ticks,
#: recorded effect exchanges and loop inputs (what ``arcus regress`` and ``arcus rerun`` need). See
#: docs/time-and-determinism.md for what a recording of another version can do.
SCHEMA_VERSION = 2


#: The latest sim time a message may be about (about 31 years): beyond it no sim time is a log time (the recorder's
#: bound), and 1e300 overflowed what derived timestamps from it (found by benchmarks/robustness.py --full).
MAX_SIM_TIME_S = 1e9


class Message(Frozen):
    """Base of every bus message: frozen, no unknown fields, ordered by (sim_time, source, seq)."""

    #: Name carried in the sample's encoding and used as the MCAP schema name.
    SCHEMA: ClassVar[str] = "arcus.Message"

    schema_version: int = SCHEMA_VERSION
    sim_time: float = Field(
        ge=0.0, le=MAX_SIM_TIME_S, allow_inf_nan=False, description="simulated seconds the message is about"
    )
    seq: int = Field(default=0, ge=0, description="per-publisher sequence number, set when published")
    source: str = Field(default="", description="the component that published it")

    @field_validator("schema_version")
    @classmethod
    def _spoken_here(cls, version: int) -> int:
        """Refuse a message of another schema version: its fields may mean something else."""
        if version != SCHEMA_VERSION:
            raise ValueError(f"this build speaks schema version {SCHEMA_VERSION}, not {version}")
        return version

    def to_bytes(self) -> bytes:
        """Return the JSON payload."""
        return self.model_dump_json(by_alias=True).encode()
