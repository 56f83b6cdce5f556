"""One site's end of the bus: what arrives, what it publishes, who else is up.

Samples from Zenoh go through one queue: subscriber callbacks only enqueue bytes, they
never block and never call back into Zenoh; the site's main loop takes them from there.
What a step publishes leaves control traffic first, numbered per key and counted in the
*done* report of the step it belongs to.
"""

from __future__ import annotations

import fnmatch
import functools
import queue
from collections.abc import Sequence
from typing import Any, TypeVar

import zenoh

from sides.bus import keys
from sides.bus.messages import Done, Message
from sides.runtime.participant import Outbox, Participant
from sides.runtime.process import SiteError, direct_callback

#: Keys whose traffic is control traffic: real-time priority, express (no batching).
CONTROL_KEYS: tuple[str, ...] = ("clock/*", "clock/done/*", "master/out", "slave/out", "net/to_*")

#: One item of the queue: a tag saying what it is, its key (or a role, a reason), its bytes.
Queued = tuple[str, str, bytes]
_Items = TypeVar("_Items", tuple[str, Message], tuple[str, Message, int | None])


@functools.lru_cache(maxsize=1024)
def matches(suffix: str, patterns: tuple[str, ...]) -> bool:
    """Whether ``suffix`` matches one of ``patterns`` (cached: the set of keys is small)."""
    return any(fnmatch.fnmatchcase(suffix, p) for p in patterns)


def ordered(items: list[_Items]) -> list[_Items]:
    """``items`` with control traffic first, each group in publication order."""
    control = [i for i in items if matches(i[0], CONTROL_KEYS)]
    return control + [i for i in items if not matches(i[0], CONTROL_KEYS)]


class SiteBus:
    """The queue a site's main loop reads, the publishers it writes, the roles it sees up."""

    def __init__(self, role: str, space: keys.KeySpace) -> None:
        self.role = role
        self.space = space
        self.session: zenoh.Session | None = None
        self._queue: queue.SimpleQueue[Queued] = queue.SimpleQueue()
        self._publishers: dict[str, zenoh.Publisher] = {}
        #: Per step, per key: the messages counted in that step's *done* so far.
        self.counts: dict[int, dict[str, int]] = {}
        self._up: set[str] = set()  # roles whose liveliness token is visible

    # -- what arrives ---------------------------------------------------------------------------

    def subscribe(self, cls: type[Participant]) -> list[zenoh.Subscriber[Any]]:
        """Declare what a ``cls`` site listens to: grants, events, liveliness, its delivery
        batches, the keys it listens to and the *done* reports it waits for."""
        session = self.session
        assert session is not None
        subscriptions = [
            session.declare_subscriber(self.space.key(keys.GRANT), self._enqueue("grant")),
            session.declare_subscriber(self.space.key(keys.EVENTS), self._enqueue("event")),
            session.liveliness().declare_subscriber(
                self.space.key(keys.alive("*")),
                direct_callback(self._on_liveliness),
                history=True,
            ),
        ]
        if cls.receives_batches:
            subscriptions.append(
                session.declare_subscriber(
                    self.space.key(keys.to_site(self.role)), self._enqueue("batch")
                )
            )
        for pattern in cls.listens:
            subscriptions.append(
                session.declare_subscriber(self.space.key(pattern), self._enqueue("data"))
            )
        for role in cls.waits_for:
            subscriptions.append(
                session.declare_subscriber(self.space.key(keys.done(role)), self._enqueue("done"))
            )
        return subscriptions

    def _enqueue(self, tag: str) -> zenoh.handlers.Callback:
        def callback(sample: zenoh.Sample) -> None:
            self._queue.put((tag, str(sample.key_expr), sample.payload.to_bytes()))

        return direct_callback(callback)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        tag = "up" if sample.kind == zenoh.SampleKind.PUT else "down"
        self._queue.put((tag, role, b""))

    def request_stop(self, reason: str) -> None:
        """Ask the main loop to stop the site in a safe state (thread- and signal-safe)."""
        self._queue.put(("stop", reason, b""))

    def get(self, timeout_s: float) -> Queued | None:
        """The next queued item, waiting at most ``timeout_s`` (None: nothing came)."""
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def queued(self) -> bool:
        """Whether an item is waiting in the queue now (it may be gone the next instant only
        if another thread reads the queue, which none does)."""
        return not self._queue.empty()

    def drain(self, timeout_s: float) -> list[Queued]:
        """Everything queued now, or the first item within ``timeout_s`` (none: empty)."""
        try:
            items = [
                self._queue.get(timeout=timeout_s) if timeout_s > 0 else self._queue.get_nowait()
            ]
        except queue.Empty:
            return []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items

    # -- who is up ------------------------------------------------------------------------------

    def seen(self, tag: str, role: str) -> None:
        """A liveliness token came (``up``) or went (``down``)."""
        if tag == "up":
            self._up.add(role)
        else:
            self._up.discard(role)

    def peers_ready(self, peers: Sequence[str]) -> bool:
        """Whether the orchestrator and every one of ``peers`` is visibly up.

        Peers do not forward for each other, so seeing a peer's token means a
        direct link, and every subscription the peer declared before its token
        is known here: nothing this site publishes can miss its subscriber.
        """
        return all(role in self._up for role in ("orchestrator", *peers))

    # -- what it publishes ----------------------------------------------------------------------

    def publisher(self, suffix: str) -> zenoh.Publisher:
        """The publisher of ``suffix`` (declared on first use, by its kind of traffic)."""
        pub = self._publishers.get(suffix)
        if pub is None:
            assert self.session is not None
            control = matches(suffix, CONTROL_KEYS)
            pub = self.session.declare_publisher(
                self.space.key(suffix),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME if control else zenoh.Priority.DATA,
                # Control traffic leaves at once; the rest (telemetry, timing) is batched by
                # Zenoh: the orchestrator records it behind the critical path.
                express=control,
            )
            self._publishers[suffix] = pub
        return pub

    def count(self, k: int, items: list[tuple[str, Message, int | None]]) -> None:
        """Add ``items`` to the per-key counts of the step each is counted in (default k)."""
        for suffix, _, step in items:
            step = k if step is None else step
            if step < k:
                raise SiteError(
                    f"a message on {suffix} is counted in step {step}, already reported "
                    f"(this is step {k})"
                )
            per_key = self.counts.setdefault(step, {})
            per_key[suffix] = per_key.get(suffix, 0) + 1

    def flush(self, outbox: Outbox, k: int) -> None:
        """Publish everything queued in step k, control traffic first, and count it."""
        items = ordered(outbox.take_counted())
        self.count(k, items)
        for suffix, msg, _ in items:
            self.publisher(suffix).put(msg.encode())

    def finish_step(self, outbox: Outbox, k: int, t_end_ns: int) -> None:
        """End of step k: control traffic, then *done* (counting everything), then the rest.

        The network and the orchestrator wait for *done*; telemetry, timing and
        statistics follow it (they are counted in it), off the critical path.
        """
        items = ordered(outbox.take_counted())
        self.count(k, items)
        counts = self.counts.pop(k, {})
        split = sum(1 for suffix, _, _ in items if matches(suffix, CONTROL_KEYS))
        for suffix, msg, _ in items[:split]:
            self.publisher(suffix).put(msg.encode())
        done = Done(
            t_ns=t_end_ns, seq=k, site=self.role, step=k, counts=dict(sorted(counts.items()))
        )
        self.publisher(keys.done(self.role)).put(done.encode())
        for suffix, msg, _ in items[split:]:
            self.publisher(suffix).put(msg.encode())
