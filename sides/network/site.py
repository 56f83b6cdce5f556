"""The network site: the intercontinental link between the two sites (paper Sec. V-A).

Every message a site sends to the other passes through here. Per direction
and per key a :class:`~sides.network.link.PacketLink` decides whether the
sample is sent (rate), when it is due (delay, jitter) or that it is lost
(Gilbert–Elliott), and whether it is stale when it arrives (order policy).

Lockstep (DESIGN.md §2, step 3): once the site holds every message the other
sites published in step k (their *done* counts tell it), it runs the links up
to the end of step k and publishes, per recipient, the delivery batch of step
k + L: every message due in [t + L·h, t + (L+1)·h), of any key, in order of due
time. L is the scenario's lookahead (``Scenario.lookahead_steps``): no message
sampled after step k can be due before step k + L + 1, so that batch is complete.
L = 1 is plain lockstep. Batch j is counted in the *done* report of step j − 1
(batch 0 in step 0's), whatever L, so the reports and the recording are the same
with and without lookahead.
Realtime: every millisecond it delivers what is due, one message a batch.
"""

from __future__ import annotations

import fnmatch
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal

from sides.bus import keys
from sides.bus.messages import Batch, Delivery, LinkStats, LinkStatsEntry
from sides.network.link import LinkParams, PacketLink, Transmission, link_seed
from sides.runtime import Inbound, Participant, SiteContext
from sides.units import NS_PER_MS

if TYPE_CHECKING:
    from sides.scenario import Scenario

#: The two directions of the link (``LinkStatsEntry.direction``, the scenario's fields).
Direction = Literal["master_to_slave", "slave_to_master"]
#: One direction of one key: a link.
LinkId = tuple[Direction, str]


@dataclass(frozen=True)
class Route:
    """Keys matching ``pattern`` travel in ``direction`` to ``recipient``."""

    pattern: str
    direction: Direction
    recipient: str


#: What crosses the link (DESIGN.md §2 key table). A new link key is one line here.
ROUTES: tuple[Route, ...] = (
    Route(keys.MASTER_OUT, "master_to_slave", "slave"),
    Route(keys.SLAVE_OUT, "slave_to_master", "master"),
    Route("slave/camera/*", "slave_to_master", "master"),
)
RECIPIENTS: tuple[str, ...] = ("master", "slave")


@dataclass(frozen=True)
class NetworkSiteConfig:
    """Settings of the network site that are not link physics (those are in the scenario)."""

    #: Period of the statistics published on ``network/stats``.
    stats_period_ns: int = 1_000 * NS_PER_MS
    #: Step of realtime mode: the resolution of delivery times.
    realtime_step_ns: int = 1 * NS_PER_MS
    #: Realtime: a message leaves this long before it is due, so that the bus's own latency
    #: (a few ms at worst on a loaded machine) does not make it late; the recipient holds it
    #: until its due tick. At most the smallest delay (``Scenario.smallest_delay_ms``), so
    #: messages still leave in the order they are due.
    realtime_lead_ns: int = 5 * NS_PER_MS


def route_of(suffix: str) -> Route | None:
    """The route of a key suffix, or None when the key does not cross the link."""
    for route in ROUTES:
        if fnmatch.fnmatchcase(suffix, route.pattern):
            return route
    return None


def link_params(scenario: Scenario, direction: Direction, suffix: str) -> LinkParams:
    """The link parameters of one direction and key, from the scenario's ``network`` section."""
    net = scenario.network
    d = getattr(net, direction)
    return LinkParams(
        rate_hz=float(net.rates_hz.get(suffix, net.rate_hz)),
        delay_ms=float(d.delay_ms),
        jitter_ms=float(d.jitter_ms),
        loss=float(d.loss),
        burst_length=float(d.burst_length),
    )


@dataclass(order=True, frozen=True, slots=True)
class _Pending:
    due_ns: int
    key: str
    seq: int
    payload: str
    tx: Transmission
    link: LinkId


