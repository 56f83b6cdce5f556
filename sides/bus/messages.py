"""Typed, versioned messages of DESIGN.md §2 and their JSON codec.

Every message carries ``v`` (its format version), ``t_ns`` (the simulated
time, integer nanoseconds, at which its content was sampled) and ``seq`` (a
per-publisher, per-key sequence number counted from 0). The wire format is
UTF-8 JSON, so that a recording opens in Foxglove and the ``mcap`` tools
without a plugin; each message class has a JSON Schema that the recorder
writes into the MCAP file.

Decoding validates (:class:`Decoder`): garbage bytes, unknown keys and
versions, wrong vector lengths, non-finite numbers and non-unit quaternions
are rejected and counted, never raised into a control loop.
"""

from __future__ import annotations

import fnmatch
import functools
import json
import logging
import math
from collections import Counter
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeFloat,
    NonNegativeInt,
    ValidationError,
)

log = logging.getLogger(__name__)

#: Largest deviation of a quaternion's norm from 1 that a decoder accepts.
QUATERNION_NORM_TOLERANCE = 1e-6


def _unit_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ValueError(f"quaternion {q} has norm {norm:.9g}, not 1")
    return q


def _sorted(d: dict[str, Any]) -> dict[str, Any]:
    return dict(sorted(d.items()))


Vec3 = tuple[float, float, float]
Wrench = tuple[float, float, float, float, float, float]
Quaternion = Annotated[tuple[float, float, float, float], AfterValidator(_unit_quaternion)]
"""A unit quaternion (w, x, y, z), as in MuJoCo."""
IDENTITY: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


class Message(_Strict):
    """Fields every message has."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Message"
    VERSION: ClassVar[int] = 1

    v: int = Field(1, description="message format version")
    t_ns: NonNegativeInt = Field(description="simulated time at which the content was sampled, ns")
    seq: NonNegativeInt = Field(description="per-publisher, per-key sequence number from 0")

    def model_post_init(self, context: Any, /) -> None:
        if self.v != self.VERSION:
            raise ValueError(
                f"{self.SCHEMA_NAME} version {self.v} is unknown (this is v{self.VERSION})"
            )

    def encode(self) -> bytes:
        """The message as UTF-8 JSON bytes."""
        return self.model_dump_json().encode()

    @classmethod
    @functools.cache
    def json_schema_text(cls) -> str:
        """The JSON Schema of the message, as the recorder stores it (computed once per class)."""
        schema = cls.model_json_schema()
        schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
        schema["title"] = cls.SCHEMA_NAME
        return json.dumps(schema, sort_keys=True)


# -- pieces ------------------------------------------------------------------------------------


class Pose(_Strict):
    """A rigid pose in a site's world frame."""

    position: Vec3 = Field(description="position, m")
    orientation: Quaternion = Field(IDENTITY, description="unit quaternion (w, x, y, z)")


class ArmReference(_Strict):
    """What the operator does with one haptic handle."""

    wrench: Wrench = Field(
        description="force (N) and torque (N m) applied at the handle, world axes"
    )
    gripper: float = Field(
        ge=0.0, le=1.0, description="gripper aperture reference, 0 closed .. 1 open"
    )


class EventBody(_Strict):
    """A scenario event or a run-phase change."""

    kind: Literal["set", "phase", "abort", "end"]
    set: Annotated[dict[str, Any], AfterValidator(_sorted)] = Field(
        default_factory=dict, description="dotted scenario path -> value"
    )
    reason: str = ""


class Delivery(_Strict):
    """One message the network delivers: the original payload, unchanged."""

    key: str = Field(description="suffix of the key the message was published on")
    due_ns: NonNegativeInt = Field(description="simulated arrival time at the receiver, ns")
    payload: str = Field(description="the original message, byte for byte (UTF-8 JSON)")


# -- messages ----------------------------------------------------------------------------------


class Grant(Message):
    """Lockstep grant of step ``step``: advance from ``t_ns`` to ``t_ns + h_ns``."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Grant"
    step: NonNegativeInt
    h_ns: int = Field(gt=0)
    events: list[EventBody] = Field(default_factory=list, description="events applied in this step")


class Done(Message):
    """A site finished step ``step``; ``counts`` are the messages it published in it, per key."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Done"
    site: str
    step: NonNegativeInt
    counts: Annotated[dict[str, NonNegativeInt], AfterValidator(_sorted)] = Field(
        default_factory=dict
    )


class Event(Message):
    """A message on the ``events`` key."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Event"
    event: EventBody


class MasterOut(Message):
    """Master → slave (DESIGN.md §2): per arm the operator's wrench and gripper; head reference."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.MasterOut"
    right: ArmReference
    left: ArmReference
    head: Quaternion = Field(IDENTITY, description="head orientation reference (w, x, y, z)")


class SlaveOut(Message):
    """Slave → master: hand poses, body (waist) pose and the last master message applied."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.SlaveOut"
    right: Pose
    left: Pose
    body: Pose
    master_seq: int = Field(ge=-1, description="seq of the last master/out applied, -1 for none")
    master_t_ns: int = Field(ge=-1, description="sim time of that message, -1 for none")


class CameraFrame(Message):
    """A JPEG frame of one head camera (shown as foxglove.CompressedImage)."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.CameraFrame"
    side: Literal["left", "right"]
    format: Literal["jpeg"] = "jpeg"
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    data: str = Field(description="the JPEG bytes, base64")


