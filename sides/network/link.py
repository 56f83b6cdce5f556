"""Packet link model: one direction of one key of the emulated link (DESIGN.md §2, §5).

For every sample a site publishes, a :class:`PacketLink` decides

1. **whether it is sent** (rate thinning at the sender's tick rate),
2. **when it is due** at the receiver (mean delay plus truncated-normal jitter),
   or that it is **lost** (Gilbert–Elliott chain, or independent Bernoulli losses),
3. at delivery, **whether it is stale** (order policy: older than the newest
   sample already delivered).

Everything random comes from two numpy ``PCG64`` streams derived from one
:class:`numpy.random.SeedSequence` (one stream for the delay draws, one for
the loss draws), each consumed exactly once per *sent* packet whatever the
parameters and the loss pattern, so a run repeats exactly for a given seed
and a parameter change (scenario event) does not shift the streams.

This module is pure Python + numpy. A C implementation of the same model
(the FMU's packet face) is meant to replace it behind this same small
interface: :class:`LinkParams`, :class:`Transmission`, :class:`LinkStats`,
:class:`PacketLink` and :func:`link_seed`.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

NS_PER_S: int = 1_000_000_000
"""Nanoseconds per second (simulated time is an integer count of ns)."""

NS_PER_MS: int = 1_000_000
"""Nanoseconds per millisecond."""

TRUNCATION_SIGMAS: float = 3.0
"""The jitter's normal distribution is truncated at ±this many standard deviations."""

HISTOGRAM_BIN_MS: float = 1.0
"""Width of one bin of the delay histogram in :class:`LinkStats`."""

DRAW_BLOCK: int = 256
"""Number of random variates drawn from a generator at once (pre-drawn blocks)."""

MIN_BURST_LENGTH: float = 1.0
"""Smallest allowed mean loss-burst length (1 means independent losses)."""


def _check_number(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise ValueError naming the field if not a finite real."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"LinkParams.{name}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"LinkParams.{name}: expected a finite number, got {value!r}")
    return number


@dataclass(frozen=True)
class LinkParams:
    """Parameters of one direction of one key of the link.

    Attributes:
        rate_hz: sender tick rate f > 0; the tick period is P = round(1e9 / f) ns (P >= 1).
        delay_ms: mean one-way delay d >= 0.
        jitter_ms: standard deviation σ >= 0 of the normal N(d, σ²) truncated at ±3σ;
            d − 3σ >= 0 so that no delay is negative.
        loss: long-run loss probability p in [0, 1).
        burst_length: mean length L >= 1 of a loss burst (a maximal run of consecutive
            lost packets). L <= 1/(1 − p), the scenario's 1 among them, means
            independent losses (see :class:`PacketLink`).

    Raises:
        ValueError: naming the field and its value when a constraint is broken.
    """

    rate_hz: float
    delay_ms: float
    jitter_ms: float
    loss: float
    burst_length: float = MIN_BURST_LENGTH

    def __post_init__(self) -> None:
        """Validate every field; raise ValueError naming the field and value."""
        rate = _check_number("rate_hz", self.rate_hz)
        delay = _check_number("delay_ms", self.delay_ms)
        jitter = _check_number("jitter_ms", self.jitter_ms)
        loss = _check_number("loss", self.loss)
        burst = _check_number("burst_length", self.burst_length)
        if rate <= 0.0:
            raise ValueError(f"LinkParams.rate_hz: expected > 0, got {self.rate_hz!r}")
        if round(NS_PER_S / rate) < 1:
            raise ValueError(
                f"LinkParams.rate_hz: the tick period round(1e9/rate_hz) must be >= 1 ns, "
                f"got {self.rate_hz!r}"
            )
        if delay < 0.0:
            raise ValueError(f"LinkParams.delay_ms: expected >= 0, got {self.delay_ms!r}")
        if jitter < 0.0:
            raise ValueError(f"LinkParams.jitter_ms: expected >= 0, got {self.jitter_ms!r}")
        if delay - TRUNCATION_SIGMAS * jitter < 0.0:
            raise ValueError(
                f"LinkParams.jitter_ms: delay_ms - 3*jitter_ms must be >= 0, got "
                f"jitter_ms={self.jitter_ms!r} with delay_ms={self.delay_ms!r}"
            )
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"LinkParams.loss: expected in [0, 1), got {self.loss!r}")
        if burst < MIN_BURST_LENGTH:
            raise ValueError(f"LinkParams.burst_length: expected >= 1, got {self.burst_length!r}")


