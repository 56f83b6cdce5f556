"""The participant runtime's pieces that need no bus: ticks, the outbox, publication order."""

from __future__ import annotations

import pytest

from sides.bus import keys
from sides.bus.messages import IDENTITY, ArmReference, MasterOut, Telemetry
from sides.network.site import NetworkSite
from sides.realtime import RealtimeClock
from sides.runtime import (
    BlockingWaits,
    Inbound,
    Outbox,
    SiteBus,
    SiteError,
    Ticker,
    ordered,
)
from sides.runtime.lockstep_loop import lack
from sides.runtime.participant import Participant

MS = 1_000_000


def _inbound(due_ns: int, seq: int) -> Inbound:
    arm = ArmReference(wrench=(float(seq), 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)
    msg = MasterOut(t_ns=0, seq=seq, right=arm, left=arm, head=IDENTITY)
    return Inbound("master/out", due_ns, msg, msg.encode())


def test_ticks_apply_each_message_at_the_first_tick_at_or_after_its_due_time() -> None:
    inbox = [_inbound(100 * MS, 0), _inbound(int(100.5 * MS), 1), _inbound(103 * MS, 2)]
    out = list(Ticker(MS)(100 * MS, 5 * MS, inbox))
    assert [t for t, _ in out] == [100 * MS, 101 * MS, 102 * MS, 103 * MS, 104 * MS]
    assert [[m.seq for m in msgs] for _, msgs in out] == [[0], [1], [], [2], []]


def test_ticks_deliver_everything_of_the_step() -> None:
    """A message due after the step's last tick takes effect at the next step's first tick."""
    ticker = Ticker(MS)
    inbox = [_inbound(119 * MS + 999_999, 0)]  # due just before the step ends
    first = [m.seq for _, msgs in ticker(100 * MS, 20 * MS, inbox) for m in msgs]
    assert first == []  # the last tick starts at 119 ms: not yet due…
    second = list(ticker(120 * MS, 20 * MS, [_inbound(121 * MS, 1)]))
    assert [[m.seq for m in msgs] for _, msgs in second[:3]] == [[0], [1], []]  # …but not lost
    inbox = [_inbound(119 * MS, 0)]
    delivered = [m for _, msgs in Ticker(MS)(100 * MS, 20 * MS, inbox) for m in msgs]
    assert [m.seq for m in delivered] == [0]


def test_outbox_numbers_each_key_from_zero() -> None:
    box = Outbox()
    a = box.publish("master/telemetry", Telemetry, t_ns=0, site="master", values={})
    b = box.publish("master/telemetry", Telemetry, t_ns=1, site="master", values={})
    c = box.publish("slave/telemetry", Telemetry, t_ns=1, site="slave", values={})
    assert (a.seq, b.seq, c.seq) == (0, 1, 0)
    assert [s for s, _ in box.take()] == ["master/telemetry", "master/telemetry", "slave/telemetry"]
    assert box.take() == []


def test_control_traffic_is_published_first() -> None:
    box = Outbox()
    box.publish("master/telemetry", Telemetry, t_ns=0, site="master", values={})
    arm = ArmReference(wrench=(0.0,) * 6, gripper=1.0)
    box.publish("master/out", MasterOut, t_ns=0, right=arm, left=arm)
    assert [s for s, _ in ordered(box.take())] == ["master/out", "master/telemetry"]


def test_a_message_counted_in_a_later_step_is_reported_then() -> None:
    """The network publishes a batch steps ahead but counts it in plain lockstep's step."""
    bus = SiteBus("network", keys.KeySpace("run-1"))
    box = Outbox()
    box.publish("net/to_slave", Telemetry, None, t_ns=0, site="n", values={})
    box.publish("net/to_slave", Telemetry, 3, t_ns=0, site="n", values={})
    bus.count(0, box.take_counted())
    assert bus.counts == {0: {"net/to_slave": 1}, 3: {"net/to_slave": 1}}
    box.publish("net/to_slave", Telemetry, 1, t_ns=0, site="n", values={})
    with pytest.raises(SiteError, match="counted in step 1, already reported"):
        bus.count(2, box.take_counted())


def test_blocking_waits_count_one_wait_per_resumption() -> None:
    waits = BlockingWaits()
    assert waits.take()["waits"] == 0.0  # inputs were there: no wait
    waits.ready()
    waits.blocked("batch")
    waits.blocked("grant")  # the first reason counts
    assert waits.waiting
    out = waits.take()
    assert (out["waits"], out["waits_batch"], out["waits_grant"]) == (1.0, 1.0, 0.0)
    assert out["wait_ms"] >= 0.0
    waits.ready()
    assert not waits.waiting


def test_a_missing_input_is_a_wait_only_once_the_queue_is_read() -> None:
    waits = BlockingWaits()
    lack("batch", waits, queued=True)  # the batch may be queued: read it first
    assert not waits.waiting
    lack("batch", waits, queued=False)
    assert waits.waiting and waits.take()["waits_batch"] == 1.0


def test_the_sites_wait_for_whole_windows_and_the_network_routes_step_by_step() -> None:
    """The network is on every site's path: it resumes as soon as its next step can run, so
    the slowest site finds its next window's batches ready (LockstepLoop.window_missing)."""
    assert Participant.resumes_by_window
    assert not NetworkSite.resumes_by_window


def test_realtime_clock_counts_ticks_more_than_a_period_late() -> None:
    clock = RealtimeClock(tick_ns=5 * MS, max_late_ms=20.0, role="slave")
    for late_ms in (0.1, 4.9, 5.1, 30.0, 2.0):
        clock.tick(int(late_ms * MS))
    clock.delivered(-MS)  # on time
    clock.delivered(3 * MS)
    samples: dict[str, list[float]] = {}
    out = clock.take(samples)
    assert out["deadlines_missed"] == 2.0  # 5.1 and 30 ms: more than one 5 ms period late
    assert out["late_ms_max"] == pytest.approx(30.0)
    assert out["delivery_late_ms_max"] == pytest.approx(3.0)
    assert samples["late_ms"] == pytest.approx([0.1, 4.9, 5.1, 30.0, 2.0])
    assert clock.missed_total == 2
    assert clock.take({})["deadlines_missed"] == 0.0  # reset per communication step


def test_the_site_runtime_imports_no_numpy_before_the_thread_pools_are_sized() -> None:
    """``telewalk site`` imports :mod:`sides.runtime` to call ``limit_native_threads`` before
    any module imports numpy (whose BLAS pool is sized at import): the runtime and what it
    imports must stay numpy-free."""
    import subprocess
    import sys

    code = "import sys, sides.runtime; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stdout + out.stderr
