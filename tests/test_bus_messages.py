"""Tests of the typed bus messages and their validating codec (sides/bus/messages.py)."""

from __future__ import annotations

import base64
import json
import math
import random

import pytest

from sides.bus.messages import (
    ALL_MESSAGE_TYPES,
    KEY_TYPES,
    QUATERNION_NORM_TOLERANCE,
    ArmReference,
    Batch,
    CameraFrame,
    Decoder,
    Delivery,
    Done,
    Event,
    EventBody,
    Grant,
    LinkStats,
    LinkStatsEntry,
    MasterOut,
    Message,
    Pose,
    SlaveOut,
    Telemetry,
    Timing,
    message_type,
)

MS = 1_000_000


def _unit(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)  # type: ignore[return-value]


def master_out(seq: int = 3, fx: float = 1.0 / 3.0) -> MasterOut:
    return MasterOut(
        t_ns=60 * MS,
        seq=seq,
        right=ArmReference(wrench=(fx, -2.5, 3e-300, 4.0, 5.0, -6.125), gripper=0.25),
        left=ArmReference(wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0),
        head=_unit((0.9, 0.1, -0.2, 0.3)),
    )


def slave_out(seq: int = 7) -> SlaveOut:
    return SlaveOut(
        t_ns=80 * MS,
        seq=seq,
        right=Pose(position=(0.1, -0.2, 1.05), orientation=_unit((0.5, 0.5, 0.5, -0.5))),
        left=Pose(position=(0.1, 0.2, 1.05)),
        body=Pose(position=(0.0, 0.0, 0.75), orientation=_unit((0.99, 0.0, 0.0, 0.141))),
        master_seq=2,
        master_t_ns=40 * MS,
    )


def link_stats() -> LinkStats:
    entry = LinkStatsEntry(
        direction="master_to_slave",
        key="master/out",
        offered=50,
        sent=50,
        thinned=0,
        late=0,
        lost=1,
        delivered=49,
        stale=0,
        loss_bursts=1,
        mean_burst_length=1.0,
        delay_mean_ms=140.02,
        delay_std_ms=1.97,
        histogram_lo_ms=134.0,
        histogram_bin_ms=1.0,
        histogram=[0, 1, 2, 5, 10, 12, 10, 5, 3, 1, 1, 0],
    )
    return LinkStats(t_ns=1_000 * MS, seq=0, links=[entry], late_deliveries=0)


#: One example of every message class, by class.
SAMPLES: dict[type[Message], Message] = {
    Grant: Grant(
        t_ns=40 * MS,
        seq=2,
        step=2,
        h_ns=20 * MS,
        events=[EventBody(kind="set", set={"network.master_to_slave.loss": 0.05})],
    ),
    Done: Done(
        t_ns=60 * MS, seq=2, site="master", step=2, counts={"master/out": 1, "master/timing": 1}
    ),
    Event: Event(t_ns=0, seq=0, event=EventBody(kind="abort", reason="operator pressed stop")),
    MasterOut: master_out(),
    SlaveOut: slave_out(),
    CameraFrame: CameraFrame(
        t_ns=200 * MS,
        seq=1,
        side="left",
        width=320,
        height=240,
        data=base64.b64encode(b"\xff\xd8\xff\xe0fakejpeg\xff\xd9").decode(),
    ),
    Batch: Batch(
        t_ns=160 * MS,
        seq=8,
        step=8,
        items=[
            Delivery(key="master/out", due_ns=161_234_567, payload=master_out().encode().decode())
        ],
    ),
    LinkStats: link_stats(),
    Telemetry: Telemetry(
        t_ns=20 * MS, seq=0, site="slave", values={"com_z": 0.81, "zmp": [0.01, -0.02]}
    ),
    Timing: Timing(
        t_ns=20 * MS, seq=0, site="slave", values={"step_ms": 1.5}, rejected={"master/out": 2}
    ),
}


