"""Opening a Zenoh session from one typed configuration.

Peer mode with explicit endpoints and multicast scouting off by default: a
local run listens on loopback only; a run over several machines names the
endpoints (``--listen tcp/0.0.0.0:7447``, ``--connect tcp/host:7447``) or
passes a Zenoh JSON5 config file (TLS, access control), which is applied
first and then overridden by the explicit fields.

Peers find each other by gossip through the endpoints they connect to, so
every site only needs to know one address (the orchestrator's).
"""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Literal

import zenoh
from pydantic import BaseModel, ConfigDict, Field

#: Zenoh's transmit priority queues.
TX_PRIORITIES: tuple[str, ...] = (
    "control",
    "real_time",
    "interactive_high",
    "interactive_low",
    "data_high",
    "data",
    "data_low",
    "background",
)
#: Loopback endpoint with an OS-chosen port, for sites of a local run.
LOCAL_LISTEN = "tcp/127.0.0.1:0"


class BusConfig(BaseModel):
    """How a process joins the bus."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client"] = Field("peer", description="Zenoh mode of this process")
    listen: list[str] = Field(default_factory=list, description="endpoints to listen on")
    connect: list[str] = Field(default_factory=list, description="endpoints to connect to")
    multicast_scouting: bool = Field(False, description="find peers by UDP multicast on the LAN")
    config_file: Path | None = Field(None, description="a Zenoh JSON5 config applied first")
    connect_retry_ms: int = Field(
        100, gt=0, description="first retry period of a connection that failed (it then grows)"
    )
    tx_queue_batches: int = Field(
        16, ge=1, le=16, description="batches each transmit priority queue holds (Zenoh: 1..16)"
    )
    lease_ms: int = Field(
        900,
        gt=0,
        description="transport lease: a peer that stops answering is dropped after this",
    )

    def zenoh_config(self) -> zenoh.Config:
        """The ``zenoh.Config`` these settings describe."""
        if self.config_file is not None:
            if not self.config_file.is_file():
                raise FileNotFoundError(f"Zenoh config file {self.config_file} does not exist")
            cfg = zenoh.Config.from_file(str(self.config_file))
        else:
            cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(self.mode))
        if self.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(self.listen))
        if self.connect:
            cfg.insert_json5("connect/endpoints", json.dumps(self.connect))
            # Keep retrying the first connection while the other side starts up.
            cfg.insert_json5("connect/exit_on_failure", "false")
            cfg.insert_json5(
                "connect/retry",
                json.dumps({"period_init_ms": self.connect_retry_ms, "period_max_ms": 1000}),
            )
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        cfg.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        # Room for a whole lockstep step's messages in each priority queue, so that a
        # burst of puts at the end of a step never waits for the transmit thread.
        sizes = dict.fromkeys(TX_PRIORITIES, self.tx_queue_batches)
        cfg.insert_json5("transport/link/tx/queue/size", json.dumps(sizes))
        return cfg


class BusError(RuntimeError):
    """The bus cannot be joined as configured (bad endpoint, config file, address in use)."""


def open_session(config: BusConfig) -> zenoh.Session:
    """Open a Zenoh session as ``config`` says.

    Raises:
        BusError: naming what is wrong with the endpoints or the config file.
    """
    try:
        return zenoh.open(config.zenoh_config())
    except FileNotFoundError as exc:
        raise BusError(str(exc)) from exc
    except zenoh.ZError as exc:
        detail = str(exc).split(" at /", 1)[0]  # Zenoh appends its source location
        raise BusError(
            f"cannot join the bus (listen {config.listen or 'default'}, connect "
            f"{config.connect or 'none'}, config file {config.config_file or 'none'}): {detail}"
        ) from exc


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` now (for the orchestrator's local endpoint)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])
