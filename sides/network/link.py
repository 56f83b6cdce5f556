"""Packet link model: one direction of one key of the emulated link (DESIGN.md §2, §5).

For every sample a site publishes, a :class:`PacketLink` decides

1. **whether it is sent** (rate thinning at the sender's tick rate),
2. **when it is due** at the receiver (mean delay plus truncated-normal jitter),
   or that it is **lost** (Gilbert–Elliott chain, or independent Bernoulli losses),
3. at delivery, **whether it is stale** (order policy: older than the newest
   sample already delivered).

The model is the plain-C link model ``fmus/c/link/tw_link.c`` (its packet face, bound by
:mod:`fmus.link_model`); the FMUs' vector channel is the same C code, so the network site
and the FMU are the same model (DESIGN.md §5). This module keeps the network site's small
interface around it: :class:`LinkParams`, :class:`Transmission`, :class:`LinkStats`,
:class:`DelayHistogram`, :class:`PacketLink` and :func:`link_seed`.

Everything random comes from two xoshiro256** streams of the C model (one for the delay
draws, one for the loss draws) seeded from one uint64, itself derived from a
:class:`numpy.random.SeedSequence` (:func:`c_seed`); each stream is consumed exactly once
per *sent* packet whatever the parameters and the loss pattern, so a run repeats exactly
for a given seed and a parameter change (scenario event) does not shift the streams.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from fmus.exceptions import ParameterError
from fmus.link_model import ModelParams, ModelStats, PacketModel, check_params

TRUNCATION_SIGMAS: float = 3.0
"""The jitter's normal distribution is truncated at ±this many standard deviations
(TW_LINK_TRUNCATION_SIGMAS of the C model)."""

HISTOGRAM_BIN_MS: float = 1.0
"""Width of one bin of the delay histogram in :class:`LinkStats` (TW_LINK_HISTOGRAM_BIN_MS)."""

MIN_BURST_LENGTH: float = 1.0
"""Smallest allowed mean loss-burst length (1 means independent losses)."""

C_SEED_WORDS: int = 1
"""uint64 words drawn from a SeedSequence to seed the C model (:func:`c_seed`)."""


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

    The C model also bounds the ranges so that integer-ns arithmetic cannot overflow:
    P <= 1e18 ns (rate_hz >= 1e-9) and d + 3σ <= 1e12 ms.

    Raises:
        ValueError: naming the field and its value when a constraint is broken.
    """

    rate_hz: float
    delay_ms: float
    jitter_ms: float
    loss: float
    burst_length: float = MIN_BURST_LENGTH

    def __post_init__(self) -> None:
        """Validate every field; raise ValueError naming the field and value.

        The types are checked here (a real, finite number); the constraints of the model
        are the C model's own (``tw_link_check_params``), so the site and the FMU refuse
        the same parameters.
        """
        for f in fields(self):
            _check_number(f.name, getattr(self, f.name))
        try:
            check_params(self.model_params())
        except ParameterError as exc:
            value = getattr(self, exc.field)
            raise ValueError(f"LinkParams.{exc} ({exc.field}={value!r})") from None

    def model_params(self) -> ModelParams:
        """These parameters for the C model (packet face: width 0)."""
        return ModelParams(
            rate_hz=float(self.rate_hz),
            delay_ms=float(self.delay_ms),
            jitter_ms=float(self.jitter_ms),
            loss=float(self.loss),
            burst_length=float(self.burst_length),
        )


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


def c_seed(seed: np.random.SeedSequence | int) -> int:
    """The uint64 seed of the C model: the first word of ``seed.generate_state``.

    An int seed is taken as ``SeedSequence(seed)``; the result is the same in every process.
    """
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return int(seq.generate_state(C_SEED_WORDS, dtype=np.uint64)[0])