def concrete(pattern: str, fill: str = "master") -> str:
    """A key suffix matching ``pattern`` (``*`` replaced by one concrete chunk)."""
    return pattern.replace("to_*", "to_slave").replace("camera/*", "camera/left").replace("*", fill)


# -- round trip ----------------------------------------------------------------------------------


def test_every_key_type_has_a_sample() -> None:
    assert set(ALL_MESSAGE_TYPES) == set(SAMPLES), "add a sample for a new message type"


@pytest.mark.parametrize(("pattern", "cls"), KEY_TYPES, ids=[p for p, _ in KEY_TYPES])
def test_round_trip_on_its_key(pattern: str, cls: type[Message]) -> None:
    suffix = concrete(pattern)
    assert message_type(suffix) is cls
    msg = SAMPLES[cls]
    data = msg.encode()
    assert isinstance(data, bytes)
    json.loads(data)  # plain JSON
    decoder = Decoder()
    back = decoder.decode(suffix, data)
    assert back == msg
    assert type(back) is cls
    assert back.encode() == data  # byte for byte
    assert decoder.total_rejected == 0
    # str payloads are accepted as well
    assert decoder.decode(suffix, data.decode()) == msg


def test_floats_round_trip_exactly() -> None:
    msg = master_out(fx=0.1 + 0.2)
    back = Decoder().decode("master/out", msg.encode())
    assert isinstance(back, MasterOut)
    assert back.right.wrench[0] == 0.1 + 0.2
    assert back.right.wrench[2] == 3e-300
    assert back.head == msg.head


# -- rejections ----------------------------------------------------------------------------------


def _mutate(data: bytes, old: bytes, new: bytes) -> bytes:
    assert data.count(old) == 1, (old, data)
    return data.replace(old, new)


def _assert_rejected(suffix: str, payload: bytes | str) -> Decoder:
    decoder = Decoder()
    assert decoder.decode(suffix, payload) is None
    assert decoder.rejected[suffix] == 1
    assert decoder.total_rejected == 1
    return decoder


def test_random_bytes_rejected_and_counted() -> None:
    rng = random.Random(5)
    decoder = Decoder()
    n = 200
    for _ in range(n):
        blob = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 64)))
        assert decoder.decode("master/out", blob) is None
    for blob in (b"", b"\xff\xfe\x00", b"null", b"[]", b"42", b'"text"', b"{}"):
        assert decoder.decode("slave/out", blob) is None
    assert decoder.rejected["master/out"] == n
    assert decoder.rejected["slave/out"] == 7
    assert decoder.total_rejected == n + 7


