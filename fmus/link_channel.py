"""The link model's vector channel face (``tw_channel_*``, DESIGN.md §5), the one FMI tools
use: ``step(t_ns, h_ns, u)`` with a vector of N doubles returns the delayed vector (held
through losses), a valid flag and the age of the data. It makes the same decisions as a
:class:`fmus.link_packet.PacketModel` with the same seed fed the same samples.
"""

from __future__ import annotations

import ctypes
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from fmus.exceptions import ParameterError
from fmus.link_binding import (
    DOUBLE_P,
    INT_P,
    MSG_LEN,
    NS_PER_S,
    OK,
    TX_CHUNK,
    _Tx,
    check_seed,
    check_status,
    library,
    raise_for,
)
from fmus.link_values import ModelParams, ModelStats, Tx, read_stats, tx_of

__all__ = ["Channel", "ChannelOutput", "ChannelRun"]


@dataclass(frozen=True)
class ChannelOutput:
    """Outputs of one channel step at t + h.

    Attributes:
        y: the newest delivered vector (held through losses; zeros before the first).
        valid: False until the first delivery.
        age_s: (t + h − t_sample of y) in s; 0 while not valid.
    """

    y: npt.NDArray[np.float64]
    valid: bool
    age_s: float


@dataclass(frozen=True)
class ChannelRun:
    """Outputs of :meth:`Channel.run`: row k is the output at t0 + (k+1)·h."""

    y: npt.NDArray[np.float64]
    valid: npt.NDArray[np.bool_]
    age_s: npt.NDArray[np.float64]


class Channel:
    """The vector channel face (``tw_channel_*``): N doubles in, delayed N doubles out.

    Per step from t to t + h: the input u(t) is offered as sample k (t_sample = t) and the
    ticks <= t run (rate, delay, loss as in :class:`fmus.link_packet.PacketModel`); every
    vector due at or before t + h is delivered in order of due time through the order
    policy; y(t + h) is the newest delivered vector, held on loss.
    """

    def __init__(self, params: ModelParams, seed: int) -> None:
        """Create the channel (``params.width`` = N >= 1); ParameterError on bad params."""
        lib = library()
        self._lib = lib
        msg = ctypes.create_string_buffer(MSG_LEN)
        handle = lib.tw_channel_new(ctypes.byref(params._c()), check_seed(seed), msg, MSG_LEN)
        if not handle:
            status = lib.tw_link_check_params(ctypes.byref(params._c()), msg, MSG_LEN)
            if status == OK:  # the channel-only condition: width >= 1
                raise ParameterError(
                    "width", f"width: must be >= 1 for a channel, got {params.width!r}"
                )
            raise_for(status, msg)
        self._handle: int = handle
        self._finalizer = weakref.finalize(self, lib.tw_channel_free, handle)
        self.width: int = int(lib.tw_channel_width(handle))
        self._u = (ctypes.c_double * self.width)()
        self._y = (ctypes.c_double * self.width)()
        self._valid = ctypes.c_int(0)
        self._age = ctypes.c_double(0.0)
        self._tx = (_Tx * TX_CHUNK)()

    def close(self) -> None:
        """Free the C instance now (also done when the object is collected)."""
        self._finalizer()

    def reset(self, seed: int) -> None:
        """Back to a new channel with the current parameters and ``seed``."""
        check_status(self._lib.tw_channel_reset(self._handle, check_seed(seed)), "tw_channel_reset")

    def set_params(self, params: ModelParams) -> None:
        """Change the parameters (not the width) at run time; ParameterError if refused."""
        msg = ctypes.create_string_buffer(MSG_LEN)
        status = self._lib.tw_channel_set_params(
            self._handle, ctypes.byref(params._c()), msg, MSG_LEN
        )
        raise_for(status, msg)

    def step(self, t_ns: int, h_ns: int, u: Sequence[float] | npt.ArrayLike) -> ChannelOutput:
        """One step from ``t_ns`` to ``t_ns + h_ns`` with input ``u`` (N values) at ``t_ns``."""
        values = np.asarray(u, dtype=np.float64).reshape(-1)
        if values.size != self.width:
            raise ValueError(f"step: u must have {self.width} values, got {values.size}")
        # mypy's ctypes plugin asks for exactly a list of c_double | float (lists are invariant)
        self._u[:] = cast("list[ctypes.c_double | float]", values.tolist())
        status = self._lib.tw_channel_step(
            self._handle,
            t_ns,
            h_ns,
            self._u,
            self._y,
            ctypes.byref(self._valid),
            ctypes.byref(self._age),
        )
        check_status(status, f"step t_ns={t_ns} h_ns={h_ns}")
        return ChannelOutput(np.array(self._y[:]), bool(self._valid.value), self._age.value)

    def step_s(self, t_s: float, h_s: float, u: Sequence[float] | npt.ArrayLike) -> ChannelOutput:
        """:meth:`step` with times in seconds (rounded to the nearest ns)."""
        return self.step(round(t_s * NS_PER_S), round(h_s * NS_PER_S), u)

    def run(self, t0_ns: int, h_ns: int, u: npt.ArrayLike) -> ChannelRun:
        """Steps t_k = t0 + k·h with row k of ``u`` (n × N) as input, inside one C call."""
        inputs = np.ascontiguousarray(u, dtype=np.float64)
        if inputs.ndim == 1 and self.width == 1:
            inputs = inputs.reshape(-1, 1)
        if inputs.ndim != 2 or inputs.shape[1] != self.width:
            raise ValueError(f"run: u must be n x {self.width}, got shape {inputs.shape}")
        n = inputs.shape[0]
        y = np.zeros((n, self.width), dtype=np.float64)
        valid = np.zeros(n, dtype=np.intc)
        age = np.zeros(n, dtype=np.float64)
        status = self._lib.tw_channel_run(
            self._handle,
            t0_ns,
            h_ns,
            n,
            inputs.ctypes.data_as(DOUBLE_P),
            y.ctypes.data_as(DOUBLE_P),
            valid.ctypes.data_as(INT_P),
            age.ctypes.data_as(DOUBLE_P),
        )
        check_status(status, f"run t0_ns={t0_ns} h_ns={h_ns}")
        return ChannelRun(y, valid.astype(bool), age)

    def last_transmissions(self) -> list[Tx]:
        """The packet-face decisions of the last step (lost or due), in tick order."""
        n = self._lib.tw_channel_last_tx(self._handle, self._tx, TX_CHUNK)
        return [tx_of(self._tx[i]) for i in range(min(n, TX_CHUNK))]

    @property
    def in_flight(self) -> int:
        """Vectors sent, not lost, not yet delivered."""
        return int(self._lib.tw_channel_in_flight(self._handle))

    def stats(self) -> ModelStats:
        """A snapshot of the statistics of the channel's link."""
        lib = self._lib
        return read_stats(lib.tw_channel_get_stats, lib.tw_channel_histogram, self._handle)

    def bench(self, n: int, step_ns: int) -> int:
        """Run ``n`` steps (u[j] = i + j) inside C (benchmark)."""
        return int(self._lib.tw_channel_bench_step(self._handle, n, step_ns))
