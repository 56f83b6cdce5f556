"""Tests of the network site (sides/network/site.py), driven directly as the runtime does it
in lockstep mode: on_grant(k), then step(k) with the step-k output of the two sites."""

from __future__ import annotations

import base64
import logging
from collections import Counter
from collections.abc import Callable
from typing import Any

import pytest

from sides.bus import keys
from sides.bus.messages import (
    ArmReference,
    Batch,
    CameraFrame,
    Decoder,
    Delivery,
    LinkStats,
    MasterOut,
    Message,
    Pose,
    SlaveOut,
    Telemetry,
)
from sides.network.site import NetworkSite
from sides.runtime import Inbound, Outbox, SiteContext
from sides.scenario import Scenario

from .conftest import example_scenario

MS = 1_000_000
S = 1_000_000_000


def make_scenario(changes: dict[str, Any] | None = None, **top: Any) -> Scenario:
    """The 1-DOF example with dotted-path ``changes``, without its events, 60 s long."""
    return example_scenario(changes, **{"events": [], "duration_s": 60, **top})


def link(delay: float = 140, jitter: float = 2, loss: float = 0.0) -> dict[str, float]:
    return {"delay_ms": delay, "jitter_ms": jitter, "loss": loss, "burst_length": 1.0}


def lossless(**extra: Any) -> Scenario:
    return make_scenario(
        {"network.master_to_slave": link(), "network.slave_to_master": link(), **extra}
    )


def master_out(seq: int, t_ns: int) -> MasterOut:
    arm = ArmReference(wrench=(seq * 1e-3, 0.1, 0.0, 0.0, 0.0, 1.0 / 3.0), gripper=0.5)
    return MasterOut(t_ns=t_ns, seq=seq, right=arm, left=arm)


def slave_out(seq: int, t_ns: int) -> SlaveOut:
    return SlaveOut(
        t_ns=t_ns,
        seq=seq,
        right=Pose(position=(seq * 1e-3, 0.0, 1.0)),
        left=Pose(position=(0.0, 0.2, 1.0)),
        body=Pose(position=(0.0, 0.0, 0.75)),
        master_seq=seq - 1,
        master_t_ns=-1 if seq == 0 else max(0, t_ns - 140 * MS),
    )


def decode(item: Delivery) -> Message:
    """The message a delivery carries, validated as the receiving site does."""
    msg = Decoder().decode(item.key, item.payload)
    assert msg is not None, item
    return msg


Traffic = Callable[[int, int, int], list[tuple[str, Message]]]


def one_each(k: int, t_ns: int, h_ns: int) -> list[tuple[str, Message]]:
    """What the two sites publish in step k: one master/out and one slave/out at t + h."""
    return [
        (keys.MASTER_OUT, master_out(k, t_ns + h_ns)),
        (keys.SLAVE_OUT, slave_out(k, t_ns + h_ns)),
    ]


