"""The compiled C link model ``fmus/c/link/tw_link.c`` as ctypes sees it: where its sources
are, its structs (``tw_link_params``, ``tw_link_tx``, ``tw_link_stats``), the signatures of its
functions, its status codes and limits.

The shared library is compiled from the C sources on first use through
:func:`fmus.cbuild.compile_shared` (cached; nothing binary is committed). The two faces built
on it are :mod:`fmus.link_packet` and :mod:`fmus.link_channel`.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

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
DOUBLE_P = ctypes.POINTER(ctypes.c_double)
"""``double *`` (arrays handed to the channel's run)."""
INT_P = ctypes.POINTER(ctypes.c_int)
"""``int *`` (out flags)."""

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
    "tw_link_accept": (ctypes.c_int, [_P, ctypes.POINTER(_Tx), INT_P]),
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
        [_P, ctypes.c_int64, ctypes.c_int64, DOUBLE_P, DOUBLE_P, INT_P, DOUBLE_P],
    ),
    "tw_channel_step_s": (
        ctypes.c_int,
        [_P, ctypes.c_double, ctypes.c_double, DOUBLE_P, DOUBLE_P, INT_P, DOUBLE_P],
    ),
    "tw_channel_run": (
        ctypes.c_int,
        [
            _P,
            ctypes.c_int64,
            ctypes.c_int64,
            ctypes.c_size_t,
            DOUBLE_P,
            DOUBLE_P,
            INT_P,
            DOUBLE_P,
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


def raise_for(status: int, msg: ctypes.Array[ctypes.c_char]) -> None:
    """Turn a C status into ParameterError (parameter fields) or FmuError (the rest)."""
    if status == OK:
        return
    lib = library()
    field = lib.tw_link_error_field(status)
    text = msg.value.decode() or lib.tw_link_strerror(status).decode()
    if field is not None:
        raise ParameterError(field.decode(), text)
    raise FmuError(f"link model: {text} (status {status})")


def check_status(status: int, what: str) -> None:
    """FmuError ``"<what>: <the status's message>"`` unless ``status`` is OK."""
    if status != OK:
        raise FmuError(f"{what}: {library().tw_link_strerror(status).decode()}")


def check_seed(seed: int) -> int:
    """``seed`` as a uint64, or ValueError."""
    if (
        isinstance(seed, bool)
        or not isinstance(seed, (int, np.integer))
        or not (0 <= int(seed) <= SEED_MAX)
    ):
        raise ValueError(f"seed must be an integer in [0, 2**64), got {seed!r}")
    return int(seed)
