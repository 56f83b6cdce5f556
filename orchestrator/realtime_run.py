"""The realtime run: the start epoch, events by the wall clock, the wait for the sites.

Every process paces itself to the wall clock from the epoch the orchestrator announces;
the orchestrator fires the scenario's events when their time comes, records what arrives
as it arrives, and follows each site's progress from its done reports.
"""

from __future__ import annotations

import time

from orchestrator.hub import RunHub
from orchestrator.options import RunFailedError
from orchestrator.progress import RunProgress
from sides.bus.messages import EventBody
from sides.logs import set_sim_time
from sides.registry import ROLES
from sides.runtime import START_PHASE
from sides.units import NS_PER_S

#: Poll period of the realtime loop (events fire and messages are recorded this often).
REALTIME_POLL_S = 0.01


class RealtimeRun:
    """Drives one realtime run through the hub; see :meth:`run`."""

    def __init__(self, hub: RunHub) -> None:
        self.hub = hub
        self.opts = hub.opts

    def run(self) -> None:
        """Announce the start epoch, fire events by the wall clock, record what arrives."""
        hub = self.hub
        sc = hub.scenario
        epoch = time.time_ns() + int(self.opts.realtime_lead_s * NS_PER_S)
        hub.wall_start = time.perf_counter() + self.opts.realtime_lead_s
        hub.announce(0, EventBody(kind="phase", reason=START_PHASE, set={"wall_epoch_ns": epoch}))
        pending = sorted(sc.events, key=lambda e: e.t)
        with RunProgress(sc.duration_s, enabled=self.opts.progress) as progress:
            while True:
                sim = max(0, time.time_ns() - epoch)
                while pending and pending[0].t_ns <= sim:
                    body = EventBody(kind="set", set=pending.pop(0).set)
                    hub.announce(sim, body)
                    hub.scenario = hub.scenario.apply_set(body.set)
                if sim >= sc.duration_ns:
                    break
                set_sim_time(sim)
                hub.sim_ns = self._least_reached()
                hub.poll(REALTIME_POLL_S)
                hub.ingest()
                progress.update(sim / NS_PER_S)
            self._wait_for_sites()
        hub.ingest()  # what arrived up to the end

    def salvage(self) -> None:
        """Nothing to salvage after a failure: a realtime run records what arrives at once."""

    def _least_reached(self) -> int:
        """The simulated time every site reached (the least of their done reports)."""
        return min(self.hub.site_sim_ns.get(r, 0) for r in ROLES)

    def _wait_for_sites(self) -> None:
        """After the wall clock reached the end: wait until every site simulated the whole
        scenario (a site that fell behind is still running its ticks), or fail the run
        when one makes no progress for ``step_timeout_s``. The run's simulated time is
        the least any site reached."""
        hub = self.hub
        sc = hub.scenario
        last_progress = time.monotonic()
        reached = dict(hub.site_sim_ns)
        while True:
            hub.ingest()
            hub.sim_ns = self._least_reached()
            if hub.sim_ns >= sc.duration_ns:
                return
            if hub.site_sim_ns != reached:
                reached = dict(hub.site_sim_ns)
                last_progress = time.monotonic()
            elif time.monotonic() - last_progress > self.opts.step_timeout_s:
                behind = {
                    r: hub.site_sim_ns.get(r, 0) / NS_PER_S
                    for r in ROLES
                    if hub.site_sim_ns.get(r, 0) < sc.duration_ns
                }
                raise RunFailedError(
                    "realtime run incomplete: "
                    + ", ".join(f"the {r} site reached {t:.3f} s" for r, t in behind.items())
                    + f" of {sc.duration_s:g} s"
                )
            hub.poll(REALTIME_POLL_S)
