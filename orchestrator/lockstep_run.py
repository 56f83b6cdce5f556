"""The lockstep run: grants, the wait for the sites' done reports, recording in step order.

The master algorithm of DESIGN.md §2 with its lookahead; a failed run is salvaged, so
that nothing received is lost from the recording.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

from orchestrator.hub import POLL_S, RunHub
from orchestrator.lockstep import Recorded
from orchestrator.options import RunFailedError
from orchestrator.progress import RunProgress
from sides.bus import keys
from sides.bus.messages import EventBody, Grant, Timing
from sides.logs import set_sim_time
from sides.units import NS_PER_S

log = logging.getLogger("orchestrator.run")  # the run's one logger, in every module

#: How many complete-but-unrecorded lockstep steps may wait before the run waits for them.
RECORD_LAG_STEPS = 50
#: Poll period while the recorder waits for messages of a step it is about to write (they
#: arrive without waking the orchestrator, see ``RunHub.ingest``).
DRAIN_POLL_S = 0.001
#: After a failure, how long the recorder still waits for messages already on their way
#: (a step's reports can arrive before the messages they count).
SALVAGE_GRACE_S = 0.5
#: The sites whose step runs first, in parallel; the network's step follows theirs.
SITES_BEFORE_NETWORK = ("master", "slave")


class LockstepRun:
    """Drives one lockstep run through the hub; :meth:`run`, and :meth:`salvage` on failure."""

    def __init__(self, hub: RunHub) -> None:
        self.hub = hub
        self.opts = hub.opts
        self.collector = hub.collector
        self._own: dict[int, list[Recorded]] = {}
        self._step_wall_s: dict[int, float] = {}
        self._recorded = 0  # the next lockstep step to write
        self._cpu_mark = time.thread_time()
        self._waits = 0  # blocking waits since the last timing record
        self._wait_s = 0.0

    def run(self) -> None:
        """The master algorithm of DESIGN.md §2, with its lookahead.

        With lookahead L (``Scenario.lookahead_steps``; L = 1 is plain lockstep: step k + 1
        is granted when every site reported step k) the grants run 3L steps ahead of the
        last step every site reported: a grant is then only a permission, and what paces
        the sites is their delivery batches, which the network publishes L steps ahead. A
        process that waited resumes when L steps can run (``LockstepLoop.window_missing``
        in :mod:`sides.runtime`), so the sites and the network meet once every L steps, and
        so does the orchestrator.
        Recording lags behind: a step is written, in order, once every message its done
        reports count has arrived, while the sites work on the next steps; at most
        ``RECORD_LAG_STEPS`` steps may wait, and at the end every step is written.
        """
        sc = self.hub.scenario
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
                # The window the sites run in one go (LockstepLoop.window_missing); k is its start.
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
                self.hub.sim_ns = (last + 1) * h
                set_sim_time(self.hub.sim_ns)
                progress.update(self.hub.sim_ns / NS_PER_S)
                k = last + 1
            last = sc.n_steps - 1
            while self._recorded <= last:
                self._wait(self._oldest_step_complete, self._recorded, DRAIN_POLL_S)
                self._record_complete_steps(upto=last)

    def _all_done_through(self, first: int, last: int) -> bool:
        """Whether every site reported every step from ``first`` to ``last``."""
        return all(self.collector.all_done(j) for j in range(first, last + 1))

    def _oldest_step_complete(self) -> bool:
        self.hub.ingest()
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
                    f"step {stuck} (t = {stuck * self.hub.scenario.step_ns / NS_PER_S:.3f} s) did "
                    f"not complete within {self.opts.step_timeout_s:.0f} s; waiting for "
                    + "; ".join(self.collector.missing(stuck))
                )
            self.hub.poll(poll_s)
        self._wait_s += time.perf_counter() - began

    def _record_complete_steps(self, upto: int) -> None:
        """Write every step up to ``upto`` that is complete, in order, stopping at the first gap."""
        self.hub.ingest()
        while self._recorded <= upto and self.collector.complete(self._recorded):
            k = self._recorded
            # A step completed only while a failed run is salvaged has no wall time: NaN.
            wall_s = self._step_wall_s.pop(k, float("nan"))
            self._write_step(k, self._own.pop(k) + self.collector.take(k), wall_s)
            self._recorded += 1

    def salvage(self) -> None:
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
            self.hub.take_queued_reports()
            self._record_complete_steps(upto=last)
            if self._recorded > last or time.monotonic() > deadline:
                break
            time.sleep(DRAIN_POLL_S)
        recorder = self.hub.recorder
        assert recorder is not None
        while self._recorded <= last:
            k = self._recorded
            log.warning(
                "step %d is recorded incomplete (the run failed): %s",
                k,
                "; ".join(self.collector.missing(k)),
            )
            recorder.write_all(self._own.pop(k, []) + self.collector.take_available(k))
            self._step_wall_s.pop(k, None)
            self._recorded += 1
        leftovers = self.collector.take_leftovers()
        if leftovers:
            log.warning("%d messages no step counted are recorded last", len(leftovers))
            recorder.write_all(leftovers)

    def _grant(self, k: int, t: int, h: int) -> list[Recorded]:
        """Publish grant k with the events of step k; returns them for the recording."""
        events = [EventBody(kind="set", set=e.set) for e in self.hub.scenario.events_in_step(k)]
        grant = Grant(t_ns=t, seq=k, step=k, h_ns=h, events=events)
        self.hub.publish(keys.GRANT, grant)
        own = [self.hub.record_own(keys.GRANT, grant)]
        for body in events:
            ev = self.hub.event(t, body)
            self.hub.publish(keys.EVENTS, ev)
            own.append(self.hub.record_own(keys.EVENTS, ev))
            self.hub.scenario = self.hub.scenario.apply_set(body.set)
            log.info("event: %s", body.set)
        return own

    def _write_step(self, k: int, records: list[Recorded], step_wall_s: float) -> None:
        """Record a complete step, and the orchestrator's own timing of it."""
        recorder = self.hub.recorder
        assert recorder is not None
        began = time.perf_counter()
        recorder.write_all(records)
        cpu_now = time.thread_time()
        timing = Timing(
            t_ns=(k + 1) * self.hub.scenario.step_ns,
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
        recorder.write(keys.timing("orchestrator"), timing, timing.encode())

    # -- realtime ---------------------------------------------------------------------------------