class NetworkSite(Participant):
    """The emulated link, as a participant of the co-simulation."""

    role: ClassVar[str] = "network"
    listens: ClassVar[tuple[str, ...]] = tuple(r.pattern for r in ROUTES)
    waits_for: ClassVar[tuple[str, ...]] = RECIPIENTS
    receives_batches: ClassVar[bool] = False
    #: The network routes step by step, as the sites' outputs come: it is on every site's
    #: path (the slowest site's batches of its next window are all ready when it gets
    #: there, instead of all waiting for the window's last step), and its steps are cheap.
    resumes_by_window: ClassVar[bool] = False
    peers: ClassVar[tuple[str, ...]] = RECIPIENTS
    config: ClassVar[NetworkSiteConfig] = NetworkSiteConfig()
    realtime_step_ns: ClassVar[int | None] = config.realtime_step_ns

    def __init__(self, ctx: SiteContext) -> None:
        super().__init__(ctx)
        self.links: dict[LinkId, PacketLink] = {}
        self._recipients: dict[LinkId, str] = {}  # who receives each link's packets
        self._payloads: dict[LinkId, dict[int, str]] = defaultdict(dict)
        self._pending: dict[str, list[_Pending]] = {r: [] for r in RECIPIENTS}
        self._batch_seq = 0
        self.late_deliveries = 0
        #: Per lockstep batch j, each link's (delivered, stale) counts once batch j was
        #: built: the statistics of step k report them as of batch k + 1, as plain lockstep
        #: does, however far ahead the batches are built.
        self._accepted_by_batch: dict[int, dict[LinkId, tuple[int, int]]] = {}
        #: Each link's (delivered, stale) counts so far: the order policy's verdicts.
        self._accepted: dict[LinkId, tuple[int, int]] = {}
        #: Realtime: how long before its due time a message leaves (the config's lead, at
        #: most the run's smallest delay d_min, which no event changes).
        self._lead_ns = min(
            self.config.realtime_lead_ns, int(ctx.scenario.smallest_delay_ms * NS_PER_MS)
        )

    # -- links ----------------------------------------------------------------------------------

    def _link(self, route: Route, suffix: str) -> PacketLink:
        """The link of ``suffix`` (``route`` is its :func:`route_of`), made on first use."""
        direction = route.direction
        link = self.links.get((direction, suffix))
        if link is None:
            scenario = self.ctx.scenario
            link = PacketLink(
                link_params(scenario, direction, suffix),
                link_seed(scenario.seed, direction, suffix),
            )
            self.links[(direction, suffix)] = link
            self._recipients[(direction, suffix)] = route.recipient
        return link

    def on_set(self, changes: dict[str, object]) -> None:
        for (direction, suffix), link in self.links.items():
            link.set_params(link_params(self.ctx.scenario, direction, suffix))

    # -- stepping -------------------------------------------------------------------------------

    def on_grant(self, step: int, t_ns: int, h_ns: int) -> None:
        if step == 0 and self.ctx.scenario.mode == "lockstep":
            # Nothing can be due before d_min >= L·h: the first L batches are empty.
            for j in range(self.ctx.scenario.lookahead_steps):
                for recipient in RECIPIENTS:
                    self._publish_batch(recipient, j, t_ns + j * h_ns, [])

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        end_ns = t_ns + h_ns
        for item in inbox:
            route = route_of(item.key)
            if route is None:
                continue
            link_id = (route.direction, item.key)
            self._link(route, item.key).offer(item.message.seq, item.message.t_ns)
            self._payloads[link_id][item.message.seq] = item.payload.decode()
        for link_id, link in self.links.items():
            payloads = self._payloads[link_id]
            recipient = self._recipients[link_id]
            for tx in link.advance(end_ns):
                payload = payloads.pop(tx.seq, None)
                for old in [s for s in payloads if s < tx.seq]:
                    del payloads[old]  # thinned: older than a sample already sent
                if tx.due_ns is not None and payload is not None:
                    self._pending[recipient].append(
                        _Pending(tx.due_ns, link_id[1], tx.seq, payload, tx, link_id)
                    )
        if self.ctx.scenario.mode == "lockstep":
            self._deliver_lockstep(end_ns, h_ns)
        else:
            self._deliver_now(end_ns)
        period = self.config.stats_period_ns
        if end_ns // period > t_ns // period or end_ns >= self.ctx.scenario.duration_ns:
            self._publish_stats(end_ns)

    def _deliver_lockstep(self, end_ns: int, h_ns: int) -> None:
        """The batches of step j = k + L (this is step k, ending at ``end``): everything due
        in [t_j, t_j + h), and anything due earlier that missed its batch (late, counted)."""
        lookahead = self.ctx.scenario.lookahead_steps
        step_next = end_ns // h_ns + lookahead - 1
        if step_next > self.ctx.scenario.n_steps:
            return  # past the batch of the step after the last (plain lockstep's last one)
        start_ns = step_next * h_ns
        horizon = start_ns + h_ns
        for recipient in RECIPIENTS:
            due: list[_Pending] = []
            later: list[_Pending] = []
            for p in self._pending[recipient]:
                (due if p.due_ns < horizon else later).append(p)
            self._pending[recipient] = later
            items = []
            for p in sorted(due):
                if p.due_ns < start_ns:
                    self.late_deliveries += 1
                    self.ctx.log.warning(
                        "%s seq %d due at %d ns delivered late (step starts %d ns)",
                        p.key,
                        p.seq,
                        p.due_ns,
                        start_ns,
                    )
                delivered, stale = self._accepted.get(p.link, (0, 0))
                if self.links[p.link].accept(p.tx):
                    items.append(Delivery(key=p.key, due_ns=p.due_ns, payload=p.payload))
                    self._accepted[p.link] = (delivered + 1, stale)
                else:
                    self._accepted[p.link] = (delivered, stale + 1)
            self._publish_batch(recipient, step_next, start_ns, items)
        self._accepted_by_batch[step_next] = dict(self._accepted)

    def _deliver_now(self, end_ns: int) -> None:
        """Realtime: each message due by ``end_ns`` plus the lead goes out at once, one
        message a batch."""
        by_ns = end_ns + self._lead_ns
        for recipient in RECIPIENTS:
            due = sorted(p for p in self._pending[recipient] if p.due_ns <= by_ns)
            if not due:
                continue
            self._pending[recipient] = [p for p in self._pending[recipient] if p.due_ns > by_ns]
            for p in due:
                if self.links[p.link].accept(p.tx):
                    item = Delivery(key=p.key, due_ns=p.due_ns, payload=p.payload)
                    self._publish_batch(recipient, end_ns // NS_PER_MS, end_ns, [item])

    def _publish_batch(self, recipient: str, step: int, t_ns: int, items: list[Delivery]) -> None:
        # Lockstep: batch j is counted in step j - 1's report (batch 0 in step 0's), as plain
        # lockstep publishes it then; realtime has no reports.
        count_in = max(0, step - 1) if self.ctx.scenario.mode == "lockstep" else None
        self.ctx.publish(
            keys.to_site(recipient), Batch, count_in, t_ns=t_ns, step=step, items=items
        )

    def _publish_stats(self, t_ns: int) -> None:
        accepted: dict[LinkId, tuple[int, int]] | None = None
        if self.ctx.scenario.mode == "lockstep":
            batch = t_ns // self.ctx.scenario.step_ns  # the batch plain lockstep built last
            accepted = self._accepted_by_batch.get(batch, {})
            for j in [j for j in self._accepted_by_batch if j < batch]:
                del self._accepted_by_batch[j]
        entries = []
        for (direction, suffix), link in sorted(self.links.items()):
            fields = link.stats().to_dict()
            if accepted is not None:
                fields["delivered"], fields["stale"] = accepted.get((direction, suffix), (0, 0))
            hist = fields.pop("delay_histogram")
            entries.append(
                LinkStatsEntry(
                    direction=direction,
                    key=suffix,
                    histogram_lo_ms=hist["lo_ms"],
                    histogram_bin_ms=hist["bin_ms"],
                    histogram=list(hist["counts"]),
                    **fields,
                )
            )
        self.ctx.publish(
            keys.NETWORK_STATS,
            LinkStats,
            t_ns=t_ns,
            links=entries,
            late_deliveries=self.late_deliveries,
        )
