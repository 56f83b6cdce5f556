"""Tests of the packet link model (sides/network/link.py)."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from sides.network.link import (
    LinkParams,
    LinkStats,
    PacketLink,
    Transmission,
    link_seed,
)
from sides.units import NS_PER_MS

N_SAMPLES = 10_000
N_SIGMA = 4.0
TRUNC = 3.0

# link_seed(1, "master_to_slave", "master/out").generate_state(1)[0], computed once.
KNOWN_LINK_SEED_STATE = 4049518347


def run_one_per_tick(
    link: PacketLink, rate_hz: float, n: int, start: int = 0
) -> list[Transmission]:
    """Offer one sample per tick (sampled exactly at the tick) and advance to it."""
    period = round(1e9 / rate_hz)
    out: list[Transmission] = []
    for i in range(start, start + n):
        t = i * period
        link.offer(i, t)
        out.extend(link.advance(t))
    return out


def truncated_moments(sigma: float, a: float = TRUNC) -> tuple[float, float]:
    """Variance and 4th central moment of N(0, sigma²) truncated at ±a·sigma."""
    phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    z = math.erf(a / math.sqrt(2))  # 2Φ(a) − 1
    m2 = 1 - 2 * a * phi / z
    m4 = 3 - (2 * a**3 * phi + 6 * a * phi) / z
    return sigma**2 * m2, sigma**4 * m4


def gilbert_qr(p: float, burst: float) -> tuple[float, float]:
    r = 1.0 / burst
    return p * r / (1 - p), r


def lag1_autocorr(x: np.ndarray) -> float:
    d = x - x.mean()
    return float(np.dot(d[:-1], d[1:]) / np.dot(d, d))


# --- statistics --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("delay", "jitter", "loss", "burst", "seed"),
    [
        (140.0, 2.0, 0.005, 1.0, 11),
        (140.0, 2.0, 0.05, 4.0, 12),
        (140.0, 2.0, 0.3, 4.0, 13),  # high loss: separates q = p·r/(1−p) from a wrong q
    ],
)
def test_delay_jitter_loss_statistics(delay, jitter, loss, burst, seed):
    params = LinkParams(rate_hz=50, delay_ms=delay, jitter_ms=jitter, loss=loss, burst_length=burst)
    link = PacketLink(params, seed)
    txs = run_one_per_tick(link, 50, N_SAMPLES)
    assert len(txs) == N_SAMPLES
    n = len(txs)

    # delays are recorded by the link for every sent packet; check its stats against
    # our own measurement from the delivered ones and against the analytic values
    st = link.stats()
    assert st.sent == n and st.offered == n and st.thinned == 0 and st.late == 0
    var, m4 = truncated_moments(jitter)
    std = math.sqrt(var)
    se_mean = std / math.sqrt(n)
    se_std = math.sqrt(m4 - var * var) / (2 * std * math.sqrt(n))
    assert abs(st.delay_mean_ms - delay) < N_SIGMA * se_mean
    assert abs(st.delay_std_ms - std) < N_SIGMA * se_std

    arrived = np.array([(t.due_ns - t.t_send_ns) / NS_PER_MS for t in txs if t.due_ns is not None])
    n_arr = arrived.size
    assert abs(arrived.mean() - delay) < N_SIGMA * std / math.sqrt(n_arr)

    lost = np.array([t.due_ns is None for t in txs], dtype=float)
    assert st.lost == int(lost.sum())
    if burst <= 1 / (1 - loss):
        inflation = 1.0
    else:
        q, r = gilbert_qr(loss, burst)
        rho = 1 - q - r
        inflation = (1 + rho) / (1 - rho)
    se_loss = math.sqrt(loss * (1 - loss) * inflation / n)
    assert abs(lost.mean() - loss) < N_SIGMA * se_loss

    hist = st.delay_histogram
    assert hist.lo_ms == math.floor(delay - 3 * jitter)
    assert hist.bin_ms == 1.0
    assert len(hist.counts) == math.ceil(delay + 3 * jitter) - math.floor(delay - 3 * jitter)
    assert sum(hist.counts) == n


def test_bursts_mean_length():
    p, burst = 0.05, 4.0
    link = PacketLink(LinkParams(50, 140, 2, p, burst), 21)
    txs = run_one_per_tick(link, 50, N_SAMPLES)
    lost = [t.due_ns is None for t in txs]
    # maximal runs of consecutive losses, measured here independently of the link
    runs: list[int] = []
    k = 0
    for x in [*lost, False]:
        if x:
            k += 1
        elif k:
            runs.append(k)
            k = 0
    st = link.stats()
    assert st.loss_bursts == len(runs)
    assert st.mean_burst_length == pytest.approx(sum(runs) / len(runs))
    assert len(runs) >= 100
    sigma = math.sqrt(burst * (burst - 1) / len(runs))
    assert abs(st.mean_burst_length - burst) < N_SIGMA * sigma


def test_independent_losses_uncorrelated_and_bursty_correlated():
    p = 0.05
    ind = PacketLink(LinkParams(50, 140, 2, p, 1.0), 31)
    x = np.array([t.due_ns is None for t in run_one_per_tick(ind, 50, N_SAMPLES)], dtype=float)
    assert abs(lag1_autocorr(x)) < 4 / math.sqrt(x.size)

    # the same check fails for the bursty chain, whose lag-1 autocorrelation is 1 − q − r
    bursty = PacketLink(LinkParams(50, 140, 2, p, 4.0), 31)
    y = np.array([t.due_ns is None for t in run_one_per_tick(bursty, 50, N_SAMPLES)], dtype=float)
    q, r = gilbert_qr(p, 4.0)
    assert abs(lag1_autocorr(y)) > 4 / math.sqrt(y.size)
    assert lag1_autocorr(y) == pytest.approx(1 - q - r, abs=0.1)


def test_independent_mean_burst_length_is_bernoulli():
    p = 0.2
    link = PacketLink(LinkParams(50, 140, 2, p, 1.0), 32)
    run_one_per_tick(link, 50, N_SAMPLES)
    st = link.stats()
    expected = 1 / (1 - p)
    sigma = math.sqrt(p / (1 - p) ** 2 / st.loss_bursts)  # geometric run length
    assert abs(st.mean_burst_length - expected) < N_SIGMA * sigma


def test_zero_loss_never_lost():
    link = PacketLink(LinkParams(50, 140, 2, 0.0, 10.0), 33)
    txs = run_one_per_tick(link, 50, 2000)
    assert all(t.due_ns is not None for t in txs)
    st = link.stats()
    assert st.lost == 0 and st.loss_bursts == 0 and st.mean_burst_length is None


def test_due_within_truncation_bounds():
    delay, jitter = 140.0, 2.0
    link = PacketLink(LinkParams(50, delay, jitter, 0.0), 41)
    txs = run_one_per_tick(link, 50, N_SAMPLES)
    lo = (delay - 3 * jitter) * NS_PER_MS
    hi = (delay + 3 * jitter) * NS_PER_MS
    d = np.array([t.due_ns - t.t_send_ns for t in txs])
    assert d.min() >= lo and d.max() <= hi
    # and the range is actually used (a bug clipping to the mean would pass the bounds)
    assert d.min() < (delay - 2 * jitter) * NS_PER_MS and d.max() > (delay + 2 * jitter) * NS_PER_MS


def test_zero_jitter_exact_delay():
    link = PacketLink(LinkParams(50, 140, 0, 0), 42)
    txs = run_one_per_tick(link, 50, 100)
    assert all(t.due_ns == t.t_send_ns + 140 * NS_PER_MS for t in txs)


# --- rate ----------------------------------------------------------------------------


def test_thinning_1khz_to_50hz_sends_newest_of_each_period():
    link = PacketLink(LinkParams(50, 140, 2, 0.0), 51)
    period = 20 * NS_PER_MS
    sent: list[Transmission] = []
    n_ms = 1000
    for i in range(n_ms + 1):  # samples at 0, 1, …, 1000 ms
        t = i * NS_PER_MS
        link.offer(i, t)
        sent.extend(link.advance(t))
    ticks = [t.t_send_ns for t in sent]
    assert ticks == [k * period for k in range(n_ms // 20 + 1)]  # exactly one per tick
    # the newest of (T_{n-1}, T_n] is the one sampled at T_n itself
    assert all(t.t_sample_ns == t.t_send_ns and t.seq == t.t_sample_ns // NS_PER_MS for t in sent)
    st = link.stats()
    assert st.sent == len(sent) and st.thinned == st.offered - st.sent and st.late == 0


def test_thinning_with_offers_batched_before_advance():
    """Offers of a whole step arrive before advance; each tick still gets its own period."""
    link = PacketLink(LinkParams(50, 140, 0, 0.0), 52)
    # samples at 1..100 ms (offset so that none lies on a tick), one advance at the end
    for i in range(1, 101):
        link.offer(i, i * NS_PER_MS - NS_PER_MS // 2)
    sent = link.advance(100 * NS_PER_MS)
    # tick 0: nothing (no sample <= 0); ticks 20, 40, 60, 80, 100 ms send the newest of each
    assert [t.t_send_ns for t in sent] == [k * 20 * NS_PER_MS for k in range(1, 6)]
    assert [t.seq for t in sent] == [20, 40, 60, 80, 100]
    assert link.stats().thinned == 95


def test_camera_5hz_override():
    # camera frames at 5 Hz through a link key at 5 Hz while the site publishes at 50 Hz
    link = PacketLink(LinkParams(5, 140, 2, 0.0), 53)
    sent: list[Transmission] = []
    for i in range(101):  # 50 Hz samples over 2 s
        t = i * 20 * NS_PER_MS
        link.offer(i, t)
        sent.extend(link.advance(t))
    assert [t.t_send_ns for t in sent] == [k * 200 * NS_PER_MS for k in range(11)]
    assert [t.seq for t in sent] == list(range(0, 101, 10))
    assert link.stats().thinned == 101 - 11

    # and 5 Hz frames through a 50 Hz link: every frame sent once, empty ticks send nothing
    link = PacketLink(LinkParams(50, 140, 2, 0.0), 54)
    sent = []
    for step in range(101):  # advance every 20 ms, a frame every 200 ms
        t = step * 20 * NS_PER_MS
        if step % 10 == 0:
            link.offer(step // 10, t)
        sent.extend(link.advance(t))
    assert [t.seq for t in sent] == list(range(11))
    assert [t.t_send_ns for t in sent] == [k * 200 * NS_PER_MS for k in range(11)]


def test_late_sample_sent_at_next_tick():
    period = 20 * NS_PER_MS
    link = PacketLink(LinkParams(50, 140, 0, 0.0), 55)
    link.offer(0, 0)
    assert [t.seq for t in link.advance(period)] == [0]  # ticks 0 and 20 ms ran
    link.offer(1, 5 * NS_PER_MS)  # t_sample <= a tick already run: late
    assert link.stats().late == 1
    assert link.advance(period + period - 1) == []  # next tick is 40 ms
    (tx,) = link.advance(2 * period)
    assert (tx.seq, tx.t_sample_ns, tx.t_send_ns) == (1, 5 * NS_PER_MS, 2 * period)
    # a late sample competing with a newer one of the next period is thinned
    link.offer(2, 30 * NS_PER_MS)  # late (<= 40 ms)
    link.offer(3, 50 * NS_PER_MS)  # on time for the 60 ms tick
    (tx,) = link.advance(3 * period)
    assert tx.seq == 3
    st = link.stats()
    assert (st.late, st.thinned, st.sent, st.offered) == (2, 1, 3, 4)


def test_idle_time_skipped_and_future_samples_wait():
    period = 20 * NS_PER_MS
    link = PacketLink(LinkParams(50, 140, 0, 0.0), 56)
    assert link.advance(10**12) == []  # 1000 s idle
    link.offer(7, 10**12 + 5 * NS_PER_MS)  # in the period ending at the next tick
    assert link.advance(10**12 + 5 * NS_PER_MS) == []
    (tx,) = link.advance(10**12 + period)
    assert tx.t_send_ns == 10**12 + period and tx.seq == 7


def test_set_params_rate_change_keeps_phase():
    link = PacketLink(LinkParams(50, 140, 0, 0.0), 57)
    link.offer(0, 0)
    link.advance(30 * NS_PER_MS)  # ticks 0, 20 ms ran
    link.set_params(LinkParams(40, 140, 0, 0.0))  # 25 ms period from the last tick (20 ms)
    sent = []
    for i in range(1, 8):
        t = 20 * NS_PER_MS + i * 25 * NS_PER_MS
        link.offer(i, t - NS_PER_MS)
        sent.extend(link.advance(t))
    assert [t.t_send_ns for t in sent] == [(20 + 25 * i) * NS_PER_MS for i in range(1, 8)]


# --- order policy ----------------------------------------------------------------------


def test_stale_packets_rejected_in_due_order():
    # period 5 ms, jitter 3 ms: the ±9 ms spread reorders many packets
    link = PacketLink(LinkParams(200, 20, 3, 0.01), 61)
    txs = run_one_per_tick(link, 200, 2000)
    arrived = sorted(
        (t for t in txs if t.due_ns is not None), key=lambda t: (t.due_ns, t.t_send_ns)
    )
    reordered = sum(1 for a, b in itertools.pairwise(arrived) if b.t_sample_ns < a.t_sample_ns)
    assert reordered > 0

    accepted = [t.t_sample_ns for t in arrived if link.accept(t)]
    assert all(b > a for a, b in itertools.pairwise(accepted))
    st = link.stats()
    assert st.stale == len(arrived) - len(accepted)
    assert st.stale > 0
    assert st.delivered == len(accepted)

    with pytest.raises(ValueError, match="lost"):
        link.accept(next(t for t in txs if t.due_ns is None))


def test_accept_duplicate_is_stale():
    link = PacketLink(LinkParams(50, 140, 0, 0.0), 62)
    tx = Transmission(seq=1, t_sample_ns=5, t_send_ns=20, due_ns=100)
    assert link.accept(tx) is True
    assert link.accept(tx) is False
    assert link.stats().stale == 1 and link.stats().delivered == 1


# --- determinism and seeds ----------------------------------------------------------------


def test_determinism_same_seed_same_transmissions():
    params = LinkParams(50, 140, 2, 0.05, 4.0)
    seed = link_seed(1, "master_to_slave", "master/out")
    a = run_one_per_tick(PacketLink(params, seed), 50, 3000)
    b = run_one_per_tick(PacketLink(params, seed), 50, 3000)  # same SeedSequence object reused
    c = run_one_per_tick(
        PacketLink(params, link_seed(1, "master_to_slave", "master/out")), 50, 3000
    )
    assert a == b == c
    d = run_one_per_tick(
        PacketLink(params, link_seed(2, "master_to_slave", "master/out")), 50, 3000
    )
    e = run_one_per_tick(
        PacketLink(params, link_seed(1, "slave_to_master", "master/out")), 50, 3000
    )
    for other in (d, e):
        assert [t.due_ns is None for t in a] != [t.due_ns is None for t in other]
        assert [t.due_ns for t in a] != [t.due_ns for t in other]
    # int seeds are accepted too and are deterministic
    assert run_one_per_tick(PacketLink(params, 5), 50, 500) == run_one_per_tick(
        PacketLink(params, 5), 50, 500
    )


def test_delay_stream_independent_of_loss():
    """The delay drawn for the k-th sent packet does not depend on the loss parameters."""
    seed = 71
    no_loss = run_one_per_tick(PacketLink(LinkParams(50, 140, 2, 0.0), seed), 50, 2000)
    lossy = run_one_per_tick(PacketLink(LinkParams(50, 140, 2, 0.3, 3.0), seed), 50, 2000)
    assert any(t.due_ns is None for t in lossy)
    assert all(b.due_ns in (None, a.due_ns) for a, b in zip(no_loss, lossy, strict=True))


def test_loss_stream_drawn_for_every_packet():
    """One uniform per sent packet even at p = 0: a later loss change sees the same stream."""
    seed = 72
    switched = PacketLink(LinkParams(50, 140, 2, 0.0), seed)
    run_one_per_tick(switched, 50, 1000)
    switched.set_params(LinkParams(50, 140, 2, 0.1))
    after = run_one_per_tick(switched, 50, 2000, start=1000)
    always = run_one_per_tick(PacketLink(LinkParams(50, 140, 2, 0.1), seed), 50, 3000)[1000:]
    assert [t.due_ns is None for t in after] == [t.due_ns is None for t in always]
    assert any(t.due_ns is None for t in after)


def test_link_seed_stable():
    s = link_seed(1, "master_to_slave", "master/out")
    assert int(s.generate_state(1)[0]) == KNOWN_LINK_SEED_STATE
    other = link_seed(1, "master_to_slave", "slave/out").generate_state(1)[0]
    assert other != KNOWN_LINK_SEED_STATE
    with pytest.raises(ValueError, match="seed"):
        link_seed(-1, "master_to_slave", "master/out")


# --- run-time changes and validation ---------------------------------------------------------


def test_set_params_changes_loss_rate():
    link = PacketLink(LinkParams(50, 140, 2, 0.005), 81)
    before = run_one_per_tick(link, 50, 5000)
    link.set_params(LinkParams(50, 140, 2, 0.2))
    after = run_one_per_tick(link, 50, 5000, start=5000)
    n = 5000
    p_before = sum(t.due_ns is None for t in before) / n
    p_after = sum(t.due_ns is None for t in after) / n
    assert abs(p_before - 0.005) < N_SIGMA * math.sqrt(0.005 * 0.995 / n)
    assert abs(p_after - 0.2) < N_SIGMA * math.sqrt(0.2 * 0.8 / n)
    # the tick phase continued: one tick per 20 ms without a gap
    ticks = [t.t_send_ns for t in before + after]
    assert ticks == [i * 20 * NS_PER_MS for i in range(2 * n)]


def test_set_params_to_bursty_and_back():
    link = PacketLink(LinkParams(50, 140, 2, 0.0), 82)
    run_one_per_tick(link, 50, 1000)
    link.set_params(LinkParams(50, 140, 2, 0.1, 8.0))
    mid = run_one_per_tick(link, 50, 5000, start=1000)
    link.set_params(LinkParams(50, 140, 2, 0.0))
    end = run_one_per_tick(link, 50, 1000, start=6000)
    assert sum(t.due_ns is None for t in mid) > 0
    assert all(t.due_ns is not None for t in end)
    assert link.stats().mean_burst_length > 4  # bursty, far from independent 1/(1 − p) ≈ 1.1


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"rate_hz": 0}, "rate_hz"),
        ({"rate_hz": -50}, "rate_hz"),
        ({"rate_hz": float("nan")}, "rate_hz"),
        ({"delay_ms": -1}, "delay_ms"),
        ({"jitter_ms": -0.1}, "jitter_ms"),
        ({"jitter_ms": 50}, "jitter_ms"),  # delay − 3·jitter < 0
        ({"loss": 1.0}, "loss"),
        ({"loss": -0.01}, "loss"),
        ({"loss": "0.1"}, "loss"),
        ({"burst_length": 0.5}, "burst_length"),
        ({"delay_ms": float("inf")}, "delay_ms"),
    ],
)
def test_invalid_params_raise(kwargs, field):
    base = {
        "rate_hz": 50.0,
        "delay_ms": 140.0,
        "jitter_ms": 2.0,
        "loss": 0.005,
        "burst_length": 1.0,
    }
    base.update(kwargs)
    with pytest.raises(ValueError, match=field) as info:
        LinkParams(**base)
    assert repr(kwargs[field]) in str(info.value)


def test_valid_edge_params():
    LinkParams(rate_hz=50, delay_ms=6, jitter_ms=2, loss=0.0)  # delay − 3·jitter == 0
    LinkParams(rate_hz=50, delay_ms=0, jitter_ms=0, loss=0.999, burst_length=1000)


def test_stats_to_dict_json():
    link = PacketLink(LinkParams(50, 140, 2, 0.05, 4.0), 91)
    empty = link.stats()
    assert empty.delay_mean_ms is None and empty.delay_std_ms is None
    txs = run_one_per_tick(link, 50, 500)
    for t in sorted((t for t in txs if t.due_ns is not None), key=lambda t: t.due_ns):
        link.accept(t)
    st = link.stats()
    assert isinstance(st, LinkStats)
    d = json.loads(json.dumps(st.to_dict()))
    expected_keys = {
        "offered", "sent", "thinned", "late", "lost", "delivered", "stale", "loss_bursts",
        "mean_burst_length", "delay_mean_ms", "delay_std_ms", "delay_histogram",
    }  # fmt: skip
    assert set(d) == expected_keys
    assert d["sent"] == 500 and d["delivered"] + d["stale"] + d["lost"] == 500
    assert set(d["delay_histogram"]) == {"lo_ms", "bin_ms", "counts"}
    assert d["delay_histogram"]["lo_ms"] == 134.0 and len(d["delay_histogram"]["counts"]) == 12
    assert sum(d["delay_histogram"]["counts"]) == 500