class Harness:
    """A network site stepped like the runtime steps it, recording what it publishes."""

    def __init__(self, scenario: Scenario, traffic: Traffic = one_each) -> None:
        self.ctx = SiteContext(
            role="network",
            scenario=scenario,
            outbox=Outbox(),
            log=logging.getLogger("test.network"),
        )
        self.site = NetworkSite(self.ctx)
        self.traffic = traffic
        self.h = scenario.step_ns
        self.k = 0
        self.batches: dict[str, list[Batch]] = {"master": [], "slave": []}
        self.stats: list[tuple[int, LinkStats]] = []  # (step, stats)
        self.sent: dict[tuple[str, int], bytes] = {}  # (key, seq) -> payload offered
        self.delivered_by_step: list[Counter[str]] = []

    def _collect(self) -> None:
        for suffix, msg in self.ctx.outbox.take():
            if isinstance(msg, Batch):
                recipient = suffix.removeprefix("net/to_")
                assert suffix == keys.to_site(recipient)
                self.batches[recipient].append(msg)
            elif isinstance(msg, LinkStats):
                assert suffix == keys.NETWORK_STATS
                self.stats.append((self.k, msg))
            else:  # pragma: no cover - the network publishes nothing else
                raise AssertionError(f"unexpected {type(msg).__name__} on {suffix}")

    def run(self, n_steps: int) -> None:
        for _ in range(n_steps):
            k, h = self.k, self.h
            t = k * h
            self.site.on_grant(k, t, h)
            self._collect()
            inbox = []
            for key, msg in self.traffic(k, t, h):
                data = msg.encode()
                self.sent[(key, msg.seq)] = data
                inbox.append(Inbound(key, msg.t_ns, msg, data))
            inbox.sort(key=lambda m: (m.due_ns, m.key, m.message.seq))
            before = {r: len(b) for r, b in self.batches.items()}
            self.site.step(t, h, inbox)
            self._collect()
            counts: Counter[str] = Counter()
            for recipient, batches in self.batches.items():
                for b in batches[before[recipient] :]:
                    counts.update(item.key for item in b.items)
            self.delivered_by_step.append(counts)
            self.k += 1

    def delivered_up_to_batch(self, key: str, step: int) -> int:
        """Deliveries of ``key`` in the batches of steps <= ``step`` (both recipients)."""
        return sum(
            1
            for batches in self.batches.values()
            for b in batches
            if b.step <= step
            for item in b.items
            if item.key == key
        )

    def items(self, recipient: str) -> list[tuple[int, Delivery]]:
        """(batch step, delivery) of everything delivered to ``recipient``."""
        return [(b.step, item) for b in self.batches[recipient] for item in b.items]

    def delivered_seqs(self, recipient: str, key: str) -> list[int]:
        return [decode(item).seq for _, item in self.items(recipient) if item.key == key]


# -- batches --------------------------------------------------------------------------------------


@pytest.mark.parametrize("lookahead", [False, True])
def test_the_first_lookahead_batches_are_empty_for_both_recipients(lookahead: bool) -> None:
    hx = Harness(lossless(lookahead=lookahead))
    steps = hx.ctx.scenario.lookahead_steps
    assert steps == (6 if lookahead else 1)  # floor((140 - 3·2) / 20)
    hx.site.on_grant(0, 0, hx.h)
    hx._collect()
    for recipient in ("master", "slave"):
        assert len(hx.batches[recipient]) == steps
        for j, b in enumerate(hx.batches[recipient]):
            assert (b.step, b.t_ns, b.seq, b.items) == (j, j * hx.h, j, [])


@pytest.mark.parametrize("lookahead", [False, True])
def test_one_batch_per_recipient_per_step(lookahead: bool) -> None:
    hx = Harness(lossless(lookahead=lookahead))
    n = 50
    ahead = hx.ctx.scenario.lookahead_steps
    hx.run(n)
    for recipient in ("master", "slave"):
        batches = hx.batches[recipient]
        assert [b.step for b in batches] == list(range(n + ahead))
        assert [b.seq for b in batches] == list(range(n + ahead))
        assert [b.t_ns for b in batches] == [s * hx.h for s in range(n + ahead)]
        # sample 0 is taken at 20 ms, so nothing is due before 154 ms: steps 0..6 are empty
        assert all(not b.items for b in batches[:7])
        assert sum(len(b.items) for b in batches) >= n - 8


