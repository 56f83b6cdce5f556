"""Comparing two recordings message for message (the determinism of lockstep mode).

Channels whose last key chunk is ``timing`` hold wall-clock measurements and
are left out, as DESIGN.md §2 says; everything else must be identical.

Two recordings made with different package versions need not match (the results moved with
the MuJoCo release, docs/dependencies.md), so the ``versions`` metadata records of the two are
compared too, to tell a version change from a lost determinism.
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

#: The metadata record holding the package versions of a run (orchestrator/run.py).
VERSIONS_RECORD = "versions"

#: What a package's version shows as when one recording does not record it.
NOT_RECORDED = "not recorded"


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


def recording_versions(path: Path) -> dict[str, str] | None:
    """The package versions a recording was made with (its ``versions`` metadata record), or
    None when it has no such record (a recording not made by ``telewalk run``)."""
    found: dict[str, str] | None = None
    with path.open("rb") as fh:
        for record in make_reader(fh).iter_metadata():
            if record.name == VERSIONS_RECORD:
                found = {**(found or {}), **record.metadata}
    return found


def version_differences(a: Path, b: Path) -> dict[str, tuple[str, str]]:
    """The packages whose recorded versions differ between two recordings, by name:
    (version in A, version in B). A package, or a whole record, that only one of them has
    shows as ``NOT_RECORDED`` on the other side; when neither has a record nothing is known
    to differ and the result is empty."""
    va, vb = recording_versions(a), recording_versions(b)
    if va is None and vb is None:
        return {}
    va, vb = va or {}, vb or {}
    out = {}
    for name in sorted(set(va) | set(vb)):
        x, y = va.get(name, NOT_RECORDED), vb.get(name, NOT_RECORDED)
        if x != y:
            out[name] = (x, y)
    return out
