"""What both modes do around a participant's steps: presence, events, timing, a safe stop.

:class:`SiteLoop` is the base of the lockstep and the realtime main loops: it holds the
participant, the site's end of the bus and the decoder, and the handling they share.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Sequence

from sides.bus import keys
from sides.bus.messages import Batch, Decoder, EventBody, Timing
from sides.logs import set_sim_time
from sides.runtime.participant import Inbound, Participant
from sides.runtime.site_bus import SiteBus

log = logging.getLogger("sides.runtime")  # the runtime's one logger, in every module

#: Poll period of the main loop while it waits (bounds the reaction to a signal).
POLL_S = 0.05


class SiteLoop(ABC):
    """One participant's main loop for the whole run; :meth:`run` returns the exit code."""

    def __init__(self, participant: Participant, bus: SiteBus, decoder: Decoder) -> None:
        self.p = participant
        self.bus = bus
        self.decoder = decoder
        self.role = bus.role
        self.space = bus.space

    @abstractmethod
    def run(self) -> int:
        """Step the participant until the run ends: 0 it ended, 1 it stopped in a safe state."""

    def presence(self, tag: str, role: str, *, run_over: bool) -> int | None:
        """A liveliness token came or went; returns an exit code when the site must stop."""
        self.bus.seen(tag, role)
        if tag == "up" or role != "orchestrator":
            return None  # the orchestrator reports a lost site and aborts the run
        if run_over:  # the run was over: the orchestrator's end event raced its token
            self.p.close()
            return 0
        return self.abort("the orchestrator disappeared")

    def peers_ready(self) -> bool:
        """Whether every peer this site exchanges with directly is visibly up."""
        return self.bus.peers_ready(self.p.peers)

    def unpack(self, batch: Batch) -> list[Inbound]:
        """The valid messages of a delivery batch, each with its due time."""
        inbox: list[Inbound] = []
        for item in batch.items:
            raw = item.payload.encode()
            msg = self.decoder.decode(item.key, raw)
            if msg is not None:
                inbox.append(Inbound(item.key, item.due_ns, msg, raw))
        return inbox

    def apply_events(self, events: Sequence[EventBody]) -> None:
        """Apply the ``set`` events to the scenario and tell the participant."""
        p = self.p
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

    def queue_timing(self, t_ns: int, stepped_s: float) -> None:
        """Queue the step's timing record (wall-clock costs and rejected-message counts)."""
        ctx = self.p.ctx
        values = {"step_ms": stepped_s * 1e3, **ctx.timing}
        samples, ctx.timing, ctx.samples = ctx.samples, {}, {}
        ctx.outbox.publish(
            keys.timing(self.role),
            Timing,
            t_ns=t_ns,
            site=self.role,
            values=values,
            rejected=dict(sorted(self.decoder.rejected.items())),
            samples=samples,
        )

    def abort(self, reason: str) -> int:
        """Bring the participant into a safe state; returns the exit code of a failed site."""
        log.warning("stopping in a safe state: %s", reason)
        try:
            self.p.safe_stop(reason)
        except Exception:
            log.exception("safe stop failed")
        return 1

    @staticmethod
    def set_sim_time(t_ns: int) -> None:
        """Show ``t_ns`` as the simulated time of the site's log lines."""
        set_sim_time(t_ns)
