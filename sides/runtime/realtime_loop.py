"""Realtime mode's main loop of a site: the same steps as lockstep, paced to the wall clock.

The site waits for the orchestrator's start event, which carries the wall-clock epoch of
t = 0, then runs its ticks when they are due, taking messages as they come meanwhile.
"""

from __future__ import annotations

import logging
import time

from sides.bus import keys
from sides.bus.messages import Batch, Done, Event
from sides.realtime import RealtimeClock, apply_plan
from sides.runtime.loop import POLL_S, SiteLoop
from sides.runtime.participant import Inbound
from sides.runtime.process import SiteError
from sides.units import NS_PER_S

log = logging.getLogger("sides.runtime")  # the runtime's one logger, in every module

#: Phase-event reason that starts a realtime run; ``set.wall_epoch_ns`` carries the epoch.
START_PHASE = "start"


class RealtimeLoop(SiteLoop):
    """Paces the participant's ticks to the wall clock; see :meth:`run`."""

    def run(self) -> int:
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
        p = self.p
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
            items = self.bus.drain(timeout)
            for tag, key, payload in items:
                if tag == "stop":
                    return self.abort(key)
                if tag in ("up", "down"):
                    over = epoch_ns is not None and k * h_ns >= scenario.duration_ns
                    code = self.presence(tag, key, run_over=over)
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
                        return self.abort(ev.reason or "aborted by the orchestrator")
                    if ev.kind == "phase" and ev.reason == START_PHASE:
                        epoch_ns = int(ev.set.get("wall_epoch_ns", time.time_ns()))
                        log.info("realtime start")
                    elif ev.kind == "set":
                        self.apply_events([ev])
                elif isinstance(msg, Batch):
                    pending.extend(self.unpack(msg))
                elif tag == "data":
                    pending.append(Inbound(suffix, msg.t_ns, msg, payload))
            if epoch_ns is None or not self.peers_ready():
                continue
            t_ns = k * h_ns
            if t_ns >= scenario.duration_ns:
                continue  # wait for the orchestrator's end event
            late_ns = time.time_ns() - (epoch_ns + t_ns)
            if late_ns < 0:
                continue
            self.set_sim_time(t_ns)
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
                self.queue_timing(end_ns, stepped)
                step = end_ns // scenario.step_ns - 1
                self.bus.flush(p.ctx.outbox, k)
                self.bus.publisher(keys.done(self.role)).put(
                    Done(t_ns=end_ns, seq=step, site=self.role, step=step, counts={}).encode()
                )
            else:
                self.bus.flush(p.ctx.outbox, k)
            self.bus.counts.clear()  # a realtime done counts nothing: messages come as they come
            k += 1
