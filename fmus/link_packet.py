"""The link model's packet face (``tw_link_*``, DESIGN.md §5): ``offer(seq, t_sample_ns)``,
then ``advance(t_ns)`` returns the transmissions of the sender ticks T_n <= t_ns, and
``accept`` applies the order policy. The network site wraps it as
:class:`sides.network.link.PacketLink`.
"""

from __future__ import annotations

import ctypes
import weakref

from fmus.exceptions import FmuError
from fmus.link_binding import (
    E_FULL,
    E_LOST,
    MSG_LEN,
    TX_CHUNK,
    _Params,
    _Tx,
    capacity,
    check_seed,
    check_status,
    library,
    raise_for,
)
from fmus.link_values import ModelParams, ModelStats, Tx, read_stats

__all__ = ["PacketModel"]


class PacketModel:
    """The packet face of one link (``tw_link_*``): see ``fmus/c/link/tw_link.h``.

    A sample offered at t_sample is carried by the first sender tick T_n = n·P >= t_sample
    not yet run (the newest sample of each tick wins, the others are *thinned*); each sent
    packet draws one truncated normal z (delay stream) and one uniform u (loss stream):
    due = T_n + max(0, round(1e6·(d + σz))) ns, or lost by Bernoulli(p) / the Gilbert chain.
    """

    def __init__(self, params: ModelParams, seed: int) -> None:
        """Create the model; ParameterError naming the field on bad ``params``."""
        lib = library()
        self._lib = lib
        msg = ctypes.create_string_buffer(MSG_LEN)
        cp = params._c()
        cp.width = 0
        handle = lib.tw_link_new(ctypes.byref(cp), check_seed(seed), msg, MSG_LEN)
        if not handle:
            raise_for(lib.tw_link_check_params(ctypes.byref(cp), msg, MSG_LEN), msg)
            raise FmuError(f"tw_link_new failed: {msg.value.decode()}")
        self._handle: int = handle
        self._finalizer = weakref.finalize(self, lib.tw_link_free, handle)
        self._out = (_Tx * TX_CHUNK)()

    def close(self) -> None:
        """Free the C instance now (also done when the object is collected)."""
        self._finalizer()

    @property
    def params(self) -> ModelParams:
        """The current parameters."""
        cp = _Params()
        self._lib.tw_link_get_params(self._handle, ctypes.byref(cp))
        return ModelParams(cp.rate_hz, cp.delay_ms, cp.jitter_ms, cp.loss, cp.burst_length)

    def reset(self, seed: int) -> None:
        """Back to a new model with the current parameters and ``seed``."""
        check_status(self._lib.tw_link_reset(self._handle, check_seed(seed)), "tw_link_reset")

    def set_params(self, params: ModelParams) -> None:
        """Change the parameters at run time, keeping streams, chain state and tick phase."""
        msg = ctypes.create_string_buffer(MSG_LEN)
        cp = params._c()
        cp.width = 0
        raise_for(self._lib.tw_link_set_params(self._handle, ctypes.byref(cp), msg, MSG_LEN), msg)

    def offer(self, seq: int, t_sample_ns: int) -> None:
        """A sample ``seq`` taken at ``t_sample_ns`` is available at the sender.

        Raises:
            FmuError: when every pending slot holds a sample for a distinct future tick.
        """
        status = self._lib.tw_link_offer(self._handle, seq, t_sample_ns)
        if status == E_FULL:
            raise FmuError(
                f"offer seq={seq}: {self._lib.tw_link_strerror(status).decode()} "
                f"({capacity()} samples wait for distinct future ticks)"
            )
        check_status(status, f"offer seq={seq}")

    def advance(self, t_ns: int) -> list[Tx]:
        """Run the sender ticks <= ``t_ns``; their transmissions, lost ones included."""
        return [Tx(*fields) for fields in self.advance_tuples(t_ns)]

    def advance_tuples(self, t_ns: int) -> list[tuple[int, int, int, int | None]]:
        """:meth:`advance` as ``(seq, t_sample_ns, t_send_ns, due_ns or None)`` tuples."""
        out: list[tuple[int, int, int, int | None]] = []
        buf = self._out
        while True:
            n = self._lib.tw_link_advance(self._handle, t_ns, buf, TX_CHUNK)
            for i in range(n):
                c = buf[i]
                out.append((c.seq, c.t_sample_ns, c.t_send_ns, None if c.lost else c.due_ns))
            if n < TX_CHUNK:
                return out

    def accept(self, seq: int, t_sample_ns: int, t_send_ns: int, due_ns: int | None) -> bool:
        """Order policy: True iff the sample is newer than every one accepted so far.

        Raises:
            ValueError: when the transmission was lost (``due_ns`` None).
        """
        tx = _Tx(seq, t_sample_ns, t_send_ns, 0 if due_ns is None else due_ns, due_ns is None, 0)
        delivered = ctypes.c_int(0)
        status = self._lib.tw_link_accept(self._handle, ctypes.byref(tx), ctypes.byref(delivered))
        if status == E_LOST:
            raise ValueError(f"accept: transmission seq={seq} was lost, it cannot be delivered")
        return bool(delivered.value)

    @property
    def pending(self) -> int:
        """Samples waiting for their tick."""
        return int(self._lib.tw_link_pending(self._handle))

    def stats(self) -> ModelStats:
        """A snapshot of the statistics."""
        return read_stats(self._lib.tw_link_get_stats, self._lib.tw_link_histogram, self._handle)

    def bench(self, n: int, step_ns: int) -> int:
        """Run ``n`` rounds of offer(i, i·step_ns) + advance(i·step_ns) inside C (benchmark)."""
        return int(self._lib.tw_link_bench_packet(self._handle, n, step_ns))