def test_every_delivery_is_due_inside_its_batch_step() -> None:
    hx = Harness(lossless())
    n = 400
    hx.run(n)
    h = hx.h
    total = 0
    for recipient in ("master", "slave"):
        for b in hx.batches[recipient]:
            dues = [item.due_ns for item in b.items]
            assert dues == sorted(dues)
            for due in dues:
                assert b.step * h <= due < (b.step + 1) * h, (recipient, b.step, due)
            total += len(dues)
    assert total > 2 * (n - 10)
    # the delays themselves are the scenario's: 140 ms ± 3·2 ms, and they do vary
    delays = []
    for recipient, key in (("slave", keys.MASTER_OUT), ("master", keys.SLAVE_OUT)):
        for _, item in hx.items(recipient):
            assert item.key == key
            t_sample = decode(item).t_ns
            delays.append(item.due_ns - t_sample)
    assert all(134 * MS <= d <= 146 * MS for d in delays)
    assert len(set(delays)) > 100
    mean = sum(delays) / len(delays)
    assert abs(mean - 140 * MS) < 0.5 * MS
    assert hx.stats[-1][1].late_deliveries == 0


def test_payloads_are_delivered_byte_for_byte() -> None:
    hx = Harness(lossless())
    hx.run(100)
    n = 0
    for recipient in ("master", "slave"):
        for _, item in hx.items(recipient):
            seq = decode(item).seq
            assert item.payload.encode() == hx.sent[(item.key, seq)]
            n += 1
    assert n > 150


def camera_traffic(k: int, t_ns: int, h_ns: int) -> list[tuple[str, Message]]:
    out = one_each(k, t_ns, h_ns)
    out.append((keys.telemetry("master"), Telemetry(t_ns=t_ns + h_ns, seq=k, site="master")))
    if k % 10 == 0:
        frame = CameraFrame(
            t_ns=t_ns + h_ns,
            seq=k // 10,
            side="left",
            width=320,
            height=240,
            data=base64.b64encode(b"jpeg").decode(),
        )
        out.append((keys.camera("left"), frame))
    return out


def test_routing_master_out_to_slave_and_slave_out_to_master() -> None:
    hx = Harness(lossless(), traffic=camera_traffic)
    hx.run(200)
    to_slave = Counter(item.key for _, item in hx.items("slave"))
    to_master = Counter(item.key for _, item in hx.items("master"))
    assert set(to_slave) == {keys.MASTER_OUT}
    assert set(to_master) == {keys.SLAVE_OUT, keys.camera("left")}
    assert to_slave[keys.MASTER_OUT] > 180
    assert to_master[keys.SLAVE_OUT] > 180
    assert to_master[keys.camera("left")] >= 18
    # a key that does not cross the link is never delivered and gets no link
    assert all(suffix != keys.telemetry("master") for _, suffix in hx.site.links)
    assert set(hx.site.links) == {
        ("master_to_slave", keys.MASTER_OUT),
        ("slave_to_master", keys.SLAVE_OUT),
        ("slave_to_master", keys.camera("left")),
    }


# -- loss -----------------------------------------------------------------------------------------


def test_without_loss_every_sample_is_delivered_exactly_once() -> None:
    hx = Harness(lossless())
    n = 300
    hx.run(n)
    for recipient, key in (("slave", keys.MASTER_OUT), ("master", keys.SLAVE_OUT)):
        seqs = hx.delivered_seqs(recipient, key)
        assert len(seqs) == len(set(seqs)), "a sample was delivered twice"
        assert seqs == sorted(seqs)
        # sample j is taken at (j+1)·h and due by (j+1)·h + 146 ms: all of those up to the
        # last batch (step n, up to (n+1)·h) are there, later ones are still in flight
        assert set(range(n - 7)) <= set(seqs) <= set(range(n))
    stats = hx.stats[-1][1]
    assert all(e.lost == 0 and e.stale == 0 and e.thinned == 0 for e in stats.links)


def lost_fraction(hx: Harness, recipient: str, key: str, seqs: range) -> float:
    delivered = set(hx.delivered_seqs(recipient, key))
    return sum(1 for s in seqs if s not in delivered) / len(seqs)


