"""The C kernels of the master's 1 kHz loop (``sides/master/c/tw_master_ik.c``), via ctypes.

:class:`sides.master.ik.DlsStep` (the damped least-squares step, both for
:func:`~sides.master.ik.solve_ik` and for the tick's
:class:`~sides.master.inner_loop.TrackingIk`) and :class:`~sides.master.inner_loop.
JointServo` call them: the formulas are documented there. In numpy the step is some
thirty calls on 6×7 arrays at about a microsecond each, nearly all of it interpreter
overhead; in C it is one call. The library is compiled from source on first use and
cached (:func:`fmus.cbuild.compile_shared`; nothing binary is committed).

The per-tick kernels take one argument, a struct of the addresses of the arrays they
work on (numpy arrays by ``arr.ctypes.data``), filled once, at construction: a ctypes
call costs about a microsecond plus a fraction per argument converted, so the tick's
calls pass one ready ``byref`` each.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from fmus.cbuild import compile_shared
from sides.geometry import SMALL_ANGLE_RAD

__all__ = [
    "C_DIR",
    "FRAME_SIZE",
    "MAX_BLOCKS",
    "MAX_COLS",
    "MAX_ROWS",
    "DlsParams",
    "FrameArrays",
    "ServoArrays",
    "TrackArrays",
    "WrenchArrays",
    "library",
    "pointers",
]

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


#: Largest number of blocks of a tracking tick (``TW_MAX_BLOCKS``: two arms).
MAX_BLOCKS: Final[int] = 2


class TrackArrays(ctypes.Structure):
    """``tw_track_t``: the arrays of one tracking tick (``tw_track_step``)."""

    _fields_ = (
        ("dls", ctypes.c_void_p),
        ("jac", ctypes.c_void_p),
        ("pos", ctypes.c_void_p * MAX_BLOCKS),
        ("rot", ctypes.c_void_p * MAX_BLOCKS),
        ("target", ctypes.c_void_p),
        ("e", ctypes.c_void_p),
        ("q", ctypes.c_void_p),
        ("q_des", ctypes.c_void_p),
        ("dq", ctypes.c_void_p),
    )


class ServoArrays(ctypes.Structure):
    """``tw_servo_t``: the arrays of the joint servo (``tw_servo``)."""

    _fields_ = (
        ("n", ctypes.c_int),
        ("kp", ctypes.c_void_p),
        ("kd", ctypes.c_void_p),
        ("limit", ctypes.c_void_p),
        ("q_des", ctypes.c_void_p),
        ("q", ctypes.c_void_p),
        ("qd", ctypes.c_void_p),
        ("bias", ctypes.c_void_p),
        ("ctrl", ctypes.c_void_p),
    )


#: Doubles per handle in ``tw_frames``' output (``TW_FRAME_SIZE``): p (3), q (4), twist (6).
FRAME_SIZE: Final[int] = 13
_BLOCK_POINTERS = ctypes.c_void_p * MAX_BLOCKS


class FrameArrays(ctypes.Structure):
    """``tw_frames_t``: the handles' frames (``tw_frames``)."""

    _fields_ = (
        ("blocks", ctypes.c_int),
        ("nv", ctypes.c_int),
        ("jac", _BLOCK_POINTERS),
        ("pos", _BLOCK_POINTERS),
        ("rot", _BLOCK_POINTERS),
        ("qvel", ctypes.c_void_p),
        ("out", ctypes.c_void_p),
    )


class WrenchArrays(ctypes.Structure):
    """``tw_wrenches_t``: the handles' force/torque sensors (``tw_wrenches``)."""

    _fields_ = (
        ("blocks", ctypes.c_int),
        ("force", _BLOCK_POINTERS),
        ("torque", _BLOCK_POINTERS),
        ("mount_rot", _BLOCK_POINTERS),
        ("mount", _BLOCK_POINTERS),
        ("grip", _BLOCK_POINTERS),
        ("com", _BLOCK_POINTERS),
        ("weight", (ctypes.c_double * 3) * MAX_BLOCKS),
        ("out", ctypes.c_void_p),
    )


def pointers(arrays: Sequence[npt.NDArray[np.float64]]) -> ctypes.Array[ctypes.c_void_p]:
    """The addresses of C-contiguous float64 arrays, one per block (ValueError otherwise)."""
    if len(arrays) > MAX_BLOCKS:
        raise ValueError(f"at most {MAX_BLOCKS} blocks, got {len(arrays)}")
    for a in arrays:
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ValueError("the C kernels read C-contiguous float64 arrays")
    return _BLOCK_POINTERS(*(a.ctypes.data for a in arrays))


_P = ctypes.c_void_p
_SIGNATURES: Final[dict[str, tuple[type | None, list[type] | None]]] = {
    "tw_dls_step": (ctypes.c_int, [_P, _P, _P, _P, _P]),
    # One ready byref each, no conversion (so no argtypes, which would check it).
    "tw_track_step": (ctypes.c_int, None),
    "tw_servo": (None, None),
    "tw_frames": (None, None),
    "tw_wrenches": (None, None),
}


@functools.cache
def library() -> ctypes.CDLL:
    """The compiled kernels (built into the cache on first use).

    Raises:
        fmus.exceptions.BuildError: when the C sources do not compile.
    """
    defines = {"TW_SMALL_ANGLE_RAD": repr(SMALL_ANGLE_RAD)}
    path = compile_shared(LIBRARY_NAME, SOURCES, include_dirs=(C_DIR,), defines=defines)
    lib = ctypes.CDLL(str(path))
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib
