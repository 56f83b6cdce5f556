"""ctypes binding of the C link model ``fmus/c/link/tw_link.c`` (DESIGN.md §5).

One model, two faces (the model itself is stated in ``fmus/c/link/tw_link.h``):

- :class:`PacketModel`, the **packet face**: ``offer(seq, t_sample_ns)``, then
  ``advance(t_ns)`` returns the transmissions of the sender ticks T_n <= t_ns: each lost, or
  due at t_send + max(0, round(1e6·(d + σ·z))) ns with z ~ N(0, 1) truncated at ±3;
  ``accept`` applies the order policy. Sides/network wraps it as ``PacketLink``.
- :class:`Channel`, the **vector channel face** FMI tools use: ``step(t_ns, h_ns, u)`` with
  a vector of N doubles returns the delayed vector (held through losses), a valid flag and
  the age of the data. It makes the same decisions as a :class:`PacketModel` with the same
  seed fed the same samples.

The shared library is compiled from the C sources on first use through
:func:`fmus.cbuild.compile_shared` (cached; nothing binary is committed). Seeds are unsigned
64-bit integers; times are integer nanoseconds.
"""

from __future__ import annotations

import ctypes
import functools
import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import numpy.typing as npt

from fmus.cbuild import compile_shared
from fmus.exceptions import FmuError, ParameterError

LINK_C_DIR: Path = Path(__file__).resolve().parent / "c" / "link"
"""Directory of the C sources of the link model."""

LIBRARY_NAME: str = "tw_link"
"""Name of the compiled library (``libtw_link-<digest>.so`` in the build cache)."""

SOURCES: tuple[Path, ...] = (LINK_C_DIR / "tw_link.c", LINK_C_DIR / "tw_link_bench.c")
"""The model and its benchmark loops, compiled together."""

MSG_LEN: int = 256
"""Size of the message buffers handed to the C functions (TW_LINK_MSG_LEN)."""

TX_CHUNK: int = 64
"""Transmissions fetched per ``tw_link_advance`` call."""

SEED_MAX: int = 2**64 - 1
"""Largest seed (seeds are uint64)."""

UINT32_MAX: int = 2**32 - 1
"""Largest value of a uint32 field."""

NS_PER_S: int = 1_000_000_000
"""Nanoseconds per second."""

# status codes of tw_link.h (enum tw_link_status)
OK: int = 0
E_LOST: int = 10
E_FULL: int = 9


class _Params(ctypes.Structure):
    _fields_ = (
        ("rate_hz", ctypes.c_double),
        ("delay_ms", ctypes.c_double),
        ("jitter_ms", ctypes.c_double),
        ("loss", ctypes.c_double),
        ("burst_length", ctypes.c_double),
        ("width", ctypes.c_uint32),
    )


class _Tx(ctypes.Structure):
    _fields_ = (
        ("seq", ctypes.c_int64),
        ("t_sample_ns", ctypes.c_int64),
        ("t_send_ns", ctypes.c_int64),
        ("due_ns", ctypes.c_int64),
        ("lost", ctypes.c_int32),
        ("slot", ctypes.c_uint32),
    )


class _Stats(ctypes.Structure):
    _fields_ = (
        ("offered", ctypes.c_uint64),
        ("sent", ctypes.c_uint64),
        ("thinned", ctypes.c_uint64),
        ("late", ctypes.c_uint64),
        ("lost", ctypes.c_uint64),
        ("delivered", ctypes.c_uint64),
        ("stale", ctypes.c_uint64),
        ("loss_bursts", ctypes.c_uint64),
        ("mean_burst_length", ctypes.c_double),
        ("delay_mean_ms", ctypes.c_double),
        ("delay_std_ms", ctypes.c_double),
        ("hist_lo_ms", ctypes.c_double),
        ("hist_bin_ms", ctypes.c_double),
        ("hist_bins", ctypes.c_uint64),
    )


_P = ctypes.c_void_p
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_INT_P = ctypes.POINTER(ctypes.c_int)

_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "tw_link_check_params": (
        ctypes.c_int,
        [ctypes.POINTER(_Params), ctypes.c_char_p, ctypes.c_size_t],
    ),
    "tw_link_error_field": (ctypes.c_char_p, [ctypes.c_int]),
    "tw_link_strerror": (ctypes.c_char_p, [ctypes.c_int]),
    "tw_link_capacity": (ctypes.c_size_t, []),
    "tw_link_max_width": (ctypes.c_uint32, []),
    "tw_link_new": (
        _P,
        [ctypes.POINTER(_Params), ctypes.c_uint64, ctypes.c_char_p, ctypes.c_size_t],
    ),
    "tw_link_free": (None, [_P]),
    "tw_link_reset": (ctypes.c_int, [_P, ctypes.c_uint64]),
    "tw_link_set_params": (
        ctypes.c_int,
        [_P, ctypes.POINTER(_Params), ctypes.c_char_p, ctypes.c_size_t],
    ),
    "tw_link_get_params": (ctypes.c_int, [_P, ctypes.POINTER(_Params)]),
    "tw_link_offer": (ctypes.c_int, [_P, ctypes.c_int64, ctypes.c_int64]),
    "tw_link_advance": (
        ctypes.c_size_t,
        [_P, ctypes.c_int64, ctypes.POINTER(_Tx), ctypes.c_size_t],
    ),
    "tw_link_accept": (ctypes.c_int, [_P, ctypes.POINTER(_Tx), _INT_P]),
    "tw_link_get_stats": (ctypes.c_int, [_P, ctypes.POINTER(_Stats)]),
    "tw_link_histogram": (
        ctypes.c_size_t,
        [_P, ctypes.POINTER(ctypes.c_uint64), ctypes.c_size_t],
    ),
    "tw_link_pending": (ctypes.c_size_t, [_P]),
    "tw_channel_new": (
        _P,
        [ctypes.POINTER(_Params), ctypes.c_uint64, ctypes.c_char_p, ctypes.c_size_t],
    ),
    "tw_channel_free": (None, [_P]),
    "tw_channel_reset": (ctypes.c_int, [_P, ctypes.c_uint64]),
    "tw_channel_set_params": (
        ctypes.c_int,
        [_P, ctypes.POINTER(_Params), ctypes.c_char_p, ctypes.c_size_t],
    ),
    "tw_channel_step": (
        ctypes.c_int,
        [_P, ctypes.c_int64, ctypes.c_int64, _DOUBLE_P, _DOUBLE_P, _INT_P, _DOUBLE_P],
    ),
    "tw_channel_step_s": (
        ctypes.c_int,
        [_P, ctypes.c_double, ctypes.c_double, _DOUBLE_P, _DOUBLE_P, _INT_P, _DOUBLE_P],
    ),
    "tw_channel_run": (
        ctypes.c_int,
        [
            _P,
            ctypes.c_int64,
            ctypes.c_int64,
            ctypes.c_size_t,
            _DOUBLE_P,
            _DOUBLE_P,
            _INT_P,
            _DOUBLE_P,
        ],
    ),
    "tw_channel_last_tx": (ctypes.c_size_t, [_P, ctypes.POINTER(_Tx), ctypes.c_size_t]),
    "tw_channel_get_stats": (ctypes.c_int, [_P, ctypes.POINTER(_Stats)]),
    "tw_channel_histogram": (
        ctypes.c_size_t,
        [_P, ctypes.POINTER(ctypes.c_uint64), ctypes.c_size_t],
    ),
    "tw_channel_in_flight": (ctypes.c_size_t, [_P]),
    "tw_channel_width": (ctypes.c_uint32, [_P]),
    "tw_link_bench_packet": (ctypes.c_int64, [_P, ctypes.c_uint64, ctypes.c_int64]),
    "tw_channel_bench_step": (ctypes.c_int64, [_P, ctypes.c_uint64, ctypes.c_int64]),
}


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled link model (built into the cache on first use).

    Raises:
        BuildError: when the C sources do not compile.
    """
    lib = ctypes.CDLL(str(compile_shared(LIBRARY_NAME, SOURCES, include_dirs=(LINK_C_DIR,))))
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


def capacity() -> int:
    """TW_LINK_MAX_PENDING: samples waiting for a tick / vectors in flight a model holds."""
    return int(library().tw_link_capacity())


def max_width() -> int:
    """TW_LINK_MAX_WIDTH: the widest channel."""
    return int(library().tw_link_max_width())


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


def _raise_for(status: int, msg: ctypes.Array[ctypes.c_char]) -> None:
    """Turn a C status into ParameterError (parameter fields) or FmuError (the rest)."""
    if status == OK:
        return
    lib = library()
    field = lib.tw_link_error_field(status)
    text = msg.value.decode() or lib.tw_link_strerror(status).decode()
    if field is not None:
        raise ParameterError(field.decode(), text)
    raise FmuError(f"link model: {text} (status {status})")


def check_params(params: ModelParams) -> None:
    """Check ``params`` against every constraint of the model (``tw_link_check_params``).

    Raises:
        ParameterError: (a ValueError) naming the field, e.g. "delay_ms: must be >= 0, got -1".
    """
    msg = ctypes.create_string_buffer(MSG_LEN)
    _raise_for(library().tw_link_check_params(ctypes.byref(params._c()), msg, MSG_LEN), msg)


def _check_seed(seed: int) -> int:
    """``seed`` as a uint64, or ValueError."""
    if (
        isinstance(seed, bool)
        or not isinstance(seed, (int, np.integer))
        or not (0 <= int(seed) <= SEED_MAX)
    ):
        raise ValueError(f"seed must be an integer in [0, 2**64), got {seed!r}")
    return int(seed)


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


def _tx_of(c: _Tx) -> Tx:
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


def _stats_of(s: _Stats, counts: ctypes.Array[ctypes.c_uint64]) -> ModelStats:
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
        handle = lib.tw_link_new(ctypes.byref(cp), _check_seed(seed), msg, MSG_LEN)
        if not handle:
            _raise_for(lib.tw_link_check_params(ctypes.byref(cp), msg, MSG_LEN), msg)
            raise FmuError(f"tw_link_new failed: {msg.value.decode()}")
        self._handle: int = handle
        self._finalizer = weakref.finalize(self, lib.tw_link_free, handle)
        self._out = (_Tx * TX_CHUNK)()
        self._hist_bins = self._c_stats().hist_bins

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
        status = self._lib.tw_link_reset(self._handle, _check_seed(seed))
        if status != OK:
            raise FmuError(f"tw_link_reset: {self._lib.tw_link_strerror(status).decode()}")
        self._hist_bins = self._c_stats().hist_bins

    def set_params(self, params: ModelParams) -> None:
        """Change the parameters at run time, keeping streams, chain state and tick phase."""
        msg = ctypes.create_string_buffer(MSG_LEN)
        cp = params._c()
        cp.width = 0
        _raise_for(self._lib.tw_link_set_params(self._handle, ctypes.byref(cp), msg, MSG_LEN), msg)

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
        if status != OK:
            raise FmuError(f"offer seq={seq}: {self._lib.tw_link_strerror(status).decode()}")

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

    def _c_stats(self) -> _Stats:
        s = _Stats()
        self._lib.tw_link_get_stats(self._handle, ctypes.byref(s))
        return s

    def stats(self) -> ModelStats:
        """A snapshot of the statistics."""
        s = self._c_stats()
        counts = (ctypes.c_uint64 * s.hist_bins)()
        self._lib.tw_link_histogram(self._handle, counts, s.hist_bins)
        return _stats_of(s, counts)

    def bench(self, n: int, step_ns: int) -> int:
        """Run ``n`` rounds of offer(i, i·step_ns) + advance(i·step_ns) inside C (benchmark)."""
        return int(self._lib.tw_link_bench_packet(self._handle, n, step_ns))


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
    ticks <= t run (rate, delay, loss as in :class:`PacketModel`); every vector due at or
    before t + h is delivered in order of due time through the order policy; y(t + h) is
    the newest delivered vector, held on loss.
    """

    def __init__(self, params: ModelParams, seed: int) -> None:
        """Create the channel (``params.width`` = N >= 1); ParameterError on bad params."""
        lib = library()
        self._lib = lib
        msg = ctypes.create_string_buffer(MSG_LEN)
        handle = lib.tw_channel_new(ctypes.byref(params._c()), _check_seed(seed), msg, MSG_LEN)
        if not handle:
            status = lib.tw_link_check_params(ctypes.byref(params._c()), msg, MSG_LEN)
            if status == OK:  # the channel-only condition: width >= 1
                raise ParameterError(
                    "width", f"width: must be >= 1 for a channel, got {params.width!r}"
                )
            _raise_for(status, msg)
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
        status = self._lib.tw_channel_reset(self._handle, _check_seed(seed))
        if status != OK:
            raise FmuError(f"tw_channel_reset: {self._lib.tw_link_strerror(status).decode()}")

    def set_params(self, params: ModelParams) -> None:
        """Change the parameters (not the width) at run time; ParameterError if refused."""
        msg = ctypes.create_string_buffer(MSG_LEN)
        status = self._lib.tw_channel_set_params(
            self._handle, ctypes.byref(params._c()), msg, MSG_LEN
        )
        _raise_for(status, msg)

    def _status(self, status: int, what: str) -> None:
        if status != OK:
            raise FmuError(f"{what}: {self._lib.tw_link_strerror(status).decode()}")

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
        self._status(status, f"step t_ns={t_ns} h_ns={h_ns}")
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
            inputs.ctypes.data_as(_DOUBLE_P),
            y.ctypes.data_as(_DOUBLE_P),
            valid.ctypes.data_as(_INT_P),
            age.ctypes.data_as(_DOUBLE_P),
        )
        self._status(status, f"run t0_ns={t0_ns} h_ns={h_ns}")
        return ChannelRun(y, valid.astype(bool), age)

    def last_transmissions(self) -> list[Tx]:
        """The packet-face decisions of the last step (lost or due), in tick order."""
        n = self._lib.tw_channel_last_tx(self._handle, self._tx, TX_CHUNK)
        return [_tx_of(self._tx[i]) for i in range(min(n, TX_CHUNK))]

    @property
    def in_flight(self) -> int:
        """Vectors sent, not lost, not yet delivered."""
        return int(self._lib.tw_channel_in_flight(self._handle))

    def stats(self) -> ModelStats:
        """A snapshot of the statistics of the channel's link."""
        s = _Stats()
        self._lib.tw_channel_get_stats(self._handle, ctypes.byref(s))
        counts = (ctypes.c_uint64 * s.hist_bins)()
        self._lib.tw_channel_histogram(self._handle, counts, s.hist_bins)
        return _stats_of(s, counts)

    def bench(self, n: int, step_ns: int) -> int:
        """Run ``n`` steps (u[j] = i + j) inside C (benchmark)."""
        return int(self._lib.tw_channel_bench_step(self._handle, n, step_ns))