def test_loss_of_twenty_percent() -> None:
    sc = make_scenario(
        {"network.master_to_slave": link(loss=0.2), "network.slave_to_master": link(loss=0.2)}
    )
    hx = Harness(sc)
    n = 2500
    hx.run(n + 10)
    sigma = (0.2 * 0.8 / n) ** 0.5
    for recipient, key in (("slave", keys.MASTER_OUT), ("master", keys.SLAVE_OUT)):
        seqs = hx.delivered_seqs(recipient, key)
        assert len(seqs) == len(set(seqs))
        frac = lost_fraction(hx, recipient, key, range(n))
        assert abs(frac - 0.2) < 4 * sigma, (key, frac)


def test_an_event_changes_the_loss_measured_after_it() -> None:
    hx = Harness(lossless(duration_s=100))  # the 3010 steps below fit in the run
    n = 1500
    hx.run(n)
    # as the runtime applies a grant's events: new scenario, on_set, then the step
    changes = {"network.master_to_slave.loss": 0.5}
    hx.ctx.scenario = hx.ctx.scenario.apply_set(changes)
    hx.site.on_set(changes)
    hx.run(n + 10)
    before, after = range(n), range(n, 2 * n)
    assert lost_fraction(hx, "slave", keys.MASTER_OUT, before) == 0.0
    frac = lost_fraction(hx, "slave", keys.MASTER_OUT, after)
    assert abs(frac - 0.5) < 4 * (0.25 / n) ** 0.5, frac
    # the other direction keeps its parameters
    assert lost_fraction(hx, "master", keys.SLAVE_OUT, range(2 * n)) == 0.0


def test_a_link_created_after_an_event_uses_the_new_values() -> None:
    hx = Harness(lossless(), traffic=lambda k, t, h: [one_each(k, t, h)[1]])  # slave/out only
    hx.run(10)
    changes = {"network.master_to_slave.loss": 0.5}
    hx.ctx.scenario = hx.ctx.scenario.apply_set(changes)
    hx.site.on_set(changes)
    hx.traffic = one_each
    n = 1000
    hx.run(n + 10)
    delivered = set(hx.delivered_seqs("slave", keys.MASTER_OUT))
    frac = sum(1 for s in range(10, 10 + n) if s not in delivered) / n
    assert abs(frac - 0.5) < 4 * (0.25 / n) ** 0.5, frac


# -- thinning -------------------------------------------------------------------------------------


def two_per_step(k: int, t_ns: int, h_ns: int) -> list[tuple[str, Message]]:
    half = h_ns // 2
    return [
        (keys.MASTER_OUT, master_out(2 * k, t_ns + half)),
        (keys.MASTER_OUT, master_out(2 * k + 1, t_ns + h_ns)),
    ]


def test_rate_thinning_sends_the_newest_sample_of_each_tick() -> None:
    hx = Harness(lossless(), traffic=two_per_step)
    n = 100
    hx.run(n)
    seqs = hx.delivered_seqs("slave", keys.MASTER_OUT)
    assert seqs, "nothing delivered"
    assert all(s % 2 == 1 for s in seqs)  # the sample at the 50 Hz tick, not the one before
    assert set(range(1, 2 * (n - 7), 2)) <= set(seqs)
    entry = next(e for e in hx.stats[-1][1].links if e.key == keys.MASTER_OUT)
    assert entry.offered == 2 * n
    assert entry.thinned == n
    assert entry.sent == n
    # payloads of thinned samples are not kept
    assert len(hx.site._payloads[("master_to_slave", keys.MASTER_OUT)]) == 0


# -- statistics -----------------------------------------------------------------------------------