def test_truncated_json_rejected() -> None:
    data = master_out().encode()
    decoder = Decoder()
    for cut in (1, len(data) // 3, len(data) // 2, len(data) - 1):
        assert decoder.decode("master/out", data[:cut]) is None
    assert decoder.rejected["master/out"] == 4


@pytest.mark.parametrize("token", [b"NaN", b"Infinity", b"-Infinity", b"1e999"])
def test_non_finite_wrench_rejected(token: bytes) -> None:
    data = master_out(fx=0.5).encode()
    _assert_rejected("master/out", _mutate(data, b"[0.5,", b"[" + token + b","))


@pytest.mark.parametrize("token", [b"NaN", b"Infinity"])
def test_non_finite_position_rejected(token: bytes) -> None:
    data = slave_out().encode()
    _assert_rejected("slave/out", _mutate(data, b"[0.0,0.0,0.75]", b"[0.0," + token + b",0.75]"))


@pytest.mark.parametrize("token", [b"NaN", b"Infinity"])
def test_non_finite_telemetry_rejected(token: bytes) -> None:
    data = SAMPLES[Telemetry].encode()
    _assert_rejected("slave/telemetry", _mutate(data, b"0.81", token))
    _assert_rejected("slave/telemetry", _mutate(data, b"-0.02", token))


def test_non_finite_link_stats_rejected() -> None:
    data = link_stats().encode()
    _assert_rejected("network/stats", _mutate(data, b"140.02", b"NaN"))


def test_wrench_of_five_rejected() -> None:
    data = master_out(fx=0.5).encode()
    _assert_rejected("master/out", _mutate(data, b"[0.5,", b"["))


def test_wrench_of_seven_rejected() -> None:
    data = master_out(fx=0.5).encode()
    _assert_rejected("master/out", _mutate(data, b"[0.5,", b"[0.5,0.5,"))


def test_position_of_four_rejected() -> None:
    data = slave_out().encode()
    _assert_rejected("slave/out", _mutate(data, b"[0.1,-0.2,1.05]", b"[0.1,-0.2,1.05,0.0]"))


def test_position_of_two_rejected() -> None:
    data = slave_out().encode()
    _assert_rejected("slave/out", _mutate(data, b"[0.1,-0.2,1.05]", b"[0.1,-0.2]"))


def _slave_out_with_orientation(q: tuple[float, float, float, float]) -> bytes:
    doc = json.loads(slave_out().encode())
    doc["right"]["orientation"] = list(q)
    return json.dumps(doc).encode()


def test_non_unit_quaternion_rejected() -> None:
    _assert_rejected("slave/out", _slave_out_with_orientation((1.01, 0.0, 0.0, 0.0)))
    q = _unit((0.3, 0.4, 0.5, 0.6))
    _assert_rejected("slave/out", _slave_out_with_orientation(tuple(1.01 * c for c in q)))
    _assert_rejected("slave/out", _slave_out_with_orientation((0.0, 0.0, 0.0, 0.0)))


def test_quaternion_within_tolerance_accepted() -> None:
    q = (1.0 + QUATERNION_NORM_TOLERANCE / 2, 0.0, 0.0, 0.0)
    decoder = Decoder()
    msg = decoder.decode("slave/out", _slave_out_with_orientation(q))
    assert isinstance(msg, SlaveOut)
    assert msg.right.orientation == q
    assert decoder.total_rejected == 0
    # just outside the tolerance is refused
    q_out = (1.0 + 2 * QUATERNION_NORM_TOLERANCE, 0.0, 0.0, 0.0)
    assert decoder.decode("slave/out", _slave_out_with_orientation(q_out)) is None


def test_head_quaternion_checked_too() -> None:
    doc = json.loads(master_out().encode())
    doc["head"] = [1.01, 0.0, 0.0, 0.0]
    _assert_rejected("master/out", json.dumps(doc))


def test_unknown_version_rejected() -> None:
    for cls in (MasterOut, SlaveOut, Done, Batch):
        data = SAMPLES[cls].encode()
        assert data.startswith(b'{"v":1,')
        suffix = {MasterOut: "master/out", SlaveOut: "slave/out"}.get(
            cls, "clock/done/master" if cls is Done else "net/to_master"
        )
        _assert_rejected(suffix, b'{"v":2,' + data[len(b'{"v":1,') :])


def test_version_one_constructs_and_two_raises() -> None:
    with pytest.raises(ValueError, match="version 2"):
        MasterOut(v=2, t_ns=0, seq=0, right=master_out().right, left=master_out().left)


def test_extra_fields_rejected() -> None:
    data = master_out().encode()
    _assert_rejected("master/out", b'{"extra":1,' + data[1:])
    doc = json.loads(data)
    doc["right"]["stiffness"] = 3.0  # nested extra field
    _assert_rejected("master/out", json.dumps(doc))


def test_missing_field_rejected() -> None:
    doc = json.loads(slave_out().encode())
    del doc["master_seq"]
    _assert_rejected("slave/out", json.dumps(doc))


def test_negative_time_and_sequence_rejected() -> None:
    data = master_out().encode()
    _assert_rejected("master/out", _mutate(data, b'"t_ns":60000000', b'"t_ns":-1'))
    _assert_rejected("master/out", _mutate(data, b'"seq":3', b'"seq":-3'))


def test_gripper_out_of_range_rejected() -> None:
    data = master_out().encode()
    _assert_rejected("master/out", _mutate(data, b'"gripper":0.25', b'"gripper":1.5'))


def test_unknown_key_suffix_rejected() -> None:
    data = master_out().encode()
    decoder = Decoder()
    for suffix in ("master/in", "foo", "master/out/extra", "clock/done", "net/from_slave"):
        assert decoder.decode(suffix, data) is None
        assert decoder.rejected[suffix] == 1
    assert decoder.total_rejected == 5


def test_done_on_master_out_rejected() -> None:
    done = SAMPLES[Done].encode()
    _assert_rejected("master/out", done)
    # and a MasterOut on a done key
    _assert_rejected("clock/done/master", master_out().encode())


def test_decoder_counts_per_key_and_keeps_going() -> None:
    decoder = Decoder()
    good = master_out().encode()
    for _ in range(Decoder.LOGGED_PER_KEY + 5):
        assert decoder.decode("master/out", b"garbage") is None
    assert decoder.decode("slave/out", b"{") is None
    assert decoder.decode("master/out", good) == master_out()
    assert decoder.rejected == {"master/out": Decoder.LOGGED_PER_KEY + 5, "slave/out": 1}
    assert decoder.total_rejected == Decoder.LOGGED_PER_KEY + 6


# -- message_type ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("suffix", "cls"),
    [
        ("clock/grant", Grant),
        ("clock/done/slave", Done),
        ("clock/done/network", Done),
        ("events", Event),
        ("master/out", MasterOut),
        ("slave/out", SlaveOut),
        ("slave/camera/right", CameraFrame),
        ("net/to_master", Batch),
        ("network/stats", LinkStats),
        ("master/telemetry", Telemetry),
        ("network/timing", Timing),
        ("orchestrator/timing", Timing),
        ("clock/done/x/y", None),
        ("clock/done", None),
        ("a/b/telemetry", None),
        ("a/b/timing", None),
        ("telemetry", None),
        ("slave/camera/left/x", None),
        ("net/to_slave/x", None),
        ("master/out/x", None),
        ("x/master/out", None),
        ("config", None),
    ],
)
def test_message_type(suffix: str, cls: type[Message] | None) -> None:
    assert message_type(suffix) is cls