class PacketLink:
    """One direction of one key of the emulated link (the C model's packet face).

    **Rate.** The sender ticks at T_n = n·P, P = round(1e9 / rate_hz) ns, n = 0, 1, 2, …
    (tick 0 at t = 0). At tick T_n the newest sample offered with t_sample in
    (T_{n−1}, T_n] (for n = 0: t_sample <= 0) is sent with t_send = T_n; the older
    samples of that period are dropped as *thinned* (counted when the newer one is
    offered). A tick with no new sample sends nothing. A sample offered late
    (t_sample <= a tick already run) joins the selection of the next tick to run and is
    counted as *late*; it is sent there unless a newer sample is also waiting for that
    tick (then it is thinned). Among samples with equal t_sample the one offered last
    counts as newest. After :meth:`set_params` changes the rate, the ticks continue from
    the last tick run T_last: T_last + P', T_last + 2P', … (before any tick ran: 0, P',
    2P', …), and samples still waiting are re-assigned to the new ticks.

    **Delay.** due = t_send + max(0, round(1e6·(d + σ·z))) ns, with d = delay_ms,
    σ = jitter_ms, z ~ N(0, 1) truncated to [−3, 3] by the inverse CDF
    (z = Φ⁻¹(Φ(−3) + v·(Φ(3) − Φ(−3))), v uniform in (0, 1)). One z is drawn for every
    sent packet, lost or not, so the delay stream does not depend on the loss pattern.
    The truncated normal has mean d and standard deviation
    σ·sqrt(1 − 2·3·φ(3) / (2Φ(3) − 1)) ≈ 0.9866·σ.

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
        _check_params_type(params)
        self._params = params
        self._model = PacketModel(params.model_params(), c_seed(seed))

    @property
    def params(self) -> LinkParams:
        """The current parameters."""
        return self._params

    def set_params(self, params: LinkParams) -> None:
        """Change the parameters at run time (a scenario event).

        Keeps the loss-chain state, the random streams and the tick phase: the next
        tick is T_last + P' with the new period P' (tick 0 if no tick ran yet). The
        delay histogram keeps its original bins.
        """
        _check_params_type(params)
        self._model.set_params(params.model_params())
        self._params = params

    def offer(self, seq: int, t_sample_ns: int) -> None:
        """A sample ``seq`` taken at ``t_sample_ns`` became available at the sender."""
        self._model.offer(seq, t_sample_ns)

    def advance(self, t_ns: int) -> list[Transmission]:
        """Run every sender tick T_n <= ``t_ns`` not yet run; return what they sent.

        Lost transmissions are included (``due_ns`` None), in tick order. Runs of
        empty ticks are skipped arithmetically, so a long idle time costs nothing.
        """
        return [Transmission(*fields) for fields in self._model.advance_tuples(t_ns)]

    def accept(self, tx: Transmission) -> bool:
        """Order policy at delivery: True (delivered) iff tx is newer than all accepted so far.

        Returns False (counted as stale) when tx.t_sample_ns <= the t_sample_ns of the
        newest transmission already accepted.

        Raises:
            ValueError: when ``tx`` was lost (``due_ns`` is None).
        """
        return self._model.accept(tx.seq, tx.t_sample_ns, tx.t_send_ns, tx.due_ns)

    def stats(self) -> LinkStats:
        """A snapshot of the statistics (see :class:`LinkStats`)."""
        return _link_stats(self._model.stats())


def _check_params_type(params: object) -> None:
    """TypeError unless ``params`` is a :class:`LinkParams`."""
    if not isinstance(params, LinkParams):
        raise TypeError(f"expected LinkParams, got {type(params).__name__}")


def _link_stats(s: ModelStats) -> LinkStats:
    """The C model's statistics as :class:`LinkStats`."""
    return LinkStats(
        offered=s.offered,
        sent=s.sent,
        thinned=s.thinned,
        late=s.late,
        lost=s.lost,
        delivered=s.delivered,
        stale=s.stale,
        loss_bursts=s.loss_bursts,
        mean_burst_length=s.mean_burst_length,
        delay_mean_ms=s.delay_mean_ms,
        delay_std_ms=s.delay_std_ms,
        delay_histogram=DelayHistogram(s.hist_lo_ms, s.hist_bin_ms, s.histogram),
    )
