"""What every part of a run shares: the orchestrator's end of the bus, the sites, the recording.

The orchestrator serves the scenario on ``config``, publishes its own messages (grants,
events) and records them itself, and receives what the sites publish: their *done*
reports wake it (a Python callback queues them), everything else waits in a Zenoh-side
queue until the recorder takes it (:meth:`RunHub.ingest`), behind the critical path. A
received message is validated, then held for its step (lockstep) or recorded (realtime).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Literal

import zenoh

from orchestrator.lockstep import Recorded, StepCollector
from orchestrator.options import RunFailedError, RunOptions
from orchestrator.recorder import Recorder
from orchestrator.sites import RunSites
from sides.bus import keys
from sides.bus.messages import Decoder, Done, Event, EventBody, Message, Timing
from sides.registry import ROLES
from sides.runtime import direct_callback
from sides.units import NS_PER_S

log = logging.getLogger("orchestrator.run")  # the run's one logger, in every module

#: Suffixes the orchestrator publishes itself (it records them directly, not from the bus).
OWN_KEYS = (keys.GRANT, keys.EVENTS, keys.CONFIG)
DONE_PREFIX = "clock/done/"
#: Poll period of the orchestrator's loop while it waits (bounds its reaction to a signal).
POLL_S = 0.05
#: Messages the bus may hold for the recorder before Zenoh's receiving thread waits: far
#: more than ``RECORD_LAG_STEPS`` steps of traffic.
RECEIVE_QUEUE_CAPACITY = 1 << 16


class RunHub:
    """The state of one run that the lockstep or realtime loop and the lifecycle share."""

    def __init__(self, opts: RunOptions, run_id: str) -> None:
        self.opts = opts
        #: The scenario as the events fired so far made it.
        self.scenario = opts.scenario
        self.run_id = run_id
        self.space = keys.KeySpace(run_id)
        self.decoder = Decoder()
        self.queue: queue.SimpleQueue[tuple[str, str, bytes]] = queue.SimpleQueue()
        self.sites = RunSites(opts, run_id)
        self.collector = StepCollector(ROLES)
        self.recorder: Recorder | None = None
        self.session: zenoh.Session | None = None
        #: The simulated time the run reached.
        self.sim_ns = 0
        #: When simulated time started on the wall clock (``time.perf_counter``).
        self.wall_start = time.perf_counter()
        #: Realtime: the simulated time each site reported reaching (its done reports).
        self.site_sim_ns: dict[str, int] = {}
        self.rejected_by_sites: Counter[str] = Counter()
        self._interrupted: str | None = None
        self._event_seq = 0
        self._publishers: dict[str, zenoh.Publisher] = {}
        #: Every key, for recording.
        self._data: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]] | None = None

    # -- the bus ----------------------------------------------------------------------------------

    @contextmanager
    def subscribed(self) -> Iterator[None]:
        """Serve the scenario, subscribe to the run's keys and declare the orchestrator's
        token for as long as the block runs; undeclare all of it after."""
        session = self.session
        assert session is not None
        stop_serving = threading.Event()
        queryable = session.declare_queryable(self.space.key(keys.CONFIG))
        server = threading.Thread(
            target=self._serve_config, args=(queryable, stop_serving), daemon=True
        )
        server.start()
        # Two subscriptions: the done reports wake the orchestrator (a Python callback
        # hands them over); everything else waits in a Zenoh-side queue until the
        # recorder takes it, so receiving it costs no Python work in Zenoh's threads.
        self._data = sub = session.declare_subscriber(
            self.space.everything,
            zenoh.handlers.FifoChannel(RECEIVE_QUEUE_CAPACITY),
            allowed_origin=zenoh.Locality.REMOTE,
        )
        done_sub = session.declare_subscriber(
            self.space.key(keys.done("*")),
            direct_callback(self._on_sample),
            allowed_origin=zenoh.Locality.REMOTE,
        )
        live = session.liveliness().declare_subscriber(
            self.space.key(keys.alive("*")), direct_callback(self._on_liveliness), history=True
        )
        builds = session.liveliness().declare_subscriber(
            self.space.key(keys.building("*")), direct_callback(self._on_building), history=True
        )
        # The token last: a peer that sees it already knows the subscriptions above.
        token = session.liveliness().declare_token(self.space.key(keys.alive("orchestrator")))
        try:
            yield
        finally:
            for pub in self._publishers.values():
                pub.undeclare()
            sub.undeclare()
            done_sub.undeclare()
            live.undeclare()
            builds.undeclare()
            token.undeclare()
            stop_serving.set()
            server.join(timeout=1.0)
            queryable.undeclare()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.queue.put(("sample", str(sample.key_expr), sample.payload.to_bytes()))

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        tag = "up" if sample.kind == zenoh.SampleKind.PUT else "down"
        self.queue.put((tag, str(sample.key_expr), b""))

    def _on_building(self, sample: zenoh.Sample) -> None:
        tag = "building" if sample.kind == zenoh.SampleKind.PUT else "built"
        self.queue.put((tag, str(sample.key_expr), b""))

    def interrupt(self, reason: str) -> None:
        """Fail the run at the next poll with ``reason`` (thread- and signal-safe)."""
        self._interrupted = reason
        self.queue.put(("interrupt", "", b""))

    def _serve_config(self, queryable: zenoh.Queryable, stop: threading.Event) -> None:
        doc = json.dumps(
            {
                "run_id": self.run_id,
                "scenario": self.scenario.to_data(),
                "scenario_text": self.opts.scenario_text,
            }
        )
        while not stop.is_set():
            query = queryable.try_recv()
            if query is None:
                time.sleep(0.01)
                continue
            query.reply(self.space.key(keys.CONFIG), doc)

    # -- what the orchestrator publishes ----------------------------------------------------------

    def publish(self, suffix: str, msg: Message) -> None:
        """Publish one of the orchestrator's own messages (grants, events) as control traffic."""
        pub = self._publishers.get(suffix)
        if pub is None:
            assert self.session is not None
            pub = self.session.declare_publisher(
                self.space.key(suffix),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
                allowed_destination=zenoh.Locality.REMOTE,  # it records its own messages itself
            )
            self._publishers[suffix] = pub
        pub.put(msg.encode())

    @staticmethod
    def record_own(suffix: str, msg: Message) -> Recorded:
        """One of the orchestrator's own messages, as the recording holds it."""
        return (suffix, msg, msg.encode())

    def event(self, t_ns: int, body: EventBody) -> Event:
        """The next event message (numbered in the order the run fires them)."""
        ev = Event(t_ns=t_ns, seq=self._event_seq, event=body)
        self._event_seq += 1
        return ev

    def announce(self, t_ns: int, body: EventBody) -> None:
        """Publish an event at ``t_ns`` and record it at once."""
        ev = self.event(t_ns, body)
        self.publish(keys.EVENTS, ev)
        assert self.recorder is not None
        self.recorder.write(*self.record_own(keys.EVENTS, ev))

    def finish(self, kind: Literal["end", "abort"], reason: str) -> None:
        """Tell every site that the run ended (``end``) or must stop safely (``abort``)."""
        if self.session is None:
            return
        self.announce(self.sim_ns, EventBody(kind=kind, reason=reason))

    # -- what the sites publish -------------------------------------------------------------------

    def poll(self, timeout_s: float = POLL_S) -> Message | None:
        """Handle one item from the bus queue; returns a valid site message if it was one."""
        try:
            tag, key, payload = self.queue.get(timeout=timeout_s)
        except queue.Empty:
            self.sites.check_processes()
            return None
        if tag == "interrupt":
            raise RunFailedError(self._interrupted or "interrupted")
        if tag in ("building", "built"):
            self.sites.on_building(tag, key.rsplit("/", 1)[-1])
            return None
        if tag in ("up", "down"):
            self.sites.on_liveliness(tag, key.rsplit("/", 1)[-1])
            return None
        suffix = self.space.suffix(key)
        if suffix is None:
            return None
        return self.accept(suffix, payload)  # a done report

    def accept(self, suffix: str, payload: bytes) -> Message | None:
        """Decode and validate one message; hold it for its step (lockstep) or record it."""
        msg = self.decoder.decode(suffix, payload)
        if msg is None:
            return None
        if self.scenario.mode == "lockstep":
            self.collector.add(suffix, msg, payload)
        elif self.recorder is not None:
            self.recorder.write(suffix, msg, payload)
            if isinstance(msg, Done) and suffix == keys.done(msg.site):
                self.site_sim_ns[msg.site] = max(self.site_sim_ns.get(msg.site, 0), msg.t_ns)
            elif isinstance(msg, Timing):
                self._check_lateness(msg)
        if isinstance(msg, Timing):
            for k, v in msg.rejected.items():
                self.rejected_by_sites[f"{suffix.split('/')[0]}:{k}"] = v
        return msg

    def _check_lateness(self, timing: Timing) -> None:
        """Realtime with ``realtime.hard``: a site further behind the wall clock than
        ``realtime.max_late_ms`` fails the run, named."""
        bound = self.scenario.realtime
        late = timing.values.get("late_ms_max", 0.0)
        if bound.hard and late > bound.max_late_ms:
            raise RunFailedError(
                f"the {timing.site} site fell {late:.1f} ms behind the wall clock at "
                f"t = {timing.t_ns / NS_PER_S:.3f} s (hard real time: realtime.max_late_ms = "
                f"{bound.max_late_ms:g}); {timing.values.get('deadlines_missed', 0):.0f} "
                "deadlines missed in that step"
            )

    def ingest(self) -> None:
        """Decode and hold (lockstep) or record (realtime) what arrived since the last call.

        Only the done reports decide when to grant, so everything else is taken from
        Zenoh's queue here, when the recorder is about to need it, behind the critical
        path. (Done reports come through :meth:`poll`; their copies here are skipped.)
        """
        if self._data is None:
            return
        while (sample := self._data.try_recv()) is not None:
            suffix = self.space.suffix(str(sample.key_expr))
            if suffix is None or suffix in OWN_KEYS or suffix.startswith(DONE_PREFIX):
                continue
            self.accept(suffix, sample.payload.to_bytes())

    def take_queued_reports(self) -> None:
        """Accept the done reports waiting in the queue, without reacting to the failure again."""
        while True:
            try:
                tag, key, payload = self.queue.get_nowait()
            except queue.Empty:
                return
            suffix = self.space.suffix(key) if tag == "sample" else None
            if suffix is not None:
                self.accept(suffix, payload)

    def rejected(self) -> dict[str, int]:
        """Every message refused in the run, by key: here, by the collector, at the sites."""
        total = Counter(self.decoder.rejected)
        total.update(self.collector.refused)
        total.update({f"at {k}": v for k, v in self.rejected_by_sites.items()})
        return dict(sorted(total.items()))