@dataclass(frozen=True, slots=True)
class Transmission:
    """One sample the sender put on the link.

    Attributes:
        seq: the sample's own sequence number.
        t_sample_ns: sim time the sample was taken (integer ns).
        t_send_ns: the sender tick T_n that carried it.
        due_ns: arrival time at the receiver, None when lost.
    """

    seq: int
    t_sample_ns: int
    t_send_ns: int
    due_ns: int | None


@dataclass(frozen=True)
class DelayHistogram:
    """Histogram of the one-way delays of sent packets, 1 ms bins.

    Bin i counts delays in [lo_ms + i·bin_ms, lo_ms + (i+1)·bin_ms); values below
    the range go to bin 0, values above it to the last bin.
    """

    lo_ms: float
    bin_ms: float
    counts: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form ``{"lo_ms": float, "bin_ms": float, "counts": list[int]}``."""
        return {"lo_ms": self.lo_ms, "bin_ms": self.bin_ms, "counts": list(self.counts)}


@dataclass(frozen=True)
class LinkStats:
    """Snapshot of a link's statistics.

    Attributes:
        offered: samples offered at the sender.
        sent: samples sent at a tick (= lost + not lost).
        thinned: samples dropped at the sender because a newer one was sent at the same tick.
        late: samples offered with t_sample <= a tick already run (sent or thinned later).
        lost: sent samples lost on the link.
        delivered: transmissions :meth:`PacketLink.accept` took.
        stale: transmissions :meth:`PacketLink.accept` refused as older than the newest.
        loss_bursts: number of maximal runs of consecutive lost (sent) packets.
        mean_burst_length: lost / loss_bursts, None before the first loss.
        delay_mean_ms: mean one-way delay over sent packets (lost ones included),
            None before the first send.
        delay_std_ms: population standard deviation of that delay, None before the first send.
        delay_histogram: 1 ms histogram of the delays of sent packets.
    """

    offered: int
    sent: int
    thinned: int
    late: int
    lost: int
    delivered: int
    stale: int
    loss_bursts: int
    mean_burst_length: float | None
    delay_mean_ms: float | None
    delay_std_ms: float | None
    delay_histogram: DelayHistogram

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form: ints, floats or None, and the histogram as a dict."""
        out = asdict(self)
        out["delay_histogram"] = self.delay_histogram.to_dict()
        return out


def _period_ns(params: LinkParams) -> int:
    """Sender tick period P = round(1e9 / rate_hz) in ns."""
    return round(NS_PER_S / params.rate_hz)


def _independent_losses(params: LinkParams) -> bool:
    """True when losses are drawn as independent Bernoulli(p).

    That is the case for p = 0 and whenever L <= 1/(1 − p), the mean run length of
    lost packets under independent losses: a Gilbert chain with such a short mean
    burst would need ρ = 1 − q − r <= 0 (at equality it is Bernoulli(p) itself).
    """
    return params.loss == 0.0 or params.burst_length <= 1.0 / (1.0 - params.loss)


def _leave_bad(params: LinkParams) -> float:
    """Gilbert chain: r = P(bad → good) = 1 / L."""
    return 1.0 / params.burst_length


def _enter_bad(params: LinkParams) -> float:
    """Gilbert chain: q = P(good → bad) = p·r / (1 − p), so that P(bad) = q/(q + r) = p."""
    return params.loss * _leave_bad(params) / (1.0 - params.loss)


