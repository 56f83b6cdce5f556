"""What a telewalk process on the bus sets up for itself (the sites, and the orchestrator too).

One native thread per process, a short GIL switch interval, Zenoh callbacks run in Zenoh's
own thread, SIGINT/SIGTERM turned into a request to stop, and the exit code of bad input.
Numpy-free: ``telewalk site`` calls :func:`limit_native_threads` before numpy is imported.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any, TypeAlias

import zenoh

log = logging.getLogger("sides.runtime")  # the runtime's one logger, in every module

#: Exit code of a site whose command line or bus configuration is wrong (DESIGN.md §4).
EXIT_BAD_INPUT = 2
#: The GIL switch interval of site processes: a Zenoh callback that arrives while the
#: main thread computes waits at most this long for the interpreter (Python's default, 5 ms,
#: would add up to 5 ms to a lockstep step).
GIL_SWITCH_INTERVAL_S = 0.0005
#: What ``signal.signal`` installs and returns: a handler, SIG_DFL/SIG_IGN, or None.
SignalHandler: TypeAlias = Callable[[int, FrameType | None], Any] | int | None


#: Thread-pool sizes of the native libraries (OpenBLAS, OpenMP, MKL) in a site process.
#: A site's matrices are small (36 × 36 at most): a pool of threads per process only makes
#: three processes on two cores pre-empt each other inside every product (measured: the
#: robot's stack solve 30× slower in a run than alone).
NATIVE_THREAD_VARIABLES: tuple[str, ...] = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


class SiteError(RuntimeError):
    """A site could not start or continue (the message says why)."""


def limit_native_threads() -> None:
    """One native thread per site process, unless the environment already says otherwise.

    Must run before numpy (or anything linking a BLAS) is imported: the pools are sized
    when the library loads.
    """
    if "numpy" in sys.modules:
        log.warning("numpy is already imported: its BLAS thread pool keeps its size")
    for name in NATIVE_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def direct_callback(fn: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback:
    """A Zenoh callback run in Zenoh's own thread (it only enqueues, so it never blocks).

    zenoh-python's default (``indirect=True``) runs callbacks in a Python thread of its
    own: one more thread hand-off per message, on every hop of a lockstep step.
    """
    return zenoh.handlers.Callback(fn, indirect=False)


def install_stop_handlers(on_signal: Callable[[int], None]) -> dict[int, SignalHandler]:
    """Call ``on_signal(signum)`` on SIGINT and SIGTERM; returns the handlers it replaced.

    Signals are only delivered to the main thread: elsewhere (a test driving a process in
    a thread) nothing is installed and the result is empty.
    """
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous: dict[int, SignalHandler] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, lambda s, _f: on_signal(s))
    return previous


def restore_signal_handlers(previous: dict[int, SignalHandler]) -> None:
    """Put back the handlers :func:`install_stop_handlers` replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, handler)
