"""Tests of the key space (sides/bus/keys.py) and the Zenoh session setup (sides/bus/session.py)."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
import zenoh

from sides.bus import keys
from sides.bus.session import LOCAL_LISTEN, BusConfig, free_tcp_port, open_session

# -- keys -----------------------------------------------------------------------------------------


def test_key_and_suffix() -> None:
    space = keys.KeySpace("run-1")
    assert space.prefix == "telewalk/run-1"
    assert space.key("master/out") == "telewalk/run-1/master/out"
    assert space.key(keys.done("slave")) == "telewalk/run-1/clock/done/slave"
    assert space.everything == "telewalk/run-1/**"
    assert space.suffix("telewalk/run-1/master/out") == "master/out"
    assert space.suffix(space.key("clock/done/network")) == "clock/done/network"


@pytest.mark.parametrize(
    "key",
    [
        "telewalk/run-2/master/out",  # another run
        "telewalk/run-10/master/out",  # a run whose id starts with this one
        "telewalk/run-1",  # the prefix itself
        "other/run-1/master/out",
        "master/out",
        "",
    ],
)
def test_suffix_of_a_foreign_key_is_none(key: str) -> None:
    assert keys.KeySpace("run-1").suffix(key) is None


def test_suffix_helpers() -> None:
    assert keys.done("master") == "clock/done/master"
    assert keys.to_site("slave") == "net/to_slave"
    assert keys.camera("left") == "slave/camera/left"
    assert keys.telemetry("network") == "network/telemetry"
    assert keys.timing("slave") == "slave/timing"
    assert keys.alive("orchestrator") == "alive/orchestrator"
    assert (keys.CONFIG, keys.GRANT, keys.EVENTS) == ("config", "clock/grant", "events")
    assert (keys.MASTER_OUT, keys.SLAVE_OUT, keys.NETWORK_STATS) == (
        "master/out",
        "slave/out",
        "network/stats",
    )


@pytest.mark.parametrize(
    "run_id",
    ["a/b", "*", "**", "", "x" * 65, "-lead", ".x", "a b", "a$b", "a?b", "a#b", "é"],
)
def test_invalid_run_ids_raise(run_id: str) -> None:
    with pytest.raises(ValueError, match="run id"):
        keys.check_run_id(run_id)
    with pytest.raises(ValueError, match="run id"):
        keys.KeySpace(run_id)


@pytest.mark.parametrize("run_id", ["a", "x" * 64, "exp1", "2024-05-01_run.3", "A-b_c.d"])
def test_valid_run_ids(run_id: str) -> None:
    assert keys.check_run_id(run_id) == run_id
    assert keys.KeySpace(run_id).prefix == f"telewalk/{run_id}"


# -- BusConfig ------------------------------------------------------------------------------------


def _get(cfg: zenoh.Config, path: str) -> object:
    return json.loads(cfg.get_json(path))


def test_zenoh_config_explicit_fields() -> None:
    bus = BusConfig(
        listen=["tcp/127.0.0.1:7001"],
        connect=["tcp/127.0.0.1:7002", "tcp/127.0.0.1:7003"],
        lease_ms=1234,
    )
    cfg = bus.zenoh_config()
    assert _get(cfg, "mode") == "peer"
    assert _get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:7001"]
    assert _get(cfg, "connect/endpoints") == ["tcp/127.0.0.1:7002", "tcp/127.0.0.1:7003"]
    assert _get(cfg, "scouting/multicast/enabled") is False
    assert _get(cfg, "transport/link/tx/lease") == 1234
    # a site keeps retrying its first connection while the other side starts up
    assert _get(cfg, "connect/exit_on_failure") is False
    assert _get(cfg, "connect/retry")["period_init_ms"] == bus.connect_retry_ms


def test_zenoh_config_defaults() -> None:
    bus = BusConfig()
    assert bus.mode == "peer"
    assert bus.multicast_scouting is False
    cfg = bus.zenoh_config()
    assert _get(cfg, "mode") == "peer"
    assert _get(cfg, "scouting/multicast/enabled") is False
    assert _get(cfg, "transport/link/tx/lease") == 900
    assert _get(cfg, "connect/endpoints") == []


def test_zenoh_config_client_with_multicast() -> None:
    cfg = BusConfig(mode="client", multicast_scouting=True, lease_ms=5000).zenoh_config()
    assert _get(cfg, "mode") == "client"
    assert _get(cfg, "scouting/multicast/enabled") is True
    assert _get(cfg, "transport/link/tx/lease") == 5000


def test_bus_config_refuses_bad_values() -> None:
    with pytest.raises(ValueError):
        BusConfig(mode="router")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        BusConfig(lease_ms=0)
    with pytest.raises(ValueError):
        BusConfig(listen=["tcp/127.0.0.1:1"], unknown=True)  # type: ignore[call-arg]


def test_missing_config_file_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere" / "zenoh.json5"
    with pytest.raises(FileNotFoundError, match=str(missing)):
        BusConfig(config_file=missing).zenoh_config()


def test_config_file_applied_then_overridden(tmp_path: Path) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text(
        "{\n"
        "  // a JSON5 comment\n"
        '  mode: "client",\n'
        '  metadata: { name: "from-file" },\n'
        "  scouting: { multicast: { enabled: true } },\n"
        "}\n"
    )
    cfg = BusConfig(config_file=path, listen=["tcp/127.0.0.1:7010"]).zenoh_config()
    assert _get(cfg, "metadata") == {"name": "from-file"}  # from the file
    assert _get(cfg, "mode") == "peer"  # the explicit fields win
    assert _get(cfg, "scouting/multicast/enabled") is False
    assert _get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:7010"]


def test_free_tcp_port_is_bindable() -> None:
    import socket

    port = free_tcp_port()
    assert 0 < port < 65536
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", port))


# -- a real exchange on loopback ------------------------------------------------------------------


def test_put_from_one_session_reaches_a_subscriber_on_another() -> None:
    space = keys.KeySpace("unit-test-exchange")
    port = free_tcp_port()
    a = open_session(BusConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        b = open_session(BusConfig(listen=[LOCAL_LISTEN], connect=[f"tcp/127.0.0.1:{port}"]))
        try:
            got: list[tuple[str, bytes]] = []
            lock = threading.Lock()

            def on_sample(sample: zenoh.Sample) -> None:
                with lock:
                    got.append((str(sample.key_expr), sample.payload.to_bytes()))

            sub = a.declare_subscriber(space.everything, on_sample)
            payload = b'{"hello": "from B"}'
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                b.put(space.key("master/out"), payload)
                time.sleep(0.05)
                with lock:
                    if got:
                        break
            sub.undeclare()
            with lock:
                assert got, "no sample reached session A within 2 s"
                key, data = got[0]
            assert space.suffix(key) == "master/out"
            assert data == payload
        finally:
            b.close()
    finally:
        a.close()