def link_seed(seed: int, direction: str, key: str) -> np.random.SeedSequence:
    """Stable per-link seed from the scenario seed and the link's names.

    ``SeedSequence(entropy=seed, spawn_key=(crc32(direction), crc32(key)))`` with
    the CRC-32 of the UTF-8 encoded names (``zlib.crc32``), so it is the same in
    every process and Python version (unlike ``hash()``, which is salted).

    Raises:
        ValueError: when ``seed`` is not a non-negative integer.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"link_seed: seed must be a non-negative integer, got {seed!r}")
    spawn_key = (zlib.crc32(direction.encode("utf-8")), zlib.crc32(key.encode("utf-8")))
    return np.random.SeedSequence(entropy=seed, spawn_key=spawn_key)


def _child(seq: np.random.SeedSequence, index: int) -> np.random.SeedSequence:
    """The ``index``-th child of ``seq``, without mutating ``seq`` (unlike ``spawn``)."""
    return np.random.SeedSequence(
        entropy=seq.entropy, spawn_key=(*seq.spawn_key, index), pool_size=seq.pool_size
    )


class PacketLink:
    """One direction of one key of the emulated link.

    **Rate.** The sender ticks at T_n = n·P, P = round(1e9 / rate_hz) ns, n = 0, 1, 2, …
    (tick 0 at t = 0). At tick T_n the newest sample offered with t_sample in
    (T_{n−1}, T_n] (for n = 0: t_sample <= 0) is sent with t_send = T_n; the older
    samples of that period are dropped as *thinned*. A tick with no new sample sends
    nothing. A sample offered late (t_sample <= a tick already run) joins the
    selection of the next tick to run and is counted as *late*; it is sent there
    unless a newer sample is also waiting for that tick (then it is thinned). Among
    samples with equal t_sample the one offered last counts as newest. After
    :meth:`set_params` changes the rate, the ticks continue from the last tick run
    T_last: T_last + P', T_last + 2P', … (before any tick ran: 0, P', 2P', …).

    **Delay.** due = t_send + round(1e6·(d + σ·z)) ns, with d = delay_ms, σ = jitter_ms,
    z ~ N(0, 1) truncated to [−3, 3] by rejection (draws with |z| > 3 are discarded
    and the next one taken). One z is drawn for every sent packet, lost or not, so
    the delay stream does not depend on the loss pattern. The truncated normal has
    mean d and standard deviation σ·sqrt(1 − 2·3·φ(3) / (2Φ(3) − 1)) ≈ 0.9866·σ.

    **Loss.** One uniform u in [0, 1) is drawn for every sent packet (also when
    p = 0). With long-run loss p and mean burst length L:

    - independent losses when L <= 1/(1 − p) (the mean burst length of independent
      Bernoulli losses; the scenario writes L = 1): lost iff u < p, exactly
      Bernoulli(p). Note the measured mean burst length is then 1/(1 − p), not L;
    - otherwise a Gilbert chain (Gilbert–Elliott with loss 0 in the good state and 1
      in the bad one: a packet is lost iff the chain is bad). Per packet the chain
      first moves, then decides: from good it enters bad iff u < q, from bad it leaves
      iff u < r, with r = 1/L and q = p·r/(1 − p). The stationary P(bad) = q/(q + r) = p,
      bursts are geometric with mean 1/r = L (variance L(L − 1)), and the lag-1
      autocorrelation of the loss indicator is ρ = 1 − q − r.

    The chain starts in the good state; in the independent case its state is simply
    whether the last packet was lost, so switching between the two cases through
    :meth:`set_params` keeps a consistent state.

    **Order policy.** :meth:`accept` is called by the network site for each non-lost
    transmission, in order of due time, when it is delivered: it refuses (*stale*) a
    transmission whose t_sample <= the t_sample of the newest one already accepted.
    """

    def __init__(self, params: LinkParams, seed: np.random.SeedSequence | int) -> None:
        """Create a link with ``params``, seeded by ``seed`` (see :func:`link_seed`)."""
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._delay_rng = np.random.Generator(np.random.PCG64(_child(seq, 0)))
        self._loss_rng = np.random.Generator(np.random.PCG64(_child(seq, 1)))
        self._normals: list[float] = []
        self._normal_pos = 0
        self._uniforms: list[float] = []
        self._uniform_pos = 0

        self._set(params)
        self._next_tick_ns = 0
        self._last_tick_ns: int | None = None
        self._pending: list[tuple[int, int]] = []  # (seq, t_sample_ns) in offer order
        self._bad = False  # loss-chain state after the last sent packet
        self._newest_accepted_ns: int | None = None

        # delay histogram, fixed at construction
        lo = math.floor(params.delay_ms - TRUNCATION_SIGMAS * params.jitter_ms)
        hi = math.ceil(params.delay_ms + TRUNCATION_SIGMAS * params.jitter_ms)
        self._hist_lo_ms = float(lo)
        self._hist = [0] * max(1, round((hi - lo) / HISTOGRAM_BIN_MS))

        self._offered = 0
        self._sent = 0
        self._thinned = 0
        self._late = 0
        self._lost = 0
        self._delivered = 0
        self._stale = 0
        self._bursts = 0
        self._delay_mean_ms = 0.0  # Welford running mean and sum of squared deviations
        self._delay_m2 = 0.0

    def _set(self, params: LinkParams) -> None:
        """Cache the derived quantities of ``params``."""
        if not isinstance(params, LinkParams):
            raise TypeError(f"expected LinkParams, got {type(params).__name__}")
        self._params = params
        self._period_ns = _period_ns(params)
        self._delay_ns = params.delay_ms * NS_PER_MS
        self._jitter_ns = params.jitter_ms * NS_PER_MS
        self._independent = _independent_losses(params)
        self._p = params.loss
        self._q = _enter_bad(params)
        self._r = _leave_bad(params)

    def set_params(self, params: LinkParams) -> None:
        """Change the parameters at run time (a scenario event).

        Keeps the loss-chain state, the random streams and the tick phase: the next
        tick is T_last + P' with the new period P' (tick 0 if no tick ran yet). The
        delay histogram keeps its original bins.
        """
        self._set(params)
        if self._last_tick_ns is not None:
            self._next_tick_ns = self._last_tick_ns + self._period_ns

    def offer(self, seq: int, t_sample_ns: int) -> None:
        """A sample ``seq`` taken at ``t_sample_ns`` became available at the sender."""
        self._offered += 1
        if self._last_tick_ns is not None and t_sample_ns <= self._last_tick_ns:
            self._late += 1
        self._pending.append((seq, t_sample_ns))

    def advance(self, t_ns: int) -> list[Transmission]:
        """Run every sender tick T_n <= ``t_ns`` not yet run; return what they sent.

        Lost transmissions are included (``due_ns`` None), in tick order. Runs of
        empty ticks are skipped arithmetically, so a long idle time costs nothing.
        """
        out: list[Transmission] = []
        period = self._period_ns
        while self._next_tick_ns <= t_ns:
            if not self._pending:
                self._skip_to(t_ns)
                break
            tick = self._next_tick_ns
            earliest = min(t for _, t in self._pending)
            if earliest > tick:  # empty ticks until the first one at or after `earliest`
                tick += -(-(earliest - tick) // period) * period
                if tick > t_ns:
                    self._skip_to(t_ns)
                    break
            out.append(self._run_tick(tick))
            self._last_tick_ns = tick
            self._next_tick_ns = tick + period
        return out

    def _skip_to(self, t_ns: int) -> None:
        """Run the (empty) ticks from the next one up to the last one <= ``t_ns``."""
        period = self._period_ns
        last = self._next_tick_ns + ((t_ns - self._next_tick_ns) // period) * period
        self._last_tick_ns = last
        self._next_tick_ns = last + period

    def _run_tick(self, tick_ns: int) -> Transmission:
        """Send the newest pending sample with t_sample <= ``tick_ns`` (one exists)."""
        best_seq, best_t = 0, 0
        found = False
        keep: list[tuple[int, int]] = []
        for seq, t_sample in self._pending:
            if t_sample > tick_ns:
                keep.append((seq, t_sample))
                continue
            if found:
                self._thinned += 1  # either this sample or the previous best
                if t_sample < best_t:
                    continue
            best_seq, best_t, found = seq, t_sample, True
        self._pending = keep
        return self._send(best_seq, best_t, tick_ns)

    def _send(self, seq: int, t_sample_ns: int, t_send_ns: int) -> Transmission:
        """Draw the delay and the loss of one sent packet and update the statistics."""
        z = self._next_normal()
        u = self._next_uniform()
        delay_ns = max(0, round(self._delay_ns + self._jitter_ns * z))

        if self._independent:
            lost = u < self._p
        elif self._bad:
            lost = u >= self._r  # stays bad with probability 1 − r
        else:
            lost = u < self._q  # enters bad with probability q

        self._sent += 1
        delay_ms = delay_ns / NS_PER_MS
        dev = delay_ms - self._delay_mean_ms
        self._delay_mean_ms += dev / self._sent
        self._delay_m2 += dev * (delay_ms - self._delay_mean_ms)
        index = math.floor((delay_ms - self._hist_lo_ms) / HISTOGRAM_BIN_MS)
        self._hist[min(max(index, 0), len(self._hist) - 1)] += 1

        if lost:
            self._lost += 1
            if not self._bad:
                self._bursts += 1
        self._bad = lost
        return Transmission(seq, t_sample_ns, t_send_ns, None if lost else t_send_ns + delay_ns)

    def _next_normal(self) -> float:
        """Next standard normal from the delay stream, truncated to [−3, 3] by rejection."""
        while True:
            if self._normal_pos >= len(self._normals):
                self._normals = self._delay_rng.standard_normal(DRAW_BLOCK).tolist()
                self._normal_pos = 0
            z = self._normals[self._normal_pos]
            self._normal_pos += 1
            if -TRUNCATION_SIGMAS <= z <= TRUNCATION_SIGMAS:
                return z

    def _next_uniform(self) -> float:
        """Next uniform in [0, 1) from the loss stream."""
        if self._uniform_pos >= len(self._uniforms):
            self._uniforms = self._loss_rng.random(DRAW_BLOCK).tolist()
            self._uniform_pos = 0
        u = self._uniforms[self._uniform_pos]
        self._uniform_pos += 1
        return u

    def accept(self, tx: Transmission) -> bool:
        """Order policy at delivery: True (delivered) iff tx is newer than all accepted so far.

        Returns False (counted as stale) when tx.t_sample_ns <= the t_sample_ns of the
        newest transmission already accepted.

        Raises:
            ValueError: when ``tx`` was lost (``due_ns`` is None).
        """
        if tx.due_ns is None:
            raise ValueError(f"accept: transmission seq={tx.seq} was lost, it cannot be delivered")
        newest = self._newest_accepted_ns
        if newest is not None and tx.t_sample_ns <= newest:
            self._stale += 1
            return False
        self._newest_accepted_ns = tx.t_sample_ns
        self._delivered += 1
        return True

    def stats(self) -> LinkStats:
        """A snapshot of the statistics (see :class:`LinkStats`)."""
        sent = self._sent
        return LinkStats(
            offered=self._offered,
            sent=sent,
            thinned=self._thinned,
            late=self._late,
            lost=self._lost,
            delivered=self._delivered,
            stale=self._stale,
            loss_bursts=self._bursts,
            mean_burst_length=self._lost / self._bursts if self._bursts else None,
            delay_mean_ms=self._delay_mean_ms if sent else None,
            delay_std_ms=math.sqrt(self._delay_m2 / sent) if sent else None,
            delay_histogram=DelayHistogram(self._hist_lo_ms, HISTOGRAM_BIN_MS, tuple(self._hist)),
        )
