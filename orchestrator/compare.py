"""Comparing two recordings message for message (the determinism of lockstep mode).

Channels whose last key chunk is ``timing`` hold wall-clock measurements and
are left out, as DESIGN.md §2 says; everything else must be identical.
"""

from __future__ import annotations

import fnmatch
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader

#: Channels that are not expected to repeat from run to run.
NONDETERMINISTIC_TOPICS: tuple[str, ...] = ("*/timing", "timing")


@dataclass(frozen=True)
class ChannelDigest:
    """Number of messages and a SHA-256 over their data and log times, in log-time order."""

    count: int
    sha256: str


def recording_digest(
    path: Path, exclude: Sequence[str] = NONDETERMINISTIC_TOPICS
) -> dict[str, ChannelDigest]:
    """Per-topic digests of a recording, leaving out topics that match ``exclude``."""
    hashes: dict[str, hashlib._Hash] = {}
    counts: dict[str, int] = {}
    with path.open("rb") as fh:
        for _schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            topic = channel.topic
            if any(fnmatch.fnmatchcase(topic, p) for p in exclude):
                continue
            h = hashes.setdefault(topic, hashlib.sha256())
            h.update(message.log_time.to_bytes(8, "little"))
            h.update(message.data)
            counts[topic] = counts.get(topic, 0) + 1
    return {t: ChannelDigest(counts[t], hashes[t].hexdigest()) for t in sorted(hashes)}


def compare_recordings(a: Path, b: Path) -> list[str]:
    """The differences between two recordings, one line each (empty when they match)."""
    da, db = recording_digest(a), recording_digest(b)
    out = []
    for topic in sorted(set(da) | set(db)):
        x, y = da.get(topic), db.get(topic)
        if x == y:
            continue
        if x is None or y is None:
            out.append(f"{topic}: only in {'B' if x is None else 'A'}")
        else:
            out.append(f"{topic}: {x.count} vs {y.count} messages, content differs")
    return out
