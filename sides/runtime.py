"""The participant lifecycle every site shares (DESIGN.md §2).

A site process is a :class:`Runtime` around one :class:`Participant`:

1. join the bus, fetch the scenario from the orchestrator's ``config``
   queryable (the same path whether the orchestrator launched the site or the
   site was started by hand on another machine), declare ``alive/<site>``;
2. **lockstep**: on grant k, wait for what step k needs (the network's
   delivery batch k, or for the network the other sites' step-k output, known
   complete from the counts in their *done* reports), let the participant
   advance from t to t + h, publish what it produced, then report *done* with
   the count of messages published per key;
   **realtime**: pace the same steps to the wall clock from the start epoch
   the orchestrator announces;
3. stop cleanly on the ``end`` event, and in a safe state on ``abort``, on
   SIGINT/SIGTERM or when the orchestrator's liveliness token disappears.

Samples from Zenoh go through one queue: subscriber callbacks only enqueue
bytes, they never block and never call back into Zenoh.
"""

from __future__ import annotations

import fnmatch
import functools
import gc
import json
import logging
import os
import queue
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, ClassVar, TypeAlias, TypeVar, cast

import zenoh

from sides.bus import keys
from sides.bus.messages import (
    Batch,
    Decoder,
    Done,
    Event,
    EventBody,
    Grant,
    Message,
    Telemetry,
    Timing,
)
from sides.bus.session import BusConfig, BusError, open_session
from sides.logs import set_sim_time
from sides.realtime import RealtimeClock, apply_plan
from sides.units import NS_PER_S

log = logging.getLogger(__name__)

#: Keys whose traffic is control traffic: real-time priority, express (no batching).
CONTROL_KEYS: tuple[str, ...] = ("clock/*", "clock/done/*", "master/out", "slave/out", "net/to_*")
#: How long a site waits for the orchestrator's scenario before it gives up.
DEFAULT_CONFIG_TIMEOUT_S = 60.0
#: Poll period of the main loop while it waits (bounds the reaction to a signal).
POLL_S = 0.05
#: Phase-event reason that starts a realtime run; ``set.wall_epoch_ns`` carries the epoch.
START_PHASE = "start"
#: Exit code of a site whose command line or bus configuration is wrong (DESIGN.md §4).
EXIT_BAD_INPUT = 2
#: The GIL switch interval of site processes: a Zenoh callback that arrives while the
#: main thread computes waits at most this long for the interpreter (Python's default, 5 ms,
#: would add up to 5 ms to a lockstep step).
GIL_SWITCH_INTERVAL_S = 0.0005
#: What ``signal.signal`` installs and returns: a handler, SIG_DFL/SIG_IGN, or None.
SignalHandler: TypeAlias = Callable[[int, FrameType | None], Any] | int | None


#: Thread-pool sizes of the native libraries (OpenBLAS, OpenMP, MKL) in a site process.
#: A site's matrices are small (36 × 36 at most): a pool of threads per process only makes
#: three processes on two cores pre-empt each other inside every product (measured: the
#: robot's stack solve 30× slower in a run than alone).
NATIVE_THREAD_VARIABLES: tuple[str, ...] = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


def limit_native_threads() -> None:
    """One native thread per site process, unless the environment already says otherwise.

    Must run before numpy (or anything linking a BLAS) is imported: the pools are sized
    when the library loads.
    """
    if "numpy" in sys.modules:
        log.warning("numpy is already imported: its BLAS thread pool keeps its size")
    for name in NATIVE_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def direct_callback(fn: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback:
    """A Zenoh callback run in Zenoh's own thread (it only enqueues, so it never blocks).

    zenoh-python's default (``indirect=True``) runs callbacks in a Python thread of its
    own: one more thread hand-off per message, on every hop of a lockstep step.
    """
    return zenoh.handlers.Callback(fn, indirect=False)


class SiteError(RuntimeError):
    """A site could not start or continue (the message says why)."""


@dataclass(frozen=True, slots=True)
class Inbound:
    """A message handed to a participant: where it came from, when it takes effect, what it is."""

    key: str
    due_ns: int
    message: Message
    payload: bytes


_Queued = TypeVar("_Queued", tuple[str, Message], tuple[str, Message, int | None])
_M = TypeVar("_M", bound=Message)


class Outbox:
    """Messages a participant publishes during a step; numbers them per key.

    Each message is counted in the *done* report of one step: by default the step that
    publishes it, or a later one named by ``count_in_step`` (the network publishes a
    delivery batch several steps ahead with lookahead, yet counts it in the step plain
    lockstep would publish it in, so that both modes report and record the same).
    """

    def __init__(self) -> None:
        self._seq: dict[str, int] = defaultdict(int)
        self._pending: list[tuple[str, Message, int | None]] = []

    def publish(
        self, suffix: str, cls: type[_M], count_in_step: int | None = None, **fields: Any
    ) -> _M:
        """Build a ``cls`` message with the next sequence number of ``suffix`` and queue it."""
        msg = cls(seq=self._seq[suffix], **fields)
        self._seq[suffix] += 1
        self._pending.append((suffix, msg, count_in_step))
        return msg

    def take(self) -> list[tuple[str, Message]]:
        """The queued messages, in publication order; empties the queue."""
        return [(suffix, msg) for suffix, msg, _ in self.take_counted()]

    def take_counted(self) -> list[tuple[str, Message, int | None]]:
        """The queued messages with the step each is counted in (None: the current one), in
        publication order; empties the queue."""
        out, self._pending = self._pending, []
        return out


@dataclass
class SiteContext:
    """What a participant may use of its process: scenario, outbox, logger, timing values."""

    role: str
    scenario: Any
    outbox: Outbox
    log: logging.Logger
    #: Wall-clock measurements of the current step, published on ``<site>/timing``.
    timing: dict[str, float] = field(default_factory=dict)
    #: Per-tick wall-clock costs of the current step (ms, in tick order), published with
    #: ``timing`` as ``Timing.samples``: what p50 and p99 over single ticks are computed from.
    samples: dict[str, list[float]] = field(default_factory=dict)

    def sample(self, name: str, value_ms: float) -> None:
        """Add one tick's cost (ms) to the series ``name`` of the current step's timing."""
        self.samples.setdefault(name, []).append(value_ms)

    def publish(
        self, suffix: str, cls: type[_M], count_in_step: int | None = None, **fields: Any
    ) -> _M:
        """Publish a message at the end of the current step (see :meth:`Outbox.publish`)."""
        return self.outbox.publish(suffix, cls, count_in_step, **fields)

    def telemetry(self, t_ns: int, values: dict[str, float | list[float]]) -> None:
        """Publish named internal signals sampled at ``t_ns`` on ``<site>/telemetry``."""
        self.outbox.publish(
            keys.telemetry(self.role), Telemetry, t_ns=t_ns, site=self.role, values=values
        )


class Participant(ABC):
    """One site's simulation, stepped by the :class:`Runtime`.

    Subclasses set the class variables that say what a step waits for, and
    implement :meth:`step`.
    """

    #: The role this participant plays (``master``, ``slave``, ``network``).
    role: ClassVar[str]
    #: Key suffix patterns delivered to :meth:`step` as they are published (the network's input).
    listens: ClassVar[tuple[str, ...]] = ()
    #: Roles whose step-k output (their *done* and every counted message) gates step k.
    waits_for: ClassVar[tuple[str, ...]] = ()
    #: Whether step k waits for the network's delivery batch k.
    receives_batches: ClassVar[bool] = True
    #: Roles this participant exchanges messages with directly (besides the orchestrator).
    peers: ClassVar[tuple[str, ...]] = ("network",)
    #: The step of realtime mode; None means the scenario's communication step.
    realtime_step_ns: ClassVar[int | None] = None

    def __init__(self, ctx: SiteContext) -> None:
        self.ctx = ctx

    def on_grant(self, step: int, t_ns: int, h_ns: int) -> None:  # noqa: B027 - optional hook
        """Called when grant ``step`` arrives, before waiting for its inputs."""

    @abstractmethod
    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        """Advance the simulation from ``t_ns`` to ``t_ns + h_ns``.

        ``inbox`` holds the messages that take effect in this step, in order
        of ``due_ns``; each must be applied at its due time. What the step
        samples is published through ``self.ctx``.
        """

    def on_set(self, changes: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Run-time parameters changed; ``self.ctx.scenario`` already holds the new values."""

    def safe_stop(self, reason: str) -> None:  # noqa: B027 - optional hook
        """Bring the simulated hardware into a safe state (the run is aborted)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """The run ended normally."""


class Ticker:
    """The internal ticks of a participant's steps, with the messages that take effect at each.

    A participant with an internal step dt (e.g. 1 ms physics in a 20 ms communication
    step) calls it every step: it yields ``(tick_ns, messages)`` for tick = t, t + dt, …
    < t + h, and a message takes effect at the first tick at or after its due time
    (``inbox`` is in order of due time), so each is applied at its due time rounded up
    to the tick. A message due after the step's last tick (in (t + h − dt, t + h)) takes
    effect at the first tick of the next step, t + h: it is carried over, never dropped.
    """

    def __init__(self, dt_ns: int) -> None:
        if dt_ns <= 0:
            raise ValueError(f"dt_ns must be > 0, got {dt_ns}")
        self.dt_ns = dt_ns
        self._carried: list[Inbound] = []

    def __call__(
        self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]
    ) -> Iterator[tuple[int, list[Message]]]:
        pending = [*self._carried, *inbox]
        self._carried = []
        i = 0
        for tick in range(t_ns, t_ns + h_ns, self.dt_ns):
            due = []
            while i < len(pending) and pending[i].due_ns <= tick:
                due.append(pending[i].message)
                i += 1
            yield tick, due
        self._carried = list(pending[i:])


class BlockingWaits:
    """The blocking waits of a lockstep process: when it could compute but lacked an input.

    A wait starts when the next step cannot run at once (its grant, its delivery batch or
    the other sites' *done* reports have not arrived) and ends when the step runs. Per step
    :meth:`take` gives ``waits`` (0 or 1), ``wait_ms`` (the wall time blocked) and which
    input it waited for first (``waits_grant``, ``waits_batch``, ``waits_done``); with
    lookahead most steps find their inputs already there and report no wait.
    """

    KINDS: ClassVar[tuple[str, ...]] = ("grant", "batch", "done")

    def __init__(self) -> None:
        self._ready_at = time.perf_counter()
        self._kind: str | None = None

    def ready(self) -> None:
        """The process finished a step and is ready for the next one."""
        self._ready_at = time.perf_counter()
        self._kind = None

    @property
    def waiting(self) -> bool:
        """Whether the process has waited since its last step."""
        return self._kind is not None

    def blocked(self, kind: str) -> None:
        """The next step cannot run yet for want of ``kind`` (the first reason counts)."""
        if self._kind is None:
            self._kind = kind

    def take(self) -> dict[str, float]:
        """The wait before the step about to run, as timing values (see the class)."""
        waited = self._kind is not None
        out = {
            "waits": float(waited),
            "wait_ms": (time.perf_counter() - self._ready_at) * 1e3 if waited else 0.0,
        }
        out |= {f"waits_{kind}": float(self._kind == kind) for kind in self.KINDS}
        return out


def fetch_scenario(
    session: zenoh.Session, space: keys.KeySpace, timeout_s: float
) -> dict[str, Any]:
    """Ask the orchestrator's ``config`` queryable for the run's configuration.

    Returns the decoded JSON document (``{"scenario": {...}, "run_id": ...}``).
    Retries until ``timeout_s`` has passed, then raises :class:`SiteError`.
    """
    deadline = time.monotonic() + timeout_s
    key = space.key(keys.CONFIG)
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                doc = json.loads(reply.ok.payload.to_bytes())
            except ValueError as exc:
                raise SiteError(f"the orchestrator's config on {key} is not JSON: {exc}") from exc
            if not isinstance(doc, dict) or "scenario" not in doc:
                raise SiteError(f"the orchestrator's config on {key} has no scenario")
            return doc
        time.sleep(POLL_S)
    raise SiteError(
        f"no orchestrator answered on {key} within {timeout_s:.0f} s "
        "(is `telewalk run` started with the same --run-id and reachable endpoints?)"
    )


@functools.lru_cache(maxsize=1024)
def _matches(suffix: str, patterns: tuple[str, ...]) -> bool:
    """Whether ``suffix`` matches one of ``patterns`` (cached: the set of keys is small)."""
    return any(fnmatch.fnmatchcase(suffix, p) for p in patterns)


class Runtime:
    """Runs one participant through a whole run; see the module docstring."""

    def __init__(
        self,
        role: str,
        bus: BusConfig,
        run_id: str,
        *,
        config_timeout_s: float = DEFAULT_CONFIG_TIMEOUT_S,
    ) -> None:
        self.role = role
        self.bus = bus
        self.space = keys.KeySpace(run_id)
        self.config_timeout_s = config_timeout_s
        self.decoder = Decoder()
        self._queue: queue.SimpleQueue[tuple[str, str, bytes]] = queue.SimpleQueue()
        self._stop_reason: str | None = None
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._published_seq: dict[str, int] = defaultdict(int)
        #: Per step, per key: the messages counted in that step's *done* so far.
        self._counts: dict[int, dict[str, int]] = {}
        self._session: zenoh.Session | None = None
        self.participant: Participant | None = None
        self._up: set[str] = set()  # roles whose liveliness token is visible

    # -- plumbing -------------------------------------------------------------------------------

    def _enqueue(self, tag: str) -> zenoh.handlers.Callback:
        def callback(sample: zenoh.Sample) -> None:
            self._queue.put((tag, str(sample.key_expr), sample.payload.to_bytes()))

        return direct_callback(callback)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        role = str(sample.key_expr).rsplit("/", 1)[-1]
        tag = "up" if sample.kind == zenoh.SampleKind.PUT else "down"
        self._queue.put((tag, role, b""))

    def _presence(self, p: Participant, tag: str, role: str, *, run_over: bool) -> int | None:
        """A liveliness token came or went; returns an exit code when the site must stop."""
        if tag == "up":
            self._up.add(role)
            return None
        self._up.discard(role)
        if role != "orchestrator":
            return None  # the orchestrator reports a lost site and aborts the run
        if run_over:  # the run was over: the orchestrator's end event raced its token
            p.close()
            return 0
        return self._abort(p, "the orchestrator disappeared")

    def _peers_ready(self, p: Participant) -> bool:
        """Whether every peer this site exchanges with directly is visibly up.

        Peers do not forward for each other, so seeing a peer's token means a
        direct link, and every subscription the peer declared before its token
        is known here: nothing this site publishes can miss its subscriber.
        """
        return all(role in self._up for role in ("orchestrator", *p.peers))

    def _publisher(self, suffix: str) -> zenoh.Publisher:
        pub = self._publishers.get(suffix)
        if pub is None:
            assert self._session is not None
            control = _matches(suffix, CONTROL_KEYS)
            pub = self._session.declare_publisher(
                self.space.key(suffix),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME if control else zenoh.Priority.DATA,
                # Control traffic leaves at once; the rest (telemetry, timing) is batched by
                # Zenoh: the orchestrator records it behind the critical path.
                express=control,
            )
            self._publishers[suffix] = pub
        return pub

    def _count(self, k: int, items: list[tuple[str, Message, int | None]]) -> None:
        """Add ``items`` to the per-key counts of the step each is counted in (default k)."""
        for suffix, _, step in items:
            step = k if step is None else step
            if step < k:
                raise SiteError(
                    f"a message on {suffix} is counted in step {step}, already reported "
                    f"(this is step {k})"
                )
            per_key = self._counts.setdefault(step, {})
            per_key[suffix] = per_key.get(suffix, 0) + 1

    def _flush(self, outbox: Outbox, k: int) -> None:
        """Publish everything queued in step k, control traffic first, and count it."""
        items = self._ordered(outbox.take_counted())
        self._count(k, items)
        for suffix, msg, _ in items:
            self._publisher(suffix).put(msg.encode())

    @staticmethod
    def _ordered(items: list[_Queued]) -> list[_Queued]:
        """``items`` with control traffic first, each group in publication order."""
        control = [i for i in items if _matches(i[0], CONTROL_KEYS)]
        return control + [i for i in items if not _matches(i[0], CONTROL_KEYS)]

    def _finish_step(self, p: Participant, k: int, t_end_ns: int) -> None:
        """End of step k: control traffic, then *done* (counting everything), then the rest.

        The network and the orchestrator wait for *done*; telemetry, timing and
        statistics follow it (they are counted in it), off the critical path.
        """
        items = self._ordered(p.ctx.outbox.take_counted())
        self._count(k, items)
        counts = self._counts.pop(k, {})
        split = sum(1 for suffix, _, _ in items if _matches(suffix, CONTROL_KEYS))
        for suffix, msg, _ in items[:split]:
            self._publisher(suffix).put(msg.encode())
        done = Done(
            t_ns=t_end_ns, seq=k, site=self.role, step=k, counts=dict(sorted(counts.items()))
        )
        self._publisher(keys.done(self.role)).put(done.encode())
        for suffix, msg, _ in items[split:]:
            self._publisher(suffix).put(msg.encode())

    @staticmethod
    def _set_sim_time(t_ns: int) -> None:
        set_sim_time(t_ns)

    def request_stop(self, reason: str) -> None:
        """Ask the main loop to stop the site in a safe state (thread- and signal-safe)."""
        self._queue.put(("stop", reason, b""))

    # -- lifecycle ------------------------------------------------------------------------------

    def run(self) -> int:
        """Run the site until the run ends; returns the process exit code (0 ok, 1 failed)."""
        try:
            self._session = session = open_session(self.bus)
        except BusError as exc:
            log.error("%s", exc)
            return EXIT_BAD_INPUT
        try:
            # From the bus on, the site is building: it imports its modules (MuJoCo, CasADi:
            # seconds on a loaded machine), fetches the scenario and builds its generated code
            # (FMUs, solvers: a minute on a cold cache). The token tells the orchestrator to
            # wait for it, with no timeout, for as long as the token (the process) lives.
            building = session.liveliness().declare_token(self.space.key(keys.building(self.role)))
            began = time.perf_counter()
            try:
                from sides.registry import site_class, validation_context, variant_for
                from sides.scenario import Scenario  # the schema every process shares

                doc = fetch_scenario(session, self.space, self.config_timeout_s)
                scenario = Scenario.model_validate_json(
                    json.dumps(doc["scenario"]), context=validation_context()
                )
                cls = site_class(self.role, variant_for(self.role, scenario))
                ctx = SiteContext(
                    role=self.role,
                    scenario=scenario,
                    outbox=Outbox(),
                    log=logging.getLogger(cls.__module__),
                )
                log.info("%s site: building %s (its generated code)", self.role, cls.__name__)
                self.participant = cls(ctx)
            finally:
                building.undeclare()
            log.info("%s site built in %.1f s", self.role, time.perf_counter() - began)
            # Everything made so far (models, solvers, the scenario) lives for the whole run:
            # moved out of the collector's generations, a collection no longer walks it, and
            # the pauses it makes inside a control tick stay short.
            gc.collect()
            gc.freeze()
            log.info("%s site %s ready for run %s", self.role, cls.__name__, self.space.run_id)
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
                    session.declare_subscriber(
                        self.space.key(keys.done(role)), self._enqueue("done")
                    )
                )
            token = session.liveliness().declare_token(self.space.key(keys.alive(self.role)))
            previous = self._install_signal_handlers()
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
            try:
                if scenario.mode == "lockstep":
                    return self._lockstep(self.participant)
                return self._realtime(self.participant)
            except Exception as exc:  # a bug in a participant: stop safely, say why, exit 1
                log.exception("the %s site failed", self.role)
                return self._abort(self.participant, f"internal error: {exc!r}")
            finally:
                self._restore_signal_handlers(previous)
                token.undeclare()
                for sub in subscriptions:
                    sub.undeclare()
        except SiteError as exc:
            log.error("%s", exc)
            return 1
        finally:
            session.close()

    def _install_signal_handlers(self) -> dict[int, SignalHandler]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, SignalHandler] = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(
                sig, lambda s, _f: self.request_stop(f"signal {signal.Signals(s).name}")
            )
        return previous

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, SignalHandler]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    # -- lockstep -------------------------------------------------------------------------------

    def _lockstep(self, p: Participant) -> int:
        """The site's half of the lockstep protocol of DESIGN.md §2."""
        grants: dict[int, Grant] = {}
        batches: dict[int, Batch] = {}
        dones: dict[tuple[str, int], Done] = {}
        gathered: dict[str, dict[int, Inbound]] = defaultdict(dict)
        consumed: dict[str, int] = defaultdict(int)
        k = 0
        granted = -1
        waits = BlockingWaits()
        cpu_mark = time.thread_time()
        while True:
            try:
                tag, key, payload = self._queue.get(timeout=POLL_S)
            except queue.Empty:
                continue
            if tag == "stop":
                return self._abort(p, key)
            if tag in ("up", "down"):
                code = self._presence(p, tag, key, run_over=k >= p.ctx.scenario.n_steps)
                if code is not None:
                    return code
                tag = "tick"
            suffix = self.space.suffix(key) or key
            msg = self.decoder.decode(suffix, payload) if tag != "tick" else None
            if tag != "tick" and msg is None:
                continue
            if tag == "grant" and isinstance(msg, Grant):
                grants.setdefault(msg.step, msg)
            elif tag == "batch" and isinstance(msg, Batch):
                batches.setdefault(msg.step, msg)
            elif tag == "done" and isinstance(msg, Done):
                dones.setdefault((msg.site, msg.step), msg)
            elif tag == "data":
                data = cast(Message, msg)  # not None: a non-tick without a message was skipped
                gathered[suffix].setdefault(data.seq, Inbound(suffix, data.t_ns, data, payload))
            elif tag == "event" and isinstance(msg, Event):
                if msg.event.kind == "end":
                    p.close()
                    log.info("run ended")
                    return 0
                if msg.event.kind == "abort":
                    return self._abort(p, msg.event.reason or "aborted by the orchestrator")
            # Run every step whose inputs are complete.
            while True:
                grant = grants.get(k)
                if grant is None or not self._peers_ready(p):
                    waits.blocked("grant")
                    break
                if granted < k:
                    granted = k
                    self._set_sim_time(grant.t_ns)
                    p.on_grant(k, grant.t_ns, grant.h_ns)
                    self._flush(p.ctx.outbox, k)
                if waits.waiting:  # resume only when a whole window of steps can run
                    missing = self._window_missing(p, k, grants, batches, dones)
                    if missing is not None:
                        waits.blocked(missing)
                        break
                inbox = self._inputs(p, k, batches, dones, gathered, consumed)
                if inbox is None:
                    waits.blocked("batch" if p.receives_batches and k not in batches else "done")
                    break
                p.ctx.timing.update(waits.take())
                self._apply_events(p, grant.events)
                began = time.perf_counter()
                p.step(grant.t_ns, grant.h_ns, inbox)
                stepped = time.perf_counter() - began
                self._set_sim_time(grant.t_ns + grant.h_ns)
                cpu_now = time.thread_time()
                p.ctx.timing["cpu_ms"] = (cpu_now - cpu_mark) * 1e3  # main thread, whole step
                cpu_mark = cpu_now
                self._queue_timing(p, grant.t_ns + grant.h_ns, stepped)
                self._finish_step(p, k, grant.t_ns + grant.h_ns)
                waits.ready()
                grants.pop(k, None)
                batches.pop(k, None)
                k += 1

    def _window_missing(
        self,
        p: Participant,
        k: int,
        grants: dict[int, Grant],
        batches: dict[int, Batch],
        dones: dict[tuple[str, int], Done],
    ) -> str | None:
        """What a process that waited lacks for running the rest of step k's window in one
        go: the first missing ``grant``, ``batch`` or ``done``, or None.

        With lookahead L the steps fall into windows [cL, (c+1)L). A process that had to
        wait resumes only when it can run to the end of its window: every process then
        waits about once per L steps instead of once per step, which is what matters when
        the sites are a continent apart. The windows are the same for every process, which
        is what makes this deadlock-free: a site in window c needs the network to have
        processed window c − 1 (its batches are those of window c), and the network in
        window c needs the sites to have finished window c; so the process furthest
        behind can always run. (Windows that start where each process happened to wait
        can deadlock: the network waiting for steps the sites wait to be allowed to run.)
        The steps themselves, and so the recording, are the same whatever the windows.
        """
        scenario = p.ctx.scenario
        window = scenario.lookahead_steps
        last = min((k // window + 1) * window, scenario.n_steps)
        for j in range(k, last):
            if j not in grants:
                return "grant"
            if p.receives_batches and j not in batches:
                return "batch"
            if any((role, j) not in dones for role in p.waits_for):
                return "done"
        return None

    def _inputs(
        self,
        p: Participant,
        k: int,
        batches: dict[int, Batch],
        dones: dict[tuple[str, int], Done],
        gathered: dict[str, dict[int, Inbound]],
        consumed: dict[str, int],
    ) -> list[Inbound] | None:
        """The inbox of step k, or None while something step k needs has not arrived."""
        inbox: list[Inbound] = []
        if p.receives_batches:
            batch = batches.get(k)
            if batch is None:
                return None
            for item in batch.items:
                raw = item.payload.encode()
                msg = self.decoder.decode(item.key, raw)
                if msg is not None:
                    inbox.append(Inbound(item.key, item.due_ns, msg, raw))
        if p.waits_for:
            needed: list[tuple[str, int, int]] = []
            for role in p.waits_for:
                done = dones.get((role, k))
                if done is None:
                    return None
                for suffix, n in done.counts.items():
                    if _matches(suffix, p.listens):
                        first = consumed[suffix]
                        if any(s not in gathered[suffix] for s in range(first, first + n)):
                            return None
                        needed.append((suffix, first, n))
            for role in p.waits_for:
                dones.pop((role, k), None)
            for suffix, first, n in needed:
                store = gathered[suffix]
                inbox.extend(store.pop(s) for s in range(first, first + n))
                consumed[suffix] = first + n
            inbox.sort(key=lambda m: (m.due_ns, m.key, m.message.seq))
        else:
            inbox.sort(key=lambda m: m.due_ns)
        return inbox

    def _apply_events(self, p: Participant, events: Sequence[EventBody]) -> None:
        for ev in events:
            if ev.kind != "set" or not ev.set:
                continue
            try:
                p.ctx.scenario = p.ctx.scenario.apply_set(ev.set)
            except Exception as exc:  # noqa: BLE001 - a bad event must not stop the site
                log.error("event %s not applied: %s", ev.set, exc)
                continue
            log.info("applied %s", ev.set)
            p.on_set(dict(ev.set))

    def _queue_timing(self, p: Participant, t_ns: int, stepped_s: float) -> None:
        """Queue the step's timing record (wall-clock costs and rejected-message counts)."""
        values = {"step_ms": stepped_s * 1e3, **p.ctx.timing}
        samples, p.ctx.timing, p.ctx.samples = p.ctx.samples, {}, {}
        p.ctx.outbox.publish(
            keys.timing(self.role),
            Timing,
            t_ns=t_ns,
            site=self.role,
            values=values,
            rejected=dict(sorted(self.decoder.rejected.items())),
            samples=samples,
        )

    def _abort(self, p: Participant, reason: str) -> int:
        log.warning("stopping in a safe state: %s", reason)
        try:
            p.safe_stop(reason)
        except Exception:
            log.exception("safe stop failed")
        return 1

    # -- realtime -------------------------------------------------------------------------------

    def _realtime(self, p: Participant) -> int:
        """Pace every tick of the participant to the wall clock from the announced epoch.

        Tick k (of ``realtime_step_ns``: the site's control tick) is due at
        epoch + k·h_tick. It runs at once if it is due (never skipped, merged or stretched
        to catch up: a site that fell behind runs its ticks back to back until it is on
        time again), else the site waits for it, taking messages from the bus meanwhile. A
        message takes effect at the first tick at or after its due time; one that arrived
        too late for that tick takes effect at the next one (its delivery lateness). A tick
        that starts more than one tick period late is a missed deadline. Every
        communication step the site reports its lateness on its timing channel and its
        progress as a *done* report (the orchestrator's realtime factor comes from them).
        """
        scenario = p.ctx.scenario
        h_ns = p.realtime_step_ns or scenario.step_ns
        if scenario.step_ns % h_ns:
            raise SiteError(
                f"the {self.role} site's tick of {h_ns} ns does not divide the "
                f"communication step of {scenario.step_ns} ns"
            )
        epoch_ns: int | None = None
        pending: list[Inbound] = []
        clock = RealtimeClock(h_ns, scenario.realtime.max_late_ms, self.role)
        log.info("realtime scheduling: %s", apply_plan(self.role, h_ns))
        k = 0
        while True:
            timeout = POLL_S  # before the start, and after the last tick until the end event
            if epoch_ns is not None and k * h_ns < scenario.duration_ns:
                timeout = max(0.0, (epoch_ns + k * h_ns - time.time_ns()) / NS_PER_S)
            items = self._drain(timeout)
            for tag, key, payload in items:
                if tag == "stop":
                    return self._abort(p, key)
                if tag in ("up", "down"):
                    over = epoch_ns is not None and k * h_ns >= scenario.duration_ns
                    code = self._presence(p, tag, key, run_over=over)
                    if code is not None:
                        return code
                    continue
                suffix = self.space.suffix(key) or key
                msg = self.decoder.decode(suffix, payload)
                if msg is None:
                    continue
                if isinstance(msg, Event):
                    ev = msg.event
                    if ev.kind == "end":
                        p.close()
                        return 0
                    if ev.kind == "abort":
                        return self._abort(p, ev.reason or "aborted by the orchestrator")
                    if ev.kind == "phase" and ev.reason == START_PHASE:
                        epoch_ns = int(ev.set.get("wall_epoch_ns", time.time_ns()))
                        log.info("realtime start")
                    elif ev.kind == "set":
                        self._apply_events(p, [ev])
                elif isinstance(msg, Batch):
                    for item in msg.items:
                        raw = item.payload.encode()
                        inner = self.decoder.decode(item.key, raw)
                        if inner is not None:
                            pending.append(Inbound(item.key, item.due_ns, inner, raw))
                elif tag == "data":
                    pending.append(Inbound(suffix, msg.t_ns, msg, payload))
            if epoch_ns is None or not self._peers_ready(p):
                continue
            t_ns = k * h_ns
            if t_ns >= scenario.duration_ns:
                continue  # wait for the orchestrator's end event
            late_ns = time.time_ns() - (epoch_ns + t_ns)
            if late_ns < 0:
                continue
            self._set_sim_time(t_ns)
            pending.sort(key=lambda m: m.due_ns)
            split = next((i for i, m in enumerate(pending) if m.due_ns >= t_ns + h_ns), None)
            inbox, pending = (pending, []) if split is None else (pending[:split], pending[split:])
            if p.receives_batches:
                for m in inbox:
                    clock.delivered(t_ns - m.due_ns)
            clock.tick(late_ns)
            began = time.perf_counter()
            p.step(t_ns, h_ns, inbox)
            stepped = time.perf_counter() - began
            end_ns = t_ns + h_ns
            if end_ns % scenario.step_ns == 0:  # one timing record per communication step
                p.ctx.timing.update(clock.take(p.ctx.samples))
                self._queue_timing(p, end_ns, stepped)
                step = end_ns // scenario.step_ns - 1
                self._flush(p.ctx.outbox, k)
                self._publisher(keys.done(self.role)).put(
                    Done(t_ns=end_ns, seq=step, site=self.role, step=step, counts={}).encode()
                )
            else:
                self._flush(p.ctx.outbox, k)
            self._counts.clear()  # a realtime done counts nothing: messages come as they come
            k += 1

    def _drain(self, timeout_s: float) -> list[tuple[str, str, bytes]]:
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
