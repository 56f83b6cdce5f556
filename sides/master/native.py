"""The C kernels of the master's 1 kHz loop (``sides/master/c/tw_master_ik.c``), via ctypes.

:class:`sides.master.kinematics.DlsStep` (the damped least-squares step, both for
:func:`~sides.master.kinematics.solve_ik` and for the tick's
:class:`~sides.master.inner_loop.TrackingIk`) and :class:`~sides.master.inner_loop.
JointServo` call them: the formulas are documented there. In numpy the step is some
thirty calls on 6×7 arrays at about a microsecond each, nearly all of it interpreter
overhead; in C it is one call. The library is compiled from source on first use and
cached (:func:`fmus.cbuild.compile_shared`; nothing binary is committed).

Arguments are passed as ``void *`` addresses (ints): numpy arrays by
``arr.ctypes.data``, which the callers take once, at construction, for the arrays they
keep; so a call converts a few ints and checks no array types.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import Final

from fmus.cbuild import compile_shared

__all__ = ["C_DIR", "MAX_COLS", "MAX_ROWS", "DlsParams", "library"]

C_DIR: Final[Path] = Path(__file__).resolve().parent / "c"
LIBRARY_NAME: Final[str] = "tw_master_ik"
SOURCES: Final[tuple[Path, ...]] = (C_DIR / "tw_master_ik.c",)
#: The largest block the C step takes (``TW_MAX_ROWS``, ``TW_MAX_COLS`` of the header).
MAX_ROWS: Final[int] = 6
MAX_COLS: Final[int] = 7


class DlsParams(ctypes.Structure):
    """``tw_dls_t``: the step's settings and where its blocks are in the Jacobian."""

    _fields_ = (
        ("rows", ctypes.c_int),
        ("cols", ctypes.c_int),
        ("blocks", ctypes.c_int),
        ("ld", ctypes.c_int),
        ("col0", ctypes.c_int),
        ("block_rows", ctypes.c_int),
        ("damping2", ctypes.c_double),
        ("null_gain", ctypes.c_double),
        ("max_step", ctypes.c_double),
        ("stall", ctypes.c_double),
        ("rank_tol2", ctypes.c_double),
        ("lower", ctypes.c_void_p),
        ("upper", ctypes.c_void_p),
        ("rest", ctypes.c_void_p),
    )


_P = ctypes.c_void_p
_SIGNATURES: Final[dict[str, tuple[type | None, list[type]]]] = {
    "tw_dls_step": (ctypes.c_int, [_P, _P, _P, _P, _P]),
    "tw_track_step": (ctypes.c_int, [_P, _P, _P, _P, _P, _P]),
    "tw_servo": (None, [ctypes.c_int, _P, _P, _P, _P, _P, _P, _P, _P]),
}


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled kernels (built into the cache on first use).

    Raises:
        fmus.exceptions.BuildError: when the C sources do not compile.
    """
    lib = ctypes.CDLL(str(compile_shared(LIBRARY_NAME, SOURCES, include_dirs=(C_DIR,))))
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib
