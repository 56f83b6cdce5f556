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
  extra ``viz/…`` channels, so Foxglove shows them without configuration; the
  run's :class:`ViewSource` objects add more such views (the sites' models as
  scene entities, :mod:`orchestrator.scene`).
- Metadata: the scenario text, the seed, the run id and package versions;
  at the end, the run's outcome and wall time.
- :meth:`Recorder.close` is idempotent and called on every way out, so the
  file always opens.
"""

from __future__ import annotations

import functools
import json
import logging
from collections.abc import Iterable, Sequence
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any, Protocol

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
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")},
}


def _array(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


def _primitive(**fields: dict[str, Any]) -> dict[str, Any]:
    """A scene primitive's schema: its pose, its color and ``fields``."""
    return {"type": "object", "properties": {"pose": _POSE, "color": _COLOR, **fields}}


_SCENE_ENTITY = {
    "title": "foxglove.SceneEntity",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _TIME,
        "frame_locked": {"type": "boolean"},
        "metadata": _array(
            {
                "type": "object",
                "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
            }
        ),
        "cubes": _array(_primitive(size=_VEC3)),
        "spheres": _array(_primitive(size=_VEC3)),
        "cylinders": _array(
            _primitive(size=_VEC3, bottom_scale={"type": "number"}, top_scale={"type": "number"})
        ),
        "triangles": _array(
            _primitive(
                points=_array(_VEC3),
                colors=_array(_COLOR),
                indices=_array({"type": "integer", "minimum": 0}),
            )
        ),
        # Kinds the recorder does not write (always empty lists).
        **{kind: _array({"type": "object"}) for kind in ("arrows", "lines", "texts", "models")},
    },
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
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": _array(
                {
                    "type": "object",
                    "properties": {
                        "timestamp": _TIME,
                        "type": {"type": "integer"},
                        "id": {"type": "string"},
                    },
                }
            ),
            "entities": _array(_SCENE_ENTITY),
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


def foxglove_time(t_ns: int) -> dict[str, int]:
    """A Foxglove ``time`` (``sec``, ``nsec``) of a simulated time in ns."""
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _pose_view(t_ns: int, frame: str, pose: Pose) -> dict[str, Any]:
    w, x, y, z = pose.orientation
    px, py, pz = pose.position
    return {
        "timestamp": foxglove_time(t_ns),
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
        "timestamp": foxglove_time(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": px, "y": py, "z": pz},
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


#: The robot's frames shown in Foxglove, and the world frame they hang from.
SLAVE_WORLD = "slave_world"


#: A Foxglove view of a message: its ``viz/…`` topic, its schema name (a key of
#: :data:`FOXGLOVE_SCHEMAS`) and its JSON object, or that object already encoded (UTF-8 JSON).
FoxgloveView = tuple[str, str, dict[str, Any] | bytes]


class ViewSource(Protocol):
    """More Foxglove views of the recorded messages, from state they keep (a model)."""

    def views(self, topic: str, msg: Message) -> list[FoxgloveView]:
        """The views of ``msg``, recorded on ``topic`` (none for most messages)."""
        ...


def foxglove_views(topic: str, msg: Message) -> list[FoxgloveView]:
    """Foxglove-typed views of a message: (topic, schema name, JSON object) each."""
    if isinstance(msg, SlaveOut):
        frames = (("right_hand", msg.right), ("left_hand", msg.left), ("body", msg.body))
        views: list[FoxgloveView] = [
            (f"viz/{topic}/{name}", "foxglove.PoseInFrame", _pose_view(msg.t_ns, SLAVE_WORLD, p))
            for name, p in frames
        ]
        transforms = [_transform(msg.t_ns, SLAVE_WORLD, name, p) for name, p in frames]
        views.append(("viz/tf", "foxglove.FrameTransforms", {"transforms": transforms}))
        return views
    if isinstance(msg, CameraFrame):
        view = {
            "timestamp": foxglove_time(msg.t_ns),
            "frame_id": f"camera_{msg.side}",
            "data": msg.data,
            "format": msg.format,
        }
        return [(f"viz/{topic}", "foxglove.CompressedImage", view)]
    return []


class Recorder:
    """Writes a run's messages into one MCAP file.

    ``view_sources`` add their Foxglove views of every message to :func:`foxglove_views`' ones.
    """

    def __init__(
        self,
        path: Path,
        metadata: dict[str, dict[str, str]],
        view_sources: Sequence[ViewSource] = (),
    ) -> None:
        self.path = path
        self._view_sources = tuple(view_sources)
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
        views = foxglove_views(topic, msg)
        for source in self._view_sources:
            views.extend(source.views(topic, msg))
        for view_topic, schema_name, view in views:
            vid = self._channel_id(view_topic, schema_name, _foxglove_schema_text(schema_name))
            self._writer.add_message(
                vid,
                log_time=msg.t_ns,
                publish_time=msg.t_ns,
                data=view if isinstance(view, bytes) else json.dumps(view).encode(),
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
