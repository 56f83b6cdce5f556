"""The values that cross the link model's binding: its parameters (:class:`ModelParams`,
checked by :func:`check_params`), one transmission (:class:`Tx`) and its statistics
(:class:`ModelStats`), each with its conversion from or to the C struct of
:mod:`fmus.link_binding`.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fmus.exceptions import ParameterError
from fmus.link_binding import (
    MSG_LEN,
    UINT32_MAX,
    _Params,
    _Stats,
    _Tx,
    library,
    max_width,
    raise_for,
)

__all__ = ["ModelParams", "ModelStats", "Tx", "check_params", "read_stats", "tx_of"]


@dataclass(frozen=True)
class ModelParams:
    """Parameters of the C model (``tw_link_params``); checked by :func:`check_params`.

    Attributes:
        rate_hz: sender tick rate f; tick period P = round(1e9/f) ns.
        delay_ms: mean one-way delay d.
        jitter_ms: std σ of the delay's normal, truncated at ±3σ.
        loss: long-run loss probability p.
        burst_length: mean loss-burst length L (L <= 1/(1 − p): independent losses).
        width: channel width N (0 for the packet face only).
    """

    rate_hz: float
    delay_ms: float
    jitter_ms: float
    loss: float
    burst_length: float = 1.0
    width: int = 0

    def _c(self) -> _Params:
        """As the C struct (the width is range-checked here, where it is still a Python int)."""
        width = self.width
        if (
            isinstance(width, bool)
            or not isinstance(width, (int, np.integer))
            or not 0 <= int(width) <= UINT32_MAX
        ):
            raise ParameterError(
                "width", f"width: must be an integer in [0, {max_width()}], got {width!r}"
            )
        return _Params(
            float(self.rate_hz),
            float(self.delay_ms),
            float(self.jitter_ms),
            float(self.loss),
            float(self.burst_length),
            int(width),
        )


def check_params(params: ModelParams) -> None:
    """Check ``params`` against every constraint of the model (``tw_link_check_params``).

    Raises:
        ParameterError: (a ValueError) naming the field, e.g. "delay_ms: must be >= 0, got -1".
    """
    msg = ctypes.create_string_buffer(MSG_LEN)
    raise_for(library().tw_link_check_params(ctypes.byref(params._c()), msg, MSG_LEN), msg)


@dataclass(frozen=True, slots=True)
class Tx:
    """One transmission of the model (``tw_link_tx``).

    Attributes:
        seq: the sample's sequence number.
        t_sample_ns: sim time the sample was taken.
        t_send_ns: the sender tick that carried it.
        due_ns: arrival time at the receiver; None when lost.
    """

    seq: int
    t_sample_ns: int
    t_send_ns: int
    due_ns: int | None

    @property
    def lost(self) -> bool:
        """True when the link lost the sample."""
        return self.due_ns is None


def tx_of(c: _Tx) -> Tx:
    """The transmission a C ``tw_link_tx`` holds."""
    return Tx(c.seq, c.t_sample_ns, c.t_send_ns, None if c.lost else c.due_ns)


@dataclass(frozen=True)
class ModelStats:
    """Statistics of a model (``tw_link_stats`` and the histogram).

    Counters as in ``tw_link.h``; ``mean_burst_length`` = lost/loss_bursts (None before
    the first loss); ``delay_mean_ms``/``delay_std_ms``: mean and population std of the
    delays of the sent packets (None before the first send); ``histogram[i]`` counts delays
    in [hist_lo_ms + i·hist_bin_ms, hist_lo_ms + (i+1)·hist_bin_ms), out-of-range values in
    the first / last bin.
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
    hist_lo_ms: float
    hist_bin_ms: float
    histogram: tuple[int, ...]


def _none_if_nan(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def read_stats(
    get_stats: Callable[..., object], histogram: Callable[..., object], handle: int
) -> ModelStats:
    """A snapshot of the statistics of the C instance ``handle``, read through its face's
    ``*_get_stats`` and ``*_histogram``."""
    s = _Stats()
    get_stats(handle, ctypes.byref(s))
    counts = (ctypes.c_uint64 * s.hist_bins)()
    histogram(handle, counts, s.hist_bins)
    return ModelStats(
        offered=s.offered,
        sent=s.sent,
        thinned=s.thinned,
        late=s.late,
        lost=s.lost,
        delivered=s.delivered,
        stale=s.stale,
        loss_bursts=s.loss_bursts,
        mean_burst_length=_none_if_nan(s.mean_burst_length),
        delay_mean_ms=_none_if_nan(s.delay_mean_ms),
        delay_std_ms=_none_if_nan(s.delay_std_ms),
        hist_lo_ms=s.hist_lo_ms,
        hist_bin_ms=s.hist_bin_ms,
        histogram=tuple(counts),
    )
