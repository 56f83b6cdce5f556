"""Tests of the MCAP recorder (orchestrator/recorder.py) and the comparison of recordings
(orchestrator/compare.py)."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import pytest
from mcap.reader import make_reader

from orchestrator.compare import ChannelDigest, compare_recordings, recording_digest
from orchestrator.recorder import FOXGLOVE_SCHEMAS, Recorder, foxglove_views, package_versions
from sides.bus import keys
from sides.bus.messages import (
    ArmReference,
    CameraFrame,
    Done,
    Grant,
    MasterOut,
    Message,
    Pose,
    SlaveOut,
    Telemetry,
    Timing,
)

MS = 1_000_000
H = 20 * MS
S = math.sqrt(0.5)
RIGHT_Q = (S, 0.0, 0.0, S)  # (w, x, y, z): 90 degrees about z
BODY_Q = (0.5, 0.5, -0.5, 0.5)
JPEG = b"\xff\xd8\xff\xe0 not really a jpeg \xff\xd9"


def grant(k: int) -> Grant:
    return Grant(t_ns=k * H, seq=k, step=k, h_ns=H)


def master_out(k: int, fx: float | None = None) -> MasterOut:
    right = ArmReference(wrench=(fx if fx is not None else 0.1 * k, 0, 0, 0, 0, 0), gripper=1)
    left = ArmReference(wrench=(0, 0, 0, 0, 0, 0), gripper=0.5)
    return MasterOut(t_ns=(k + 1) * H, seq=k, right=right, left=left)


def slave_out(k: int) -> SlaveOut:
    return SlaveOut(
        t_ns=(k + 1) * H,
        seq=k,
        right=Pose(position=(0.1 * k, -0.2, 1.0), orientation=RIGHT_Q),
        left=Pose(position=(0.3, 0.2, 1.1)),
        body=Pose(position=(0.01 * k, 0.0, 0.75), orientation=BODY_Q),
        master_seq=k - 1,
        master_t_ns=k * H if k else -1,
    )


def camera(k: int) -> CameraFrame:
    return CameraFrame(
        t_ns=(k + 1) * H,
        seq=k,
        side="left",
        width=320,
        height=240,
        data=base64.b64encode(JPEG).decode(),
    )


def run_messages(
    n: int = 5, *, change: int | None = None, telemetry: bool = True, timing_value: float = 1.0
) -> list[tuple[str, Message]]:
    """A small recording's content: n steps of grant, master/out, slave/out, camera, telemetry,
    timing and done. ``change`` alters master/out of that step."""
    out: list[tuple[str, Message]] = []
    for k in range(n):
        out.append((keys.GRANT, grant(k)))
        out.append((keys.MASTER_OUT, master_out(k, fx=99.0 if k == change else None)))
        out.append((keys.SLAVE_OUT, slave_out(k)))
        out.append((keys.camera("left"), camera(k)))
        if telemetry:
            out.append(
                (
                    keys.telemetry("slave"),
                    Telemetry(t_ns=(k + 1) * H, seq=k, site="slave", values={"x": 0.5 * k}),
                )
            )
        out.append(
            (
                keys.timing("slave"),
                Timing(t_ns=(k + 1) * H, seq=k, site="slave", values={"step_ms": timing_value}),
            )
        )
        out.append((keys.done("slave"), Done(t_ns=(k + 1) * H, seq=k, site="slave", step=k)))
    return out


METADATA = {
    "scenario": {"name": "unit", "text": "schema: telewalk/scenario/v1\n"},
    "run": {"run_id": "r1", "seed": "1"},
}


def record(path: Path, items: list[tuple[str, Message]], meta: dict | None = None) -> Path:
    rec = Recorder(path, METADATA if meta is None else meta)
    try:
        rec.write_all((topic, msg, msg.encode()) for topic, msg in items)
        rec.add_metadata("outcome", {"status": "ok", "wall_time_s": "1.5"})
    finally:
        rec.close()
    return path


def read(path: Path) -> tuple[dict, list, list]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
    with path.open("rb") as fh:
        metadata = list(make_reader(fh).iter_metadata())
    return summary, messages, metadata


# -- the recorder ---------------------------------------------------------------------------------


def test_recording_opens_with_schemas_channels_and_messages(tmp_path: Path) -> None:
    items = run_messages(3)
    path = record(tmp_path / "sub" / "run.mcap", items)  # the folder is created
    summary, messages, _ = read(path)
    schemas = summary.schemas
    channels = summary.channels
    assert schemas and channels
    assert all(s.encoding == "jsonschema" for s in schemas.values())
    assert all(c.message_encoding == "json" for c in channels.values())
    by_topic = {c.topic: c for c in channels.values()}
    for topic, msg in items:
        ch = by_topic[topic]
        schema = schemas[ch.schema_id]
        assert schema.name == type(msg).SCHEMA_NAME
        assert json.loads(schema.data) == json.loads(type(msg).json_schema_text())
    # one schema per type, one channel per topic
    assert len({s.name for s in schemas.values()}) == len(schemas)
    assert len(by_topic) == len(channels)
    own = [(ch.topic, m) for _, ch, m in messages if not ch.topic.startswith("viz/")]
    assert len(own) == len(items)


def test_messages_are_recorded_byte_for_byte_at_sim_time(tmp_path: Path) -> None:
    items = run_messages(4)
    path = record(tmp_path / "run.mcap", items)
    _, messages, _ = read(path)
    recorded = [(ch.topic, m) for _, ch, m in messages if not ch.topic.startswith("viz/")]
    expected = {(topic, msg.seq): msg for topic, msg in items}
    seen = set()
    for topic, m in recorded:
        msg = expected[(topic, m.sequence)]
        assert m.data == msg.encode()
        assert m.log_time == msg.t_ns
        assert m.publish_time == msg.t_ns
        seen.add((topic, m.sequence))
    assert seen == set(expected)


def test_metadata_records(tmp_path: Path) -> None:
    path = record(tmp_path / "run.mcap", run_messages(1))
    _, _, metadata = read(path)
    records = {m.name: m.metadata for m in metadata}
    assert records["scenario"] == METADATA["scenario"]
    assert records["run"] == METADATA["run"]
    assert records["outcome"] == {"status": "ok", "wall_time_s": "1.5"}


def test_package_versions_are_strings() -> None:
    versions = package_versions()
    assert "mcap" in versions
    assert "pydantic" in versions
    assert all(isinstance(v, str) and v for v in versions.values())


def test_close_is_idempotent_and_later_writes_are_ignored(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rec = Recorder(path, METADATA)
    rec.write(keys.GRANT, grant(0), grant(0).encode())
    rec.close()
    size = path.stat().st_size
    rec.close()
    rec.write(keys.GRANT, grant(1), grant(1).encode())
    rec.add_metadata("late", {"a": "b"})
    rec.close()
    assert path.stat().st_size == size
    _, messages, metadata = read(path)
    assert [m.sequence for _, _, m in messages] == [0]
    assert "late" not in {m.name for m in metadata}
    assert rec.messages_written == 1


def test_an_empty_recording_opens(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rec = Recorder(path, {})
    rec.close()
    rec.close()
    summary, messages, _ = read(path)
    assert messages == []
    assert not summary.channels


def test_slave_out_has_foxglove_pose_channels_and_transforms(tmp_path: Path) -> None:
    msg = slave_out(2)
    path = record(tmp_path / "run.mcap", [(keys.SLAVE_OUT, msg)])
    summary, messages, _ = read(path)
    views = {ch.topic: (summary.schemas[ch.schema_id], m) for _, ch, m in messages}
    expected = {
        "viz/slave/out/right_hand": msg.right,
        "viz/slave/out/left_hand": msg.left,
        "viz/slave/out/body": msg.body,
    }
    assert set(views) == {keys.SLAVE_OUT, "viz/tf", *expected}
    schema, m = views["viz/tf"]
    assert schema.name == "foxglove.FrameTransforms"
    tf = {t["child_frame_id"]: t for t in json.loads(m.data)["transforms"]}
    assert set(tf) == {"right_hand", "left_hand", "body"}
    for name, pose in (("right_hand", msg.right), ("body", msg.body)):
        w, x, y, z = pose.orientation
        assert tf[name]["parent_frame_id"] == "slave_world"
        assert tuple(tf[name]["translation"].values()) == pose.position
        assert tf[name]["rotation"] == {"x": x, "y": y, "z": z, "w": w}
    for topic, pose in expected.items():
        schema, m = views[topic]
        assert schema.name == "foxglove.PoseInFrame"
        assert schema.encoding == "jsonschema"
        assert json.loads(schema.data) == FOXGLOVE_SCHEMAS["foxglove.PoseInFrame"]
        assert m.log_time == msg.t_ns
        doc = json.loads(m.data)
        assert doc["timestamp"] == {"sec": 0, "nsec": 60 * MS}
        assert isinstance(doc["frame_id"], str) and doc["frame_id"]
        pos = doc["pose"]["position"]
        assert (pos["x"], pos["y"], pos["z"]) == pose.position
        q = doc["pose"]["orientation"]
        assert set(q) == {"x", "y", "z", "w"}
        w, x, y, z = pose.orientation  # MuJoCo order (w, x, y, z) → Foxglove's x, y, z, w
        assert (q["x"], q["y"], q["z"], q["w"]) == (x, y, z, w)
    q = json.loads(views["viz/slave/out/right_hand"][1].data)["pose"]["orientation"]
    assert q == {"x": 0.0, "y": 0.0, "z": S, "w": S}
    q = json.loads(views["viz/slave/out/body"][1].data)["pose"]["orientation"]
    assert q == {"x": 0.5, "y": -0.5, "z": 0.5, "w": 0.5}


def test_pose_view_timestamp_splits_seconds() -> None:
    msg = slave_out(0).model_copy(update={"t_ns": 3_250_000_001})
    [(_, _, view), *_] = foxglove_views(keys.SLAVE_OUT, msg)
    assert view["timestamp"] == {"sec": 3, "nsec": 250_000_001}


def test_camera_frame_has_a_foxglove_compressed_image(tmp_path: Path) -> None:
    msg = camera(4)
    path = record(tmp_path / "run.mcap", [(keys.camera("left"), msg)])
    summary, messages, _ = read(path)
    views = {ch.topic: (summary.schemas[ch.schema_id], m) for _, ch, m in messages}
    assert set(views) == {"slave/camera/left", "viz/slave/camera/left"}
    schema, m = views["viz/slave/camera/left"]
    assert schema.name == "foxglove.CompressedImage"
    assert json.loads(schema.data) == FOXGLOVE_SCHEMAS["foxglove.CompressedImage"]
    doc = json.loads(m.data)
    assert doc["format"] == "jpeg"
    assert base64.b64decode(doc["data"]) == JPEG
    assert doc["timestamp"] == {"sec": 0, "nsec": 100 * MS}
    assert "left" in doc["frame_id"]
    assert m.log_time == msg.t_ns


def test_other_messages_have_no_views() -> None:
    assert foxglove_views(keys.MASTER_OUT, master_out(0)) == []
    assert foxglove_views(keys.GRANT, grant(0)) == []


# -- comparing recordings -------------------------------------------------------------------------


def test_identical_recordings_are_the_same(tmp_path: Path) -> None:
    a = record(tmp_path / "a.mcap", run_messages())
    # other metadata (another run id, wall time) does not matter
    b = record(tmp_path / "b.mcap", run_messages(), meta={"run": {"run_id": "r2"}})
    assert compare_recordings(a, b) == []
    da, db = recording_digest(a), recording_digest(b)
    assert da == db
    assert da[keys.MASTER_OUT] == db[keys.MASTER_OUT]
    assert isinstance(da[keys.MASTER_OUT], ChannelDigest)
    assert da[keys.MASTER_OUT].count == 5
    assert da["viz/slave/out/body"].count == 5


def test_timing_channels_are_left_out(tmp_path: Path) -> None:
    a = record(tmp_path / "a.mcap", run_messages(timing_value=1.0))
    b = record(tmp_path / "b.mcap", run_messages(timing_value=7.5))
    digest = recording_digest(a)
    assert keys.timing("slave") not in digest
    assert not any(t.endswith("/timing") for t in digest)
    assert compare_recordings(a, b) == []
    # with nothing excluded the timing channel is there and differs
    assert keys.timing("slave") in recording_digest(a, exclude=())
    assert recording_digest(a, exclude=()) != recording_digest(b, exclude=())


def test_one_changed_message_is_detected(tmp_path: Path) -> None:
    a = record(tmp_path / "a.mcap", run_messages())
    b = record(tmp_path / "b.mcap", run_messages(change=3))
    diff = compare_recordings(a, b)
    assert len(diff) == 1
    assert diff[0].startswith("master/out:")
    assert "5 vs 5" in diff[0]
    assert "differs" in diff[0]
    assert recording_digest(a)[keys.SLAVE_OUT] == recording_digest(b)[keys.SLAVE_OUT]


def test_a_missing_channel_is_detected(tmp_path: Path) -> None:
    a = record(tmp_path / "a.mcap", run_messages())
    b = record(tmp_path / "b.mcap", run_messages(telemetry=False))
    assert compare_recordings(a, b) == ["slave/telemetry: only in A"]
    assert compare_recordings(b, a) == ["slave/telemetry: only in B"]


def test_a_missing_message_is_detected(tmp_path: Path) -> None:
    items = run_messages()
    a = record(tmp_path / "a.mcap", items)
    dropped = [it for it in items if not (it[0] == keys.SLAVE_OUT and it[1].seq == 2)]
    b = record(tmp_path / "b.mcap", dropped)
    diff = compare_recordings(a, b)
    assert "slave/out: 5 vs 4 messages, content differs" in diff
    assert any(d.startswith("viz/slave/out/right_hand:") for d in diff)


def test_a_changed_log_time_is_detected(tmp_path: Path) -> None:
    items = run_messages()
    a = record(tmp_path / "a.mcap", items)
    path = tmp_path / "b.mcap"
    rec = Recorder(path, {})
    for topic, msg in items:
        shifted = msg.model_copy(update={"t_ns": msg.t_ns + 1}) if topic == keys.GRANT else msg
        rec.write(topic, shifted, msg.encode())  # same bytes, another log time
    rec.close()
    assert compare_recordings(a, path) == ["clock/grant: 5 vs 5 messages, content differs"]


@pytest.mark.parametrize("order_seed", [1, 2])
def test_digest_follows_log_time_not_write_order_within_a_topic(
    tmp_path: Path, order_seed: int
) -> None:
    import random

    items = run_messages()
    a = record(tmp_path / "a.mcap", items)
    shuffled = list(items)
    random.Random(order_seed).shuffle(shuffled)
    b = record(tmp_path / "b.mcap", shuffled)
    assert compare_recordings(a, b) == []
