"""The site's half of the lockstep protocol of DESIGN.md §2, with its lookahead.

On grant k the site waits for what step k needs (the network's delivery batch k, or for
the network the other sites' step-k output, known complete from the counts in their
*done* reports), lets the participant advance from t to t + h, publishes what it
produced, then reports *done* with the count of messages published per key.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from typing import ClassVar, cast

from sides.bus.messages import Batch, Done, Event, Grant, Message
from sides.runtime.loop import POLL_S, SiteLoop
from sides.runtime.participant import Inbound
from sides.runtime.site_bus import matches

log = logging.getLogger("sides.runtime")  # the runtime's one logger, in every module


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


def lack(kind: str, waits: BlockingWaits, *, queued: bool) -> None:
    """The next step lacks ``kind``: a wait (:meth:`BlockingWaits.blocked`), unless items are
    ``queued`` that have not been read yet.

    A process that ran several steps in one go finds what came during them queued (the
    next window's batches, most of all), and the missing input may be among it. Only with
    the queue empty does it wait, and, having waited, hold out for a whole window
    (:meth:`LockstepLoop.window_missing`): counted as a wait before the queue is read, the
    slowest site waited at every window's end for the last batch of the next window."""
    if not queued:
        waits.blocked(kind)


class LockstepLoop(SiteLoop):
    """Runs each granted step once its inputs are complete; see the module docstring."""

    def run(self) -> int:
        """The site's half of the lockstep protocol of DESIGN.md §2."""
        p = self.p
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
            item = self.bus.get(POLL_S)
            if item is None:
                continue
            tag, key, payload = item
            if tag == "stop":
                return self.abort(key)
            if tag in ("up", "down"):
                code = self.presence(tag, key, run_over=k >= p.ctx.scenario.n_steps)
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
                    return self.abort(msg.event.reason or "aborted by the orchestrator")
            # Run every step whose inputs are complete.
            while True:
                grant = grants.get(k)
                if grant is None or not self.peers_ready():
                    lack("grant", waits, queued=self.bus.queued())
                    break
                if granted < k:
                    granted = k
                    self.set_sim_time(grant.t_ns)
                    p.on_grant(k, grant.t_ns, grant.h_ns)
                    self.bus.flush(p.ctx.outbox, k)
                if waits.waiting and p.resumes_by_window:  # a whole window, or not at all
                    missing = self.window_missing(k, grants, batches, dones)
                    if missing is not None:
                        lack(missing, waits, queued=self.bus.queued())
                        break
                inbox = self.inputs(k, batches, dones, gathered, consumed)
                if inbox is None:
                    missing = "batch" if p.receives_batches and k not in batches else "done"
                    lack(missing, waits, queued=self.bus.queued())
                    break
                p.ctx.timing.update(waits.take())
                self.apply_events(grant.events)
                began = time.perf_counter()
                p.step(grant.t_ns, grant.h_ns, inbox)
                stepped = time.perf_counter() - began
                self.set_sim_time(grant.t_ns + grant.h_ns)
                cpu_now = time.thread_time()
                p.ctx.timing["cpu_ms"] = (cpu_now - cpu_mark) * 1e3  # main thread, whole step
                cpu_mark = cpu_now
                self.queue_timing(grant.t_ns + grant.h_ns, stepped)
                self.bus.finish_step(p.ctx.outbox, k, grant.t_ns + grant.h_ns)
                waits.ready()
                grants.pop(k, None)
                batches.pop(k, None)
                k += 1

    def window_missing(
        self,
        k: int,
        grants: dict[int, Grant],
        batches: dict[int, Batch],
        dones: dict[tuple[str, int], Done],
    ) -> str | None:
        """What a process that waited lacks for running the rest of step k's window in one
        go: the first missing ``grant``, ``batch`` or ``done``, or None.

        With lookahead L the steps fall into windows [cL, (c+1)L). A site that had to
        wait resumes only when it can run to the end of its window: it then waits about
        once per L steps instead of once per step, which is what matters when the sites are
        a continent apart. The network (``resumes_by_window`` False) runs each step as soon
        as the sites' outputs of that step are in: its step k makes the batch of step
        k + L, so when the slowest site finishes window c − 1 the batches of window c up to
        its last step are already out, and that site goes on without waiting. (With the
        network also waiting for whole windows, the slowest site waited at every window's
        end for the network to route the whole window it had just finished.)

        Deadlock-free: a site in window c needs the network's steps up to cL − 1, which
        need only the sites' outputs of window c − 1, finished; the network's step k needs
        only the sites' step k, which needs the network's step k − L < k. So the process
        furthest behind can always run. (Windows that start where each process happened to
        wait can deadlock: the network waiting for steps the sites wait to be allowed to
        run.) The steps themselves, and so the recording, are the same whatever the
        windows.
        """
        p = self.p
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

    def inputs(
        self,
        k: int,
        batches: dict[int, Batch],
        dones: dict[tuple[str, int], Done],
        gathered: dict[str, dict[int, Inbound]],
        consumed: dict[str, int],
    ) -> list[Inbound] | None:
        """The inbox of step k, or None while something step k needs has not arrived."""
        p = self.p
        inbox: list[Inbound] = []
        if p.receives_batches:
            batch = batches.get(k)
            if batch is None:
                return None
            inbox.extend(self.unpack(batch))
        if p.waits_for:
            needed: list[tuple[str, int, int]] = []
            for role in p.waits_for:
                done = dones.get((role, k))
                if done is None:
                    return None
                for suffix, n in done.counts.items():
                    if matches(suffix, p.listens):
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
