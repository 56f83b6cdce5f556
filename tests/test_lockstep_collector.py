"""Tests of the lockstep bookkeeping of the orchestrator (orchestrator/lockstep.py)."""

from __future__ import annotations

import random

import pytest

from orchestrator.lockstep import Recorded, StepCollector
from sides.bus import keys
from sides.bus.messages import (
    ArmReference,
    Batch,
    Done,
    MasterOut,
    Message,
    Pose,
    SlaveOut,
    Telemetry,
)

SITES = ("master", "slave", "network")
H = 20_000_000


def _rec(suffix: str, msg: Message) -> Recorded:
    return (suffix, msg, msg.encode())


def master_out(seq: int, t_ns: int) -> Recorded:
    arm = ArmReference(wrench=(float(seq), 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)
    return _rec(keys.MASTER_OUT, MasterOut(t_ns=t_ns, seq=seq, right=arm, left=arm))


def slave_out(seq: int, t_ns: int) -> Recorded:
    p = Pose(position=(0.0, 0.0, float(seq)))
    msg = SlaveOut(t_ns=t_ns, seq=seq, right=p, left=p, body=p, master_seq=-1, master_t_ns=-1)
    return _rec(keys.SLAVE_OUT, msg)


def telemetry(site: str, seq: int, t_ns: int) -> Recorded:
    return _rec(keys.telemetry(site), Telemetry(t_ns=t_ns, seq=seq, site=site, values={"x": 1.0}))


def batch(recipient: str, seq: int, step: int) -> Recorded:
    return _rec(keys.to_site(recipient), Batch(t_ns=step * H, seq=seq, step=step))


def done(site: str, k: int, counts: dict[str, int], suffix: str | None = None) -> Recorded:
    msg = Done(t_ns=(k + 1) * H, seq=k, site=site, step=k, counts=dict(sorted(counts.items())))
    return (suffix or keys.done(site), msg, msg.encode())


def step_traffic(k: int, per_step: int = 2) -> tuple[list[Recorded], list[Recorded]]:
    """What the three sites publish in step k: (data messages, done reports)."""
    t = (k + 1) * H
    data: list[Recorded] = []
    for i in range(per_step):
        data.append(master_out(k * per_step + i, t))
        data.append(slave_out(k * per_step + i, t))
    data.append(telemetry("master", k, t))
    data.append(telemetry("slave", k, t))
    data.append(batch("master", k, k + 1))
    data.append(batch("slave", k, k + 1))
    dones = [
        done("master", k, {keys.MASTER_OUT: per_step, "master/telemetry": 1}),
        done("slave", k, {keys.SLAVE_OUT: per_step, "slave/telemetry": 1}),
        done("network", k, {"net/to_master": 1, "net/to_slave": 1}),
    ]
    return data, dones


def feed(c: StepCollector, items: list[Recorded]) -> None:
    for suffix, msg, data in items:
        c.add(suffix, msg, data)


def _ids(records: list[Recorded]) -> list[tuple[str, int]]:
    return [(topic, msg.seq) for topic, msg, _ in records]


def test_complete_only_when_every_done_and_message_arrived() -> None:
    data, dones = step_traffic(0)
    c = StepCollector(SITES)
    assert not c.complete(0)
    assert c.missing(0) == ["done of master", "done of slave", "done of network"]
    everything = data + dones
    for i, (suffix, msg, raw) in enumerate(everything):
        assert not c.complete(0), f"complete after {i} of {len(everything)} messages"
        c.add(suffix, msg, raw)
    assert c.complete(0)
    assert c.missing(0) == []


@pytest.mark.parametrize("seed", range(20))
def test_any_arrival_order_gives_the_same_canonical_take(seed: int) -> None:
    data, dones = step_traffic(0, per_step=3)
    reference = StepCollector(SITES)
    feed(reference, data + dones)
    expected = reference.take(0)

    everything = data + dones
    random.Random(seed).shuffle(everything)
    c = StepCollector(SITES)
    for i, (suffix, msg, raw) in enumerate(everything):
        assert not c.complete(0), f"complete after {i} of {len(everything)} messages"
        c.add(suffix, msg, raw)
    assert c.complete(0)
    taken = c.take(0)
    assert [(t, m, d) for t, m, d in taken] == expected
    assert [d for _, _, d in taken] == [d for _, _, d in expected]


def test_take_is_sorted_by_topic_then_seq_and_includes_dones() -> None:
    data, dones = step_traffic(0, per_step=3)
    c = StepCollector(SITES)
    feed(c, list(reversed(data + dones)))
    taken = c.take(0)
    ids = _ids(taken)
    assert ids == sorted(ids)
    assert len(taken) == len(data) + len(dones)
    assert sorted(ids) == sorted(_ids(data + dones))
    done_topics = [t for t, m, _ in taken if isinstance(m, Done)]
    assert done_topics == ["clock/done/master", "clock/done/network", "clock/done/slave"]
    # the recorded bytes are the ones received
    by_id = {(t, m.seq): d for t, m, d in data + dones}
    assert all(d == by_id[(t, m.seq)] for t, m, d in taken)
    assert c.unaccounted() == 0


def test_missing_names_what_is_missing() -> None:
    data, dones = step_traffic(0, per_step=3)
    c = StepCollector(SITES)
    feed(c, dones[:2])  # master and slave reported, the network not yet
    missing = c.missing(0)
    assert "done of network" in missing
    assert "done of master" not in missing
    assert "3 of 3 messages on master/out" in missing
    assert "3 of 3 messages on slave/out" in missing
    assert "1 of 1 messages on master/telemetry" in missing
    feed(c, [r for r in data if r[0] == keys.MASTER_OUT][:2])
    missing = c.missing(0)
    assert "1 of 3 messages on master/out" in missing
    feed(c, data)
    assert c.missing(0) == ["done of network"]
    feed(c, dones[2:])
    assert c.missing(0) == []


def test_messages_before_their_done_are_held() -> None:
    data, dones = step_traffic(0)
    c = StepCollector(SITES)
    feed(c, data)
    assert c.unaccounted() == len(data)
    assert not c.complete(0)
    feed(c, dones)
    assert c.complete(0)
    c.take(0)
    assert c.unaccounted() == 0


def test_duplicate_messages_are_refused_and_counted() -> None:
    data, dones = step_traffic(0)
    c = StepCollector(SITES)
    feed(c, data)
    feed(c, data[:3])  # repeated sequence numbers
    assert sum(c.refused.values()) == 3
    assert c.refused[keys.MASTER_OUT] == 2
    assert c.refused[keys.SLAVE_OUT] == 1
    feed(c, dones)
    taken = c.take(0)
    assert len(taken) == len(data) + len(dones)
    # a repeat of a message already taken is refused too (seq below what was consumed)
    feed(c, data[:1])
    assert c.refused[keys.MASTER_OUT] == 3
    assert c.unaccounted() == 0


def test_a_duplicate_keeps_the_first_copy() -> None:
    c = StepCollector(SITES)
    first = master_out(0, H)
    other = (first[0], first[1], b"a different copy")
    c.add(*first)
    c.add(*other)
    feed(c, [done("master", 0, {keys.MASTER_OUT: 1}), done("slave", 0, {})])
    feed(c, [done("network", 0, {})])
    taken = c.take(0)
    assert [d for t, _, d in taken if t == keys.MASTER_OUT] == [first[2]]


@pytest.mark.parametrize(
    ("site", "suffix"),
    [
        ("master", "clock/done/slave"),  # a done naming another site than its key
        ("master", "master/out"),
        ("stranger", "clock/done/stranger"),  # a site that is not part of the run
    ],
)
def test_done_on_a_wrong_key_is_refused(site: str, suffix: str) -> None:
    c = StepCollector(SITES)
    c.add(*done(site, 0, {}, suffix=suffix))
    assert c.refused[suffix] == 1
    assert c.done_sites(0) == []
    assert "done of master" in c.missing(0)


def test_duplicate_done_is_refused_and_counted() -> None:
    c = StepCollector(SITES)
    c.add(*done("master", 0, {}))
    c.add(*done("master", 0, {}))
    assert c.refused[keys.done("master")] == 1


def test_done_sites() -> None:
    _, dones = step_traffic(0)
    c = StepCollector(SITES)
    feed(c, [dones[2], dones[0]])
    assert c.done_sites(0) == ["master", "network"]
    assert c.done_sites(1) == []


def test_counts_accumulate_across_steps() -> None:
    c = StepCollector(SITES)
    n_steps = 6
    per_step = 3
    all_steps = [step_traffic(k, per_step) for k in range(n_steps)]
    rng = random.Random(1)
    for k, (data, dones) in enumerate(all_steps):
        items = data + dones
        rng.shuffle(items)
        feed(c, items)
        assert c.complete(k)
        taken = c.take(k)
        mo = [m.seq for t, m, _ in taken if t == keys.MASTER_OUT]
        assert mo == list(range(k * per_step, (k + 1) * per_step))
        so = [m.seq for t, m, _ in taken if t == keys.SLAVE_OUT]
        assert so == list(range(k * per_step, (k + 1) * per_step))
        assert [m.seq for t, m, _ in taken if t == "net/to_slave"] == [k]
        assert len(taken) == len(data) + len(dones)
    assert c.unaccounted() == 0
    assert not c.refused


def test_next_steps_messages_are_not_taken_with_this_step() -> None:
    c = StepCollector(SITES)
    d0, dn0 = step_traffic(0)
    d1, dn1 = step_traffic(1)
    # step 1's messages (say from a fast site) arrive before step 0 is taken
    feed(c, d0 + d1 + dn0)
    assert c.complete(0)
    assert not c.complete(1)
    taken = c.take(0)
    assert sorted(_ids(taken)) == sorted(_ids(d0 + dn0))
    assert c.unaccounted() == len(d1)
    feed(c, dn1)
    assert c.complete(1)
    assert sorted(_ids(c.take(1))) == sorted(_ids(d1 + dn1))
    assert c.unaccounted() == 0


def test_a_step_counts_a_message_it_has_not_got_yet() -> None:
    c = StepCollector(SITES)
    data, dones = step_traffic(0, per_step=2)
    # seq 1 of master/out is lost in transit; seq 0 and a later one (seq 2) arrive
    feed(c, [r for r in data if not (r[0] == keys.MASTER_OUT and r[1].seq == 1)])
    feed(c, [master_out(2, 2 * H)])
    feed(c, dones)
    assert not c.complete(0)
    assert c.missing(0) == ["1 of 2 messages on master/out"]


def test_unaccounted_counts_what_no_done_claimed() -> None:
    c = StepCollector(SITES)
    data, dones = step_traffic(0)
    feed(c, data + dones)
    extra = [master_out(100, H), telemetry("slave", 50, H), slave_out(2, H)]
    feed(c, extra)
    c.take(0)
    assert c.unaccounted() == len(extra)


def test_take_available_takes_what_arrived_of_an_incomplete_step() -> None:
    """A failed run: step 0 lacks one message and the network's report."""
    c = StepCollector(SITES)
    d0, dn0 = step_traffic(0, per_step=2)
    lost = (keys.MASTER_OUT, 1)
    arrived = [r for r in d0 if (r[0], r[1].seq) != lost]
    feed(c, arrived + dn0[:2])
    assert not c.complete(0)
    taken = c.take_available(0)
    network_counted = {keys.to_site("master"), keys.to_site("slave")}
    expected = [r for r in arrived if r[0] not in network_counted] + dn0[:2]
    assert sorted(_ids(taken)) == sorted(_ids(expected))
    assert _ids(taken) == sorted(_ids(taken))
    # the batches the missing network report would have counted are left over
    leftovers = c.take_leftovers()
    assert sorted(_ids(leftovers)) == sorted(_ids([r for r in arrived if r[0] in network_counted]))
    assert c.unaccounted() == 0


def test_a_failed_run_records_everything_that_arrived_exactly_once() -> None:
    c = StepCollector(SITES)
    everything: list[Recorded] = []
    for k in range(4):
        data, dones = step_traffic(k)
        if k == 2:  # the network dies in step 2: its batches and report never come
            data = [r for r in data if not r[0].startswith("net/")]
            dones = dones[:2]
        if k == 3:
            data, dones = [r for r in data if r[0] == keys.MASTER_OUT], []
        everything += data + dones
    random.Random(7).shuffle(everything)
    feed(c, everything)
    recorded = [r for k in range(4) for r in c.take_available(k)] + c.take_leftovers()
    assert sorted(_ids(recorded)) == sorted(_ids(everything))


def test_take_leftovers_includes_reports_of_steps_never_taken() -> None:
    c = StepCollector(SITES)
    data, dones = step_traffic(3)
    feed(c, data + dones[:1])
    leftovers = c.take_leftovers()
    assert sorted(_ids(leftovers)) == sorted(_ids(data + dones[:1]))
    assert c.take_leftovers() == []