def test_link_stats_every_second_agree_with_deliveries() -> None:
    sc = make_scenario(
        {"network.master_to_slave": link(loss=0.1), "network.slave_to_master": link(loss=0.0)}
    )
    hx = Harness(sc)
    n = 150  # 3 s
    hx.run(n)
    assert [s.t_ns for _, s in hx.stats] == [1 * S, 2 * S, 3 * S]
    assert [k for k, _ in hx.stats] == [49, 99, 149]
    for k, stats in hx.stats:
        assert stats.late_deliveries == 0
        entries = {(e.direction, e.key): e for e in stats.links}
        assert set(entries) == {
            ("master_to_slave", keys.MASTER_OUT),
            ("slave_to_master", keys.SLAVE_OUT),
        }
        for (direction, key), e in entries.items():
            # as of the batch of step k + 1, the last one plain lockstep has built by then
            assert e.delivered == hx.delivered_up_to_batch(key, k + 1), (direction, k)
            assert e.offered == k + 1
            assert e.sent == k + 1
            assert e.thinned == 0
            assert e.stale == 0
            in_flight = e.sent - e.lost - e.delivered
            assert 0 <= in_flight <= 8  # up to 146 ms of 50 Hz samples still on the way
            assert sum(e.histogram) == e.sent
            assert e.delay_mean_ms is not None and abs(e.delay_mean_ms - 140) < 1.5
        assert entries[("slave_to_master", keys.SLAVE_OUT)].lost == 0
    assert entries[("master_to_slave", keys.MASTER_OUT)].lost > 0


def test_link_stats_at_the_end_of_the_run() -> None:
    sc = lossless(duration_s=0.5)
    hx = Harness(sc)
    hx.run(25)
    assert [s.t_ns for _, s in hx.stats] == [500 * MS]


def test_link_stats_every_second_with_a_step_that_does_not_divide_it() -> None:
    hx = Harness(lossless(step_ms=30))
    hx.run(100)  # 3 s
    times = [s.t_ns for _, s in hx.stats]
    assert len(times) == 3
    for i, t in enumerate(times, start=1):
        assert i * S <= t < i * S + hx.h


# -- determinism ----------------------------------------------------------------------------------


def lossy(seed: int) -> Scenario:
    return make_scenario(
        {
            "seed": seed,
            "network.master_to_slave": link(jitter=5, loss=0.2),
            "network.slave_to_master": link(jitter=5, loss=0.2),
        }
    )


def batch_bytes(hx: Harness) -> dict[str, list[bytes]]:
    return {r: [b.encode() for b in bs] for r, bs in hx.batches.items()}


def test_same_seed_same_batches_other_seed_other_pattern() -> None:
    n = 300
    a, b, c = Harness(lossy(7)), Harness(lossy(7)), Harness(lossy(8))
    for hx in (a, b, c):
        hx.run(n)
    assert batch_bytes(a) == batch_bytes(b)
    assert [s.encode() for _, s in a.stats] == [s.encode() for _, s in b.stats]
    for recipient, key in (("slave", keys.MASTER_OUT), ("master", keys.SLAVE_OUT)):
        assert a.delivered_seqs(recipient, key) != c.delivered_seqs(recipient, key)
        dues_a = [item.due_ns for _, item in a.items(recipient)]
        dues_c = [item.due_ns for _, item in c.items(recipient)]
        assert dues_a != dues_c
    assert batch_bytes(a) != batch_bytes(c)


def test_the_two_directions_draw_independently() -> None:
    hx = Harness(lossy(3))
    hx.run(300)
    lost_m2s = set(range(290)) - set(hx.delivered_seqs("slave", keys.MASTER_OUT))
    lost_s2m = set(range(290)) - set(hx.delivered_seqs("master", keys.SLAVE_OUT))
    assert lost_m2s and lost_s2m
    assert lost_m2s != lost_s2m


# -- lookahead ------------------------------------------------------------------------------------

#: The link changes mid-run: the delay shortened (d_min 134 → 69 ms, so L = 3), jitter, loss.
LINK_EVENTS = [
    {"t": 1.0, "set": {"network.master_to_slave.delay_ms": 75.0}},
    {
        "t": 1.5,
        "set": {"network.slave_to_master.jitter_ms": 8.0, "network.slave_to_master.loss": 0.2},
    },
    {
        "t": 2.2,
        "set": {"network.master_to_slave.delay_ms": 200.0, "network.master_to_slave.loss": 0.1},
    },
]


