"""Key expressions of DESIGN.md §2: everything lives under ``telewalk/<run_id>/``.

A *suffix* is the part after the run prefix (``master/out``,
``clock/done/slave``); it is what the recorder uses as the MCAP topic, so two
runs of one scenario record the same topics whatever their run ids.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "telewalk"
_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")

CONFIG = "config"
GRANT = "clock/grant"
EVENTS = "events"
MASTER_OUT = "master/out"
SLAVE_OUT = "slave/out"
NETWORK_STATS = "network/stats"


def done(site: str) -> str:
    """Suffix of the lockstep *done* report of ``site``."""
    return f"clock/done/{site}"


def to_site(site: str) -> str:
    """Suffix of the network's delivery batches for ``site`` (``net/to_<site>``)."""
    return f"net/to_{site}"


def camera(side: str) -> str:
    """Suffix of a head camera's JPEG frames, ``side`` is ``left`` or ``right``."""
    return f"slave/camera/{side}"


def telemetry(site: str) -> str:
    """Suffix of a site's sim-time telemetry."""
    return f"{site}/telemetry"


def timing(site: str) -> str:
    """Suffix of a site's wall-clock measurements (left out of determinism checks)."""
    return f"{site}/timing"


def alive(site: str) -> str:
    """Suffix of a site's liveliness token."""
    return f"alive/{site}"


def building(site: str) -> str:
    """Liveliness token of a site that is building its generated code (before ``alive``)."""
    return f"building/{site}"


def check_run_id(run_id: str) -> str:
    """Return ``run_id`` if it is a valid single key chunk, else raise ValueError."""
    if not _RUN_ID.match(run_id):
        raise ValueError(
            f"run id {run_id!r} is not valid: use 1-64 characters of letters, digits, '.', '_', '-'"
        )
    return run_id


@dataclass(frozen=True)
class KeySpace:
    """The key expressions of one run."""

    run_id: str

    def __post_init__(self) -> None:
        check_run_id(self.run_id)

    @property
    def prefix(self) -> str:
        """``telewalk/<run_id>``."""
        return f"{ROOT}/{self.run_id}"

    def key(self, suffix: str) -> str:
        """The full key expression of ``suffix``."""
        return f"{self.prefix}/{suffix}"

    @property
    def everything(self) -> str:
        """The key expression that matches every key of the run."""
        return f"{self.prefix}/**"

    def suffix(self, key: str) -> str | None:
        """The suffix of a full key of this run, or None if it is not one."""
        head = self.prefix + "/"
        return key[len(head) :] if key.startswith(head) else None