@pytest.mark.parametrize("suffix", ["clock/done/", "/telemetry", "slave/camera/"])
def test_message_type_star_is_not_an_empty_chunk(suffix: str) -> None:
    assert message_type(suffix) is None


# -- schema and determinism -----------------------------------------------------------------------


@pytest.mark.parametrize("cls", ALL_MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_json_schema_text(cls: type[Message]) -> None:
    text = cls.json_schema_text()
    schema = json.loads(text)
    assert schema["title"] == cls.SCHEMA_NAME
    assert cls.SCHEMA_NAME.startswith("telewalk.")
    assert schema["type"] == "object"
    assert {"v", "t_ns", "seq"} <= set(schema["properties"])
    assert "$schema" in schema
    assert cls.json_schema_text() == text  # stable


def test_schema_names_are_distinct() -> None:
    names = [cls.SCHEMA_NAME for cls in ALL_MESSAGE_TYPES]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("cls", ALL_MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_encoding_is_deterministic(cls: type[Message]) -> None:
    msg = SAMPLES[cls]
    rebuilt = cls.model_validate_json(msg.encode())  # an independent instance, same values
    assert rebuilt is not msg
    assert rebuilt.encode() == msg.encode()
    assert msg.encode() == msg.encode()


def test_master_out_built_twice_encodes_the_same() -> None:
    assert master_out().encode() == master_out().encode()
    assert master_out(seq=4).encode() != master_out().encode()
    assert master_out(fx=0.5).encode() != master_out().encode()


def test_equal_messages_encode_to_equal_bytes() -> None:
    a = Done(t_ns=0, seq=0, site="master", step=0, counts={"master/out": 1, "master/timing": 1})
    b = Done(t_ns=0, seq=0, site="master", step=0, counts={"master/timing": 1, "master/out": 1})
    assert a == b
    assert a.encode() == b.encode()