class Batch(Message):
    """The network's deliveries to one site for one step (``t_ns`` is the step start)."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Batch"
    step: NonNegativeInt
    items: list[Delivery] = Field(default_factory=list)


Signal = float | list[float]


class Telemetry(Message):
    """Named internal signals of a site, in sim time."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.Telemetry"
    site: str
    values: Annotated[dict[str, Signal], AfterValidator(_sorted)] = Field(default_factory=dict)


class Timing(Message):
    """Wall-clock measurements of a site and other things that do not repeat from run to run.

    ``rejected`` counts the messages a site's decoder refused (per key): they
    come from outside the simulation, so they live here, on the one channel
    the determinism check leaves out.
    """

    SCHEMA_NAME: ClassVar[str] = "telewalk.Timing"
    site: str
    values: Annotated[dict[str, float], AfterValidator(_sorted)] = Field(default_factory=dict)
    rejected: Annotated[dict[str, NonNegativeInt], AfterValidator(_sorted)] = Field(
        default_factory=dict
    )
    samples: Annotated[dict[str, list[NonNegativeFloat]], AfterValidator(_sorted)] = Field(
        default_factory=dict,
        description="per-tick wall-clock costs of the step (e.g. tick_ms: one entry per "
        "control tick, in tick order), ms",
    )


class LinkStatsEntry(_Strict):
    """Statistics of one direction of one key of the link."""

    direction: Literal["master_to_slave", "slave_to_master"]
    key: str
    offered: NonNegativeInt
    sent: NonNegativeInt
    thinned: NonNegativeInt
    late: NonNegativeInt
    lost: NonNegativeInt
    delivered: NonNegativeInt
    stale: NonNegativeInt
    loss_bursts: NonNegativeInt
    mean_burst_length: float | None
    delay_mean_ms: float | None
    delay_std_ms: float | None
    histogram_lo_ms: float
    histogram_bin_ms: float
    histogram: list[NonNegativeInt]


class LinkStats(Message):
    """The network site's statistics, cumulative since the start of the run."""

    SCHEMA_NAME: ClassVar[str] = "telewalk.LinkStats"
    links: list[LinkStatsEntry]
    late_deliveries: NonNegativeInt = Field(
        0, description="messages delivered after their due step (0 whenever lockstep is exact)"
    )


#: Which message class travels on which key suffix (``*`` is one key chunk).
KEY_TYPES: tuple[tuple[str, type[Message]], ...] = (
    ("clock/grant", Grant),
    ("clock/done/*", Done),
    ("events", Event),
    ("master/out", MasterOut),
    ("slave/out", SlaveOut),
    ("slave/camera/*", CameraFrame),
    ("net/to_*", Batch),
    ("network/stats", LinkStats),
    ("*/telemetry", Telemetry),
    ("*/timing", Timing),
)

ALL_MESSAGE_TYPES: tuple[type[Message], ...] = tuple(t for _, t in KEY_TYPES)


def message_type(suffix: str) -> type[Message] | None:
    """The message class carried on ``suffix``, or None for a key no message uses."""
    chunks = suffix.split("/")
    if not all(chunks):
        return None  # a key chunk is never empty
    for pattern, cls in KEY_TYPES:
        parts = pattern.split("/")
        if len(parts) == len(chunks) and all(
            fnmatch.fnmatchcase(c, p) for c, p in zip(chunks, parts, strict=True)
        ):
            return cls
    return None


class Decoder:
    """Validating decoder that counts what it rejects, per key suffix.

    ``decode`` never raises: it returns the message, or None after counting
    the rejection and logging the first few of each key.
    """

    #: How many rejections of one key are logged before the decoder goes quiet.
    LOGGED_PER_KEY = 3

    def __init__(self) -> None:
        self.rejected: Counter[str] = Counter()
        self._types: dict[str, type[Message] | None] = {}

    def decode(self, suffix: str, payload: bytes | str) -> Message | None:
        """Decode ``payload`` published on ``suffix``; None if it is not a valid message."""
        cls = self._types.get(suffix, ...)
        if cls is ...:
            cls = message_type(suffix)
            self._types[suffix] = cls
        if cls is None:
            self._reject(suffix, "no message is defined for this key")
            return None
        try:
            return cls.model_validate_json(payload)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first.get("loc", ())) or "message"
            self._reject(suffix, f"{where}: {first.get('msg', 'invalid')}")
            return None
        except (ValueError, TypeError) as exc:
            self._reject(suffix, str(exc))
            return None

    def _reject(self, suffix: str, why: str) -> None:
        self.rejected[suffix] += 1
        if self.rejected[suffix] <= self.LOGGED_PER_KEY:
            log.warning("rejected a message on %s: %s", suffix, why)
        return None

    @property
    def total_rejected(self) -> int:
        """Messages rejected so far, all keys."""
        return sum(self.rejected.values())
