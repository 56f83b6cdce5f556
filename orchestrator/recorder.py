"""The recorder: every topic of a run into ``DIR/run.mcap`` (DESIGN.md §4).

- One MCAP channel per key suffix (``master/out``, ``net/to_slave`` …), JSON
  messages with their JSON Schema, zstd-compressed chunks, log time =
  publish time = the message's simulated time.
- In lockstep mode messages are written step by step in a canonical order
  (grant, events, then by topic and sequence number), once the *done* counts
  say the step is complete, so two runs of one scenario and seed give the
  same file content message for message.
- Messages that fail validation are dropped and counted (they come from
  outside the simulation), so a run with garbage on the bus records exactly
  what a clean run records.
- Standard Foxglove schemas for what has one (poses, compressed images) on
  extra ``viz/…`` channels, so Foxglove shows them without configuration.
- Metadata: the scenario text, the seed, the run id and package versions;
  at the end, the run's outcome and wall time.
- :meth:`Recorder.close` is idempotent and called on every way out, so the
  file always opens.
"""

from __future__ import annotations

import functools
import json
import logging
from collections.abc import Iterable
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from sides.bus.messages import CameraFrame, Message, Pose, SlaveOut

log = logging.getLogger(__name__)

#: Chunk size of the MCAP file: small enough that a hard crash loses little.
CHUNK_SIZE_BYTES = 256 * 1024
#: Packages whose versions are stored with every recording.
VERSIONED_PACKAGES: tuple[str, ...] = (
    "telewalk",
    "eclipse-zenoh",
    "mcap",
    "pydantic",
    "numpy",
    "scipy",
    "mujoco",
    "casadi",
    "control",
    "fmpy",
)

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
_VEC3 = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z")},
}
_QUAT = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
}
#: The JSON Schemas of the Foxglove message types the recorder writes.
FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "pose": {
                "type": "object",
                "properties": {"position": _VEC3, "orientation": _QUAT},
            },
        },
    },
    "foxglove.FrameTransforms": {
        "title": "foxglove.FrameTransforms",
        "type": "object",
        "properties": {
            "transforms": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "parent_frame_id": {"type": "string"},
                        "child_frame_id": {"type": "string"},
                        "translation": _VEC3,
                        "rotation": _QUAT,
                    },
                },
            }
        },
    },
    "foxglove.CompressedImage": {
        "title": "foxglove.CompressedImage",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
            "format": {"type": "string"},
        },
    },
}


@functools.cache
def _foxglove_schema_text(name: str) -> str:
    return json.dumps(FOXGLOVE_SCHEMAS[name], sort_keys=True)


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a recording depends on."""
    out = {}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _pose_view(t_ns: int, frame: str, pose: Pose) -> dict[str, Any]:
    w, x, y, z = pose.orientation
    px, py, pz = pose.position
    return {
        "timestamp": _stamp(t_ns),
        "frame_id": frame,
        "pose": {
            "position": {"x": px, "y": py, "z": pz},
            "orientation": {"x": x, "y": y, "z": z, "w": w},
        },
    }


def _transform(t_ns: int, parent: str, child: str, pose: Pose) -> dict[str, Any]:
    w, x, y, z = pose.orientation
    px, py, pz = pose.position
    return {
        "timestamp": _stamp(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": px, "y": py, "z": pz},
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


#: The robot's frames shown in Foxglove, and the world frame they hang from.
SLAVE_WORLD = "slave_world"


def foxglove_views(topic: str, msg: Message) -> list[tuple[str, str, dict[str, Any]]]:
    """Foxglove-typed views of a message: (topic, schema name, JSON object) each."""
    if isinstance(msg, SlaveOut):
        frames = (("right_hand", msg.right), ("left_hand", msg.left), ("body", msg.body))
        views = [
            (f"viz/{topic}/{name}", "foxglove.PoseInFrame", _pose_view(msg.t_ns, SLAVE_WORLD, p))
            for name, p in frames
        ]
        transforms = [_transform(msg.t_ns, SLAVE_WORLD, name, p) for name, p in frames]
        views.append(("viz/tf", "foxglove.FrameTransforms", {"transforms": transforms}))
        return views
    if isinstance(msg, CameraFrame):
        view = {
            "timestamp": _stamp(msg.t_ns),
            "frame_id": f"camera_{msg.side}",
            "data": msg.data,
            "format": msg.format,
        }
        return [(f"viz/{topic}", "foxglove.CompressedImage", view)]
    return []


class Recorder:
    """Writes a run's messages into one MCAP file."""

    def __init__(self, path: Path, metadata: dict[str, dict[str, str]]) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = path.open("wb")
        self._writer = Writer(
            self._fh, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD
        )
        self._writer.start(profile="", library="telewalk")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._closed = False
        self.messages_written = 0
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)

    def _schema_id(self, name: str, schema_text: str) -> int:
        sid = self._schemas.get(name)
        if sid is None:
            sid = self._writer.register_schema(name, "jsonschema", schema_text.encode())
            self._schemas[name] = sid
        return sid

    def _channel_id(self, topic: str, schema_name: str, schema_text: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schema_id(schema_name, schema_text)
            cid = self._writer.register_channel(topic, "json", sid)
            self._channels[topic] = cid
        return cid

    def write(self, topic: str, msg: Message, data: bytes) -> None:
        """Record ``msg`` (encoded as ``data``) on ``topic``, and its Foxglove views."""
        if self._closed:
            return
        cls = type(msg)
        cid = self._channel_id(topic, cls.SCHEMA_NAME, cls.json_schema_text())
        self._writer.add_message(
            cid, log_time=msg.t_ns, publish_time=msg.t_ns, data=data, sequence=msg.seq & 0xFFFFFFFF
        )
        self.messages_written += 1
        for view_topic, schema_name, view in foxglove_views(topic, msg):
            vid = self._channel_id(view_topic, schema_name, _foxglove_schema_text(schema_name))
            self._writer.add_message(
                vid,
                log_time=msg.t_ns,
                publish_time=msg.t_ns,
                data=json.dumps(view).encode(),
                sequence=msg.seq & 0xFFFFFFFF,
            )

    def write_all(self, items: Iterable[tuple[str, Message, bytes]]) -> None:
        """Record several messages in the order given."""
        for topic, msg, data in items:
            self.write(topic, msg, data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Add a metadata record (string values)."""
        if not self._closed:
            self._writer.add_metadata(name, data)

    def close(self) -> None:
        """Finish the file (summary, index). Safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._fh.close()
        log.info("recorded %d messages into %s", self.messages_written, self.path)
