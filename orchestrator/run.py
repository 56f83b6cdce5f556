"""``telewalk run``: one scenario, from launch to report (DESIGN.md §2–§4).

The orchestrator joins the bus, serves the scenario on ``config``, starts the
local sites (or waits for attached ones' liveliness tokens), drives simulated
time — lockstep grants, or the realtime start epoch — fires the scenario's
events, records every topic, watches liveliness, and writes ``run.mcap``,
``metrics.json`` and ``tracking.png``.

Exit codes (DESIGN.md §4): 0 the run completed, 1 it ran but failed (a lost
site, a step that never completed, an interruption, a fall), 2 bad input.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import signal
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import zenoh

from orchestrator.launch import SiteProcess, launch_local, site_listen_endpoints
from orchestrator.lockstep import Recorded, StepCollector
from orchestrator.progress import RunProgress
from orchestrator.recorder import Recorder, package_versions
from orchestrator.report import write_outputs
from sides.bus import keys
from sides.bus.messages import Decoder, Done, Event, EventBody, Grant, Message, Timing
from sides.bus.session import BusConfig, BusError, free_tcp_port, open_session
from sides.logs import set_sim_time
from sides.realtime import cpu_partition, format_cpus
from sides.registry import ROLES
from sides.runtime import GIL_SWITCH_INTERVAL_S, START_PHASE, SignalHandler, direct_callback
from sides.scenario import Scenario
from sides.units import NS_PER_S

log = logging.getLogger(__name__)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

#: Suffixes the orchestrator publishes itself (it records them directly, not from the bus).
OWN_KEYS = (keys.GRANT, keys.EVENTS, keys.CONFIG)
#: How many complete-but-unrecorded lockstep steps may wait before the run waits for them.
RECORD_LAG_STEPS = 50
#: Poll period of the orchestrator's loop while it waits (bounds its reaction to a signal).
POLL_S = 0.05
#: Poll period while the recorder waits for messages of a step it is about to write (they
#: arrive without waking the orchestrator, see ``Orchestrator._ingest``).
DRAIN_POLL_S = 0.001
#: Messages the bus may hold for the recorder before Zenoh's receiving thread waits: far
#: more than ``RECORD_LAG_STEPS`` steps of traffic.
RECEIVE_QUEUE_CAPACITY = 1 << 16
#: Poll period of the realtime loop (events fire and messages are recorded this often).
REALTIME_POLL_S = 0.01
#: After a failure, how long the recorder still waits for messages already on their way
#: (a step's reports can arrive before the messages they count).
SALVAGE_GRACE_S = 0.5
#: How long a lost site's process may take to be reaped, for its exit status in the error.
EXIT_STATUS_WAIT_S = 0.3
DONE_PREFIX = "clock/done/"
#: How often the orchestrator says which sites are still building their generated code.
BUILD_PROGRESS_PERIOD_S = 10.0
#: The sites whose step runs first, in parallel; the network's step follows theirs.
SITES_BEFORE_NETWORK = ("master", "slave")


@dataclass
class RunOptions:
    """How to run a scenario; the CLI fills it from its flags."""

    scenario: Scenario
    scenario_text: str
    out_dir: Path
    attach: tuple[str, ...] = ()
    bus: BusConfig | None = None
    run_id: str | None = None
    progress: bool = True
    log_level: str = "INFO"
    #: A step that does not complete within this wall time fails the run.
    step_timeout_s: float = 30.0
    #: How long to wait for every site's liveliness token at the start.
    start_timeout_s: float = 60.0
    #: How long local sites get to exit after the end or an abort.
    stop_timeout_s: float = 10.0
    #: Lead time between announcing a realtime start and the start itself.
    realtime_lead_s: float = 0.5
    extra_metadata: dict[str, dict[str, str]] = field(default_factory=dict)


class RunFailedError(RuntimeError):
    """The run cannot go on; the message names the site or step and why."""


class Orchestrator:
    """One run of one scenario. Use :meth:`run`."""

    def __init__(self, opts: RunOptions) -> None:
        self.opts = opts
        self.scenario = opts.scenario
        self.run_id = opts.run_id or f"{self.scenario.name}-{uuid.uuid4().hex[:8]}"
        self.space = keys.KeySpace(self.run_id)
        self.decoder = Decoder()
        self.queue: queue.SimpleQueue[tuple[str, str, bytes]] = queue.SimpleQueue()
        self.sites: dict[str, SiteProcess] = {}
        self.alive: set[str] = set()
        self.building: set[str] = set()  # sites whose ``building`` token is up
        self.built: set[str] = set()  # sites whose ``building`` token came and went
        self.recorder: Recorder | None = None
        self.collector = StepCollector(ROLES)
        self.session: zenoh.Session | None = None
        self._event_seq = 0
        self._sim_ns = 0
        self._interrupted: str | None = None
        self._wall_start = time.perf_counter()
        self._own: dict[int, list[Recorded]] = {}
        self._step_wall_s: dict[int, float] = {}
        self._recorded = 0  # the next lockstep step to write
        self._publishers: dict[str, zenoh.Publisher] = {}
        #: Every key, for recording.
        self._data: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]] | None = None
        self._cpu_mark = time.thread_time()
        self._waits = 0  # blocking waits since the last timing record
        self._wait_s = 0.0
        self.rejected_by_sites: Counter[str] = Counter()
        #: Realtime: the simulated time each site reported reaching (its done reports).
        self._site_sim_ns: dict[str, int] = {}

    # -- bus --------------------------------------------------------------------------------------

    def _bus_config(self) -> BusConfig:
        if self.opts.bus is not None and (self.opts.bus.listen or self.opts.bus.config_file):
            return self.opts.bus
        base = self.opts.bus or BusConfig()
        port = free_tcp_port()
        return base.model_copy(update={"listen": [f"tcp/127.0.0.1:{port}"]})

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.queue.put(("sample", str(sample.key_expr), sample.payload.to_bytes()))

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        tag = "up" if sample.kind == zenoh.SampleKind.PUT else "down"
        self.queue.put((tag, str(sample.key_expr), b""))

    def _on_building(self, sample: zenoh.Sample) -> None:
        tag = "building" if sample.kind == zenoh.SampleKind.PUT else "built"
        self.queue.put((tag, str(sample.key_expr), b""))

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

    def _publish(self, suffix: str, msg: Message) -> None:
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

    def _record_own(self, suffix: str, msg: Message) -> tuple[str, Message, bytes]:
        return (suffix, msg, msg.encode())

    def _event(self, t_ns: int, body: EventBody) -> Event:
        ev = Event(t_ns=t_ns, seq=self._event_seq, event=body)
        self._event_seq += 1
        return ev

    # -- the run ----------------------------------------------------------------------------------

    def run(self) -> int:
        """Run the scenario; returns the exit code."""
        out = self.opts.out_dir
        bus = self._bus_config()
        try:
            self.session = session = open_session(bus)
        except BusError as exc:
            log.error("%s", exc)
            return EXIT_BAD_INPUT
        out.mkdir(parents=True, exist_ok=True)
        self.recorder = Recorder(out / "run.mcap", self._metadata(bus))
        self._wall_start = time.perf_counter()
        outcome, failure = "completed", ""
        stop_serving = threading.Event()
        previous = self._install_signal_handlers()
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        try:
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
                self._start_sites(bus)
                self._wait_for_sites()
                self._wall_start = time.perf_counter()
                if self.scenario.mode == "lockstep":
                    self._lockstep()
                else:
                    self._realtime()
                self._finish("end", "the run completed")
            except RunFailedError as exc:
                outcome, failure = "failed", str(exc)
                log.error("%s", exc)
                self._finish("abort", failure)
                try:
                    self._salvage()
                except Exception:  # a bug here must not cost the outputs: logged in full
                    log.exception("recording the failed run's last steps failed")
            except Exception as exc:  # a bug must still stop the sites safely (logged in full)
                outcome, failure = "failed", f"internal error: {exc!r}"
                log.exception("the orchestrator failed")
                self._finish("abort", failure)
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
        finally:
            self._restore_signal_handlers(previous)
            wall_s = time.perf_counter() - self._wall_start
            self._stop_sites()
            if self.session is not None:
                self.session.close()
            self.recorder.add_metadata(
                "outcome",
                {
                    "outcome": outcome,
                    "failure": failure,
                    "sim_time_s": repr(self._sim_ns / NS_PER_S),
                    "wall_time_s": repr(wall_s),
                    "rejected_messages": json.dumps(self._rejected()),
                    "unaccounted_messages": str(self.collector.unaccounted()),
                },
            )
            self.recorder.close()
        metrics = write_outputs(out / "run.mcap", out)
        fell = metrics.get("fell") is True
        if outcome == "completed" and not fell:
            log.info("run %s completed: %s", self.run_id, _summary(metrics))
            return EXIT_OK
        if fell:
            log.error("the robot fell")
        return EXIT_FAILED

    def _metadata(self, bus: BusConfig) -> dict[str, dict[str, str]]:
        meta = {
            "scenario": {
                "name": self.scenario.name,
                "text": self.opts.scenario_text,
                "effective": json.dumps(self.scenario.to_data(), sort_keys=True),
            },
            "run": {
                "run_id": self.run_id,
                "seed": str(self.scenario.seed),
                "mode": self.scenario.mode,
                "step_ms": str(self.scenario.step_ms),
                "attached": ",".join(self.opts.attach),
            },
            "versions": package_versions(),
        }
        meta.update(self.opts.extra_metadata)
        return meta

    def _rejected(self) -> dict[str, int]:
        total = Counter(self.decoder.rejected)
        total.update(self.collector.refused)
        total.update({f"at {k}": v for k, v in self.rejected_by_sites.items()})
        return dict(sorted(total.items()))

    # -- signals ----------------------------------------------------------------------------------

    def _install_signal_handlers(self) -> dict[int, SignalHandler]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        previous: dict[int, SignalHandler] = {}

        def handler(signum: int, _frame: object) -> None:
            self._interrupted = f"interrupted by {signal.Signals(signum).name}"
            self.queue.put(("interrupt", "", b""))

        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
        return previous

    @staticmethod
    def _restore_signal_handlers(previous: dict[int, SignalHandler]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

    # -- sites ------------------------------------------------------------------------------------

    def _start_sites(self, bus: BusConfig) -> None:
        connect = [e.replace("0.0.0.0", "127.0.0.1") for e in bus.listen]
        local = [
            role
            for role in ROLES
            if role not in self.opts.attach and getattr(self.scenario.launch, role) == "local"
        ]
        cpus: dict[str, set[int]] = {}
        if self.scenario.mode == "realtime" and hasattr(os, "sched_getaffinity"):
            cpus = cpu_partition(local, os.sched_getaffinity(0))
            if cpus:
                log.info(
                    "realtime CPUs: %s",
                    ", ".join(f"{r} {format_cpus(c)}" for r, c in cpus.items()),
                )
        for role in ROLES:
            if role in self.opts.attach or getattr(self.scenario.launch, role) == "attach":
                self.sites[role] = SiteProcess(role, None, None)
                log.info("waiting for the %s site to attach (run id %s)", role, self.run_id)
            else:
                self.sites[role] = launch_local(
                    role,
                    self.run_id,
                    connect,
                    site_listen_endpoints(bus.listen),
                    self.opts.out_dir / "logs",
                    self.opts.log_level,
                    cpus.get(role),
                )

    def _wait_for_sites(self) -> None:
        """Wait until every site's liveliness token is up.

        A site that says it is building its generated code (its ``building`` token) is
        waited for without a timeout, for as long as it lives: a first run on a cold build
        cache takes as long as the compiler does. Every other site must be up within
        ``start_timeout_s`` of the start, or of the end of its build; a local site whose
        process dies is reported at once (the queue's poll checks the processes).
        """
        start = time.monotonic()
        deadline = dict.fromkeys(ROLES, start + self.opts.start_timeout_s)
        shown = start
        while not all(role in self.alive for role in ROLES):
            now = time.monotonic()
            for role in ROLES:
                if role in self.building:
                    deadline[role] = now + self.opts.start_timeout_s
            late = [r for r in ROLES if r not in self.alive and now > deadline[r]]
            if late:
                raise RunFailedError(
                    f"site(s) {', '.join(late)} did not come up within "
                    f"{self.opts.start_timeout_s:.0f} s (run id {self.run_id})"
                )
            if self.building and now - shown > BUILD_PROGRESS_PERIOD_S:
                shown = now
                log.info(
                    "waiting for %s: building generated code (%.0f s so far)",
                    ", ".join(sorted(self.building)),
                    now - start,
                )
            self._poll(timeout_s=POLL_S, started=False)
        log.info("all sites are up: %s", ", ".join(ROLES))

    def _check_processes(self) -> None:
        for role, site in self.sites.items():
            code = site.exit_code()
            if code is not None:
                how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
                # (A killed site's building token may vanish before its exit is seen.)
                building = role in self.building or (role in self.built and role not in self.alive)
                when = " while building its generated code" if building else ""
                raise RunFailedError(
                    f"the {role} site {how}{when}"
                    + (f"; its log ends with:\n{site.log_tail()}" if site.log_tail() else "")
                )

    def _disappeared(self, role: str) -> str:
        """Why a site's liveliness token is gone, with its exit status if it is local (a
        process that died takes a moment to be reaped after its token vanishes)."""
        reason = f"the {role} site disappeared (its liveliness token is gone)"
        site = self.sites.get(role)
        if site is None or not site.local:
            return reason
        deadline = time.monotonic() + EXIT_STATUS_WAIT_S
        while (code := site.exit_code()) is None and time.monotonic() < deadline:
            time.sleep(DRAIN_POLL_S)
        if code is None:
            return reason
        how = f"killed by signal {-code}" if code < 0 else f"exited with code {code}"
        tail = site.log_tail()
        return f"{reason}: it {how}" + (f"; its log ends with:\n{tail}" if tail else "")

    def _poll(self, timeout_s: float, started: bool = True) -> Message | None:
        """Handle one item from the bus queue; returns a valid site message if it was one."""
        try:
            tag, key, payload = self.queue.get(timeout=timeout_s)
        except queue.Empty:
            self._check_processes()
            return None
        if tag == "interrupt":
            raise RunFailedError(self._interrupted or "interrupted")
        if tag in ("building", "built"):
            role = key.rsplit("/", 1)[-1]
            if tag == "building":
                self.building.add(role)
                log.info("the %s site is building its generated code", role)
            else:
                self.building.discard(role)
                self.built.add(role)
            return None
        if tag in ("up", "down"):
            role = key.rsplit("/", 1)[-1]
            if tag == "up":
                self.alive.add(role)
            elif role in self.alive:
                self.alive.discard(role)
                if role in ROLES:
                    raise RunFailedError(self._disappeared(role))
            return None
        suffix = self.space.suffix(key)
        if suffix is None:
            return None
        return self._accept(suffix, payload)  # a done report

    def _accept(self, suffix: str, payload: bytes) -> Message | None:
        """Decode and validate one message; hold it for its step (lockstep) or record it."""
        msg = self.decoder.decode(suffix, payload)
        if msg is None:
            return None
        if self.scenario.mode == "lockstep":
            self.collector.add(suffix, msg, payload)
        elif self.recorder is not None:
            self.recorder.write(suffix, msg, payload)
            if isinstance(msg, Done) and suffix == keys.done(msg.site):
                self._site_sim_ns[msg.site] = max(self._site_sim_ns.get(msg.site, 0), msg.t_ns)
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

    def _ingest(self) -> None:
        """Decode and hold (lockstep) or record (realtime) what arrived since the last call.

        Only the done reports decide when to grant, so everything else is taken from
        Zenoh's queue here, when the recorder is about to need it, behind the critical
        path. (Done reports come through :meth:`_poll`; their copies here are skipped.)
        """
        if self._data is None:
            return
        while (sample := self._data.try_recv()) is not None:
            suffix = self.space.suffix(str(sample.key_expr))
            if suffix is None or suffix in OWN_KEYS or suffix.startswith(DONE_PREFIX):
                continue
            self._accept(suffix, sample.payload.to_bytes())

    def _stop_sites(self) -> None:
        for role, site in self.sites.items():
            # A site that is up listens to the run's events (the end or abort it was sent);
            # one that is still building does not, and has nothing to keep.
            site.stop(self.opts.stop_timeout_s, listening=role in self.alive)

    def _finish(self, kind: Literal["end", "abort"], reason: str) -> None:
        """Tell every site that the run ended (``end``) or must stop safely (``abort``)."""
        if self.session is None:
            return
        ev = self._event(self._sim_ns, EventBody(kind=kind, reason=reason))
        self._publish(keys.EVENTS, ev)
        assert self.recorder is not None
        self.recorder.write(*self._record_own(keys.EVENTS, ev))

    # -- lockstep ---------------------------------------------------------------------------------

    def _lockstep(self) -> None:
        """The master algorithm of DESIGN.md §2, with its lookahead.

        With lookahead L (``Scenario.lookahead_steps``; L = 1 is plain lockstep: step k + 1
        is granted when every site reported step k) the grants run 3L steps ahead of the
        last step every site reported: a grant is then only a permission, and what paces
        the sites is their delivery batches, which the network publishes L steps ahead. A
        process that waited resumes when L steps can run (``Runtime._window_missing``), so
        the sites and the network meet once every L steps, and so does the orchestrator.
        Recording lags behind: a step is written, in order, once every message its done
        reports count has arrived, while the sites work on the next steps; at most
        ``RECORD_LAG_STEPS`` steps may wait, and at the end every step is written.
        """
        sc = self.scenario
        h = sc.step_ns
        lookahead = sc.lookahead_steps
        # With lookahead, grants run three windows ahead of the last step every site
        # reported (the sites may be one window ahead of it, and the next window's grants
        # must be there before they finish it); plain lockstep grants step k + 1 when step
        # k is done.
        window = 1 if lookahead == 1 else 3 * lookahead
        granted = 0
        done_at = time.perf_counter()
        with RunProgress(sc.duration_s, enabled=self.opts.progress) as progress:
            k = 0
            while k < sc.n_steps:
                # The window the sites run in one go (Runtime._window_missing); k is its start.
                last = min(sc.n_steps, k + lookahead) - 1
                while granted < sc.n_steps and granted <= k - 1 + window:
                    self._own[granted] = self._grant(granted, granted * h, h)
                    granted += 1

                # Record while only the network works (its step follows the sites'): on a
                # small machine the recorder then takes no core from a site. (Functions, not
                # lambdas with default arguments: mypy cannot infer those as Callable[[], bool].)
                def sites_before_network_done(last: int = last) -> bool:
                    return self.collector.sites_done(last, SITES_BEFORE_NETWORK)

                self._wait(sites_before_network_done, k, last=last)
                self._record_complete_steps(upto=k - 1)
                while k - self._recorded > RECORD_LAG_STEPS:
                    self._wait(self._oldest_step_complete, self._recorded, DRAIN_POLL_S)
                    self._record_complete_steps(upto=k - 1)

                def window_done(k: int = k, last: int = last) -> bool:
                    return self._all_done_through(k, last)

                self._wait(window_done, k, last=last)
                now = time.perf_counter()
                for j in range(k, last + 1):  # from the window before complete to this one
                    self._step_wall_s[j] = (now - done_at) / (last + 1 - k)
                done_at = now
                self._sim_ns = (last + 1) * h
                set_sim_time(self._sim_ns)
                progress.update(self._sim_ns / NS_PER_S)
                k = last + 1
            last = sc.n_steps - 1
            while self._recorded <= last:
                self._wait(self._oldest_step_complete, self._recorded, DRAIN_POLL_S)
                self._record_complete_steps(upto=last)

    def _all_done_through(self, first: int, last: int) -> bool:
        """Whether every site reported every step from ``first`` to ``last``."""
        return all(self.collector.all_done(j) for j in range(first, last + 1))

    def _oldest_step_complete(self) -> bool:
        self._ingest()
        return self.collector.complete(self._recorded)

    def _wait(
        self, condition: Callable[[], bool], k: int, poll_s: float = POLL_S, last: int | None = None
    ) -> None:
        """Handle bus traffic until ``condition`` holds; fail the run after the step timeout,
        naming what the first incomplete step of k … ``last`` (default k) waits for."""
        deadline = time.monotonic() + self.opts.step_timeout_s
        if condition():
            return
        began = time.perf_counter()
        self._waits += 1
        while not condition():
            if time.monotonic() > deadline:
                stuck = next(
                    (j for j in range(k, (last or k) + 1) if not self.collector.all_done(j)), k
                )
                raise RunFailedError(
                    f"step {stuck} (t = {stuck * self.scenario.step_ns / NS_PER_S:.3f} s) did "
                    f"not complete within {self.opts.step_timeout_s:.0f} s; waiting for "
                    + "; ".join(self.collector.missing(stuck))
                )
            self._poll(timeout_s=poll_s)
        self._wait_s += time.perf_counter() - began

    def _record_complete_steps(self, upto: int) -> None:
        """Write every step up to ``upto`` that is complete, in order, stopping at the first gap."""
        self._ingest()
        while self._recorded <= upto and self.collector.complete(self._recorded):
            k = self._recorded
            # A step completed only while a failed run is salvaged has no wall time: NaN.
            wall_s = self._step_wall_s.pop(k, float("nan"))
            self._write_step(k, self._own.pop(k) + self.collector.take(k), wall_s)
            self._recorded += 1

    def _salvage(self) -> None:
        """Record everything of a failed lockstep run: nothing received is lost.

        Messages already on their way get ``SALVAGE_GRACE_S`` to arrive; then every
        granted step is written, the incomplete ones with what did arrive (a warning
        names them), and last whatever no step took.
        """
        if not self._own:
            return
        last = max(self._own)
        deadline = time.monotonic() + SALVAGE_GRACE_S
        while True:
            self._take_queued_reports()
            self._record_complete_steps(upto=last)
            if self._recorded > last or time.monotonic() > deadline:
                break
            time.sleep(DRAIN_POLL_S)
        assert self.recorder is not None
        while self._recorded <= last:
            k = self._recorded
            log.warning(
                "step %d is recorded incomplete (the run failed): %s",
                k,
                "; ".join(self.collector.missing(k)),
            )
            self.recorder.write_all(self._own.pop(k, []) + self.collector.take_available(k))
            self._step_wall_s.pop(k, None)
            self._recorded += 1
        leftovers = self.collector.take_leftovers()
        if leftovers:
            log.warning("%d messages no step counted are recorded last", len(leftovers))
            self.recorder.write_all(leftovers)

    def _take_queued_reports(self) -> None:
        """Accept the done reports waiting in the queue, without reacting to the failure again."""
        while True:
            try:
                tag, key, payload = self.queue.get_nowait()
            except queue.Empty:
                return
            suffix = self.space.suffix(key) if tag == "sample" else None
            if suffix is not None:
                self._accept(suffix, payload)

    def _grant(self, k: int, t: int, h: int) -> list[Recorded]:
        """Publish grant k with the events of step k; returns them for the recording."""
        events = [EventBody(kind="set", set=e.set) for e in self.scenario.events_in_step(k)]
        grant = Grant(t_ns=t, seq=k, step=k, h_ns=h, events=events)
        self._publish(keys.GRANT, grant)
        own = [self._record_own(keys.GRANT, grant)]
        for body in events:
            ev = self._event(t, body)
            self._publish(keys.EVENTS, ev)
            own.append(self._record_own(keys.EVENTS, ev))
            self.scenario = self.scenario.apply_set(body.set)
            log.info("event: %s", body.set)
        return own

    def _write_step(self, k: int, records: list[Recorded], step_wall_s: float) -> None:
        """Record a complete step, and the orchestrator's own timing of it."""
        assert self.recorder is not None
        began = time.perf_counter()
        self.recorder.write_all(records)
        cpu_now = time.thread_time()
        timing = Timing(
            t_ns=(k + 1) * self.scenario.step_ns,
            seq=k,
            site="orchestrator",
            values={
                # (none for a step completed only while a failed run is salvaged)
                **({} if math.isnan(step_wall_s) else {"step_wall_ms": step_wall_s * 1e3}),
                "record_ms": (time.perf_counter() - began) * 1e3,
                "cpu_ms": (cpu_now - self._cpu_mark) * 1e3,  # main thread since the last record
                # Blocking waits (for done reports or messages) since the last record.
                "waits": float(self._waits),
                "wait_ms": self._wait_s * 1e3,
            },
        )
        self._cpu_mark = cpu_now
        self._waits, self._wait_s = 0, 0.0
        self.recorder.write(keys.timing("orchestrator"), timing, timing.encode())

    # -- realtime ---------------------------------------------------------------------------------

    def _realtime(self) -> None:
        """Announce the start epoch, fire events by the wall clock, record what arrives."""
        sc = self.scenario
        assert self.recorder is not None
        epoch = time.time_ns() + int(self.opts.realtime_lead_s * NS_PER_S)
        self._wall_start = time.perf_counter() + self.opts.realtime_lead_s
        start = self._event(
            0, EventBody(kind="phase", reason=START_PHASE, set={"wall_epoch_ns": epoch})
        )
        self._publish(keys.EVENTS, start)
        self.recorder.write(*self._record_own(keys.EVENTS, start))
        pending = sorted(sc.events, key=lambda e: e.t)
        with RunProgress(sc.duration_s, enabled=self.opts.progress) as progress:
            while True:
                sim = max(0, time.time_ns() - epoch)
                while pending and pending[0].t_ns <= sim:
                    body = EventBody(kind="set", set=pending.pop(0).set)
                    ev = self._event(sim, body)
                    self._publish(keys.EVENTS, ev)
                    self.recorder.write(*self._record_own(keys.EVENTS, ev))
                    self.scenario = self.scenario.apply_set(body.set)
                if sim >= sc.duration_ns:
                    break
                set_sim_time(sim)
                self._sim_ns = min(self._site_sim_ns.get(r, 0) for r in ROLES)
                self._poll(timeout_s=REALTIME_POLL_S)
                self._ingest()
                progress.update(sim / NS_PER_S)
            self._wait_for_realtime_sites()
        self._ingest()  # what arrived up to the end

    def _wait_for_realtime_sites(self) -> None:
        """After the wall clock reached the end: wait until every site simulated the whole
        scenario (a site that fell behind is still running its ticks), or fail the run
        when one makes no progress for ``step_timeout_s``. The run's simulated time is
        the least any site reached."""
        sc = self.scenario
        last_progress = time.monotonic()
        reached = dict(self._site_sim_ns)
        while True:
            self._ingest()
            self._sim_ns = min(self._site_sim_ns.get(r, 0) for r in ROLES)
            if self._sim_ns >= sc.duration_ns:
                return
            if self._site_sim_ns != reached:
                reached = dict(self._site_sim_ns)
                last_progress = time.monotonic()
            elif time.monotonic() - last_progress > self.opts.step_timeout_s:
                behind = {
                    r: self._site_sim_ns.get(r, 0) / NS_PER_S
                    for r in ROLES
                    if self._site_sim_ns.get(r, 0) < sc.duration_ns
                }
                raise RunFailedError(
                    "realtime run incomplete: "
                    + ", ".join(f"the {r} site reached {t:.3f} s" for r, t in behind.items())
                    + f" of {sc.duration_s:g} s"
                )
            self._poll(timeout_s=REALTIME_POLL_S)


def _summary(metrics: dict[str, Any]) -> str:
    names = (
        "sim_time_s",
        "realtime_factor",
        "ee_tracking_rms_m",
        "loss_measured",
        "rtt_measured_ms",
    )
    parts = []
    for k in names:
        v = metrics.get(k)
        parts.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)


def run_scenario(opts: RunOptions) -> int:
    """Run one scenario as ``opts`` says; returns the exit code of DESIGN.md §4."""
    return Orchestrator(opts).run()