def _run_with_events(lookahead: bool, n: int) -> Harness:
    sc = make_scenario(
        {"network.master_to_slave": link(), "network.slave_to_master": link()},
        events=LINK_EVENTS,
        duration_s=n * 0.02,
        lookahead=lookahead,
    )
    hx = Harness(sc)
    for _ in range(n):  # as the runtime applies a grant's events: set, on_set, then the step
        for event in sc.events_in_step(hx.k):
            hx.ctx.scenario = hx.ctx.scenario.apply_set(event.set)
            hx.site.on_set(event.set)
        hx.run(1)
    return hx


def test_lookahead_is_the_smallest_delay_over_the_run_in_steps() -> None:
    assert _run_with_events(True, 150).ctx.scenario.lookahead_steps == 3  # floor(69 / 20)
    assert _run_with_events(False, 150).ctx.scenario.lookahead_steps == 1


def test_lookahead_builds_the_same_batches_and_statistics_as_plain_lockstep() -> None:
    """Batches built L steps ahead hold exactly what plain lockstep delivers, step by step,
    and the statistics of each second are the same, while the link changes mid-run."""
    n = 200
    plain, ahead = _run_with_events(False, n), _run_with_events(True, n)
    for recipient in ("master", "slave"):
        assert plain.batches[recipient] == ahead.batches[recipient]
        assert sum(len(b.items) for b in plain.batches[recipient]) > n / 2
    assert [s for _, s in plain.stats] == [s for _, s in ahead.stats]
    assert ahead.stats[-1][1].late_deliveries == 0


def test_an_event_that_lengthens_the_delay_keeps_the_runs_lookahead() -> None:
    """d_min is the whole run's: after an event that raises the delay, the state it makes
    still has the lookahead of the run as loaded (else the network would skip batches)."""
    sc = make_scenario(
        {"network.master_to_slave": link(), "network.slave_to_master": link()},
        events=[{"t": 1.0, "set": {"network.master_to_slave.delay_ms": 300.0}}],
        duration_s=3,
    )
    later = sc.apply_set(sc.events[0].set)
    assert sc.smallest_delay_ms == later.smallest_delay_ms == 134.0
    assert later.lookahead_steps == sc.lookahead_steps == 6


# -- realtime ------------------------------------------------------------------------------------


def test_realtime_sends_each_message_the_lead_ahead_of_its_due_time() -> None:
    """Realtime, 1 ms ticks: a message leaves in the tick that ends ``realtime_lead_ns``
    (or d_min, when shorter) before it is due, not earlier, stamped with its due time."""
    scenario = lossless(mode="realtime")
    ctx = SiteContext(
        role="network", scenario=scenario, outbox=Outbox(), log=logging.getLogger("test.rt")
    )
    site = NetworkSite(ctx)
    lead_ns = min(site.config.realtime_lead_ns, int(scenario.smallest_delay_ms * MS))
    assert lead_ns > 0
    tick = site.config.realtime_step_ns
    sent_at: dict[int, tuple[int, int]] = {}  # seq -> (end of the sending tick, due)
    for k in range(400):
        t = k * tick
        inbox = []
        if k % 20 == 0:
            msg = master_out(k // 20, t)
            inbox.append(Inbound(keys.MASTER_OUT, msg.t_ns, msg, msg.encode()))
        site.step(t, tick, inbox)
        for _suffix, out in ctx.outbox.take():
            if isinstance(out, Batch):
                for item in out.items:
                    sent_at[decode(item).seq] = (t + tick, item.due_ns)
    assert len(sent_at) >= 10
    for end_ns, due_ns in sent_at.values():
        assert due_ns - end_ns <= lead_ns  # not earlier than the lead
        assert due_ns - (end_ns - tick) > lead_ns  # and not a tick later than it
    assert all(due_ns - end_ns >= lead_ns - tick for end_ns, due_ns in sent_at.values())
