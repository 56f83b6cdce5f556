"""Head-camera frames on the bus, and the worker thread that makes and shows them off the
control loops.

A frame is an image (height × width × 3, uint8 RGB) as a base64 JPEG in a
:class:`~sides.bus.messages.CameraFrame` on ``slave/camera/<eye>`` (the robot site renders
them, :mod:`sides.slave.head_cameras`; the loopback stand-in draws a test pattern; the
master's head-mounted display decodes them, :mod:`sides.master.display`).

Rendering (tens of ms a frame in Mesa's software GL) and decoding (a few ms) would break a
5 ms or a 1 ms control deadline, so both run in a :class:`FrameWorker`: one thread of its
own that runs jobs one at a time, in the order they were submitted, and hands each result
back through a :class:`~concurrent.futures.Future`. The heavy parts release the GIL
(MuJoCo's ``Renderer.render``, PIL's JPEG codec: measured by
``tests/benchmarks/bench_cameras.py``), so the control loop keeps computing meanwhile. The
worker never publishes: the bus, the outbox and their sequence numbers belong to the
site's own thread (:class:`~sides.runtime.Outbox` has no lock), which takes the results and
publishes them.
"""

from __future__ import annotations

import base64
import io
import logging
import os
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from sides.bus.messages import CameraFrame
from sides.runtime import SiteContext

log = logging.getLogger(__name__)

JPEG_QUALITY = 80
"""The frames' JPEG quality (PIL's 1–95 scale)."""
#: A worker's niceness in lockstep mode: an ordinary thread (nothing has a deadline; the
#: sooner the frames are done, the less the site waits for them).
LOCKSTEP_WORKER_NICENESS = 0
#: A worker's niceness in realtime mode: the lowest there is, so that on its site's CPUs it
#: runs only when the control loop does not.
REALTIME_WORKER_NICENESS = 19

JobT = TypeVar("JobT")
ResultT = TypeVar("ResultT")


def jpeg_base64(pixels: np.ndarray, quality: int = JPEG_QUALITY) -> str:
    """``pixels`` (height, width, 3) uint8 RGB as a base64 JPEG of ``quality``."""
    from PIL import Image  # only a site that sends frames pays for the import

    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="JPEG", quality=quality)
    return base64.b64encode(buf.getvalue()).decode()


def publish_frame(
    ctx: SiteContext, eye: str, t_ns: int, width: int, height: int, jpeg_b64: str
) -> None:
    """One eye's frame (``left`` or ``right``) at ``t_ns`` on ``slave/camera/<eye>``."""
    ctx.publish(
        f"slave/camera/{eye}",
        CameraFrame,
        t_ns=t_ns,
        side=eye,
        width=width,
        height=height,
        data=jpeg_b64,
    )


@dataclass(frozen=True)
class WorkerScheduling:
    """How a :class:`FrameWorker`'s thread is scheduled: never ahead of the control loop.

    The thread is started by the site's own thread and inherits its scheduling: in realtime
    mode the plan of :mod:`sides.realtime`, ``SCHED_FIFO`` for the 1 ms sites (a worker under
    it would run a whole decode before the next tick) and the robot pinned to a CPU of its
    own. The worker drops to ``SCHED_OTHER`` at ``niceness`` and stays on its site's CPUs:
    rendering on the CPU of the 1 ms sites made a ``SCHED_FIFO`` 1 ms ticker there miss its
    deadlines (up to 12 ms late), rendering on the other CPU did not (``docs/speed.md``,
    "Cameras off the control loops"). Linux shares a process's weight among its CPUs by its
    threads' weights on each, so a niced worker on the same CPU as its site's thread takes
    what that thread leaves, and no less against other processes. Where the system refuses
    a change, the worker keeps what it has and says so.
    """

    niceness: int = LOCKSTEP_WORKER_NICENESS

    def apply(self, name: str) -> None:
        """Schedule the calling thread (the worker named ``name``) as this says."""
        tid = threading.get_native_id()
        try:
            if os.sched_getscheduler(0) != os.SCHED_OTHER:  # 0: the calling thread
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            if os.getpriority(os.PRIO_PROCESS, tid) < self.niceness:
                os.setpriority(os.PRIO_PROCESS, tid, self.niceness)
        except (OSError, AttributeError) as exc:  # not Linux, or not allowed
            log.warning("the %s worker keeps its scheduling (%s)", name, exc)


def worker_scheduling(mode: str) -> WorkerScheduling:
    """A site's worker in ``mode`` (``lockstep`` or ``realtime``)."""
    niceness = REALTIME_WORKER_NICENESS if mode == "realtime" else LOCKSTEP_WORKER_NICENESS
    return WorkerScheduling(niceness=niceness)


class FrameWorker(Generic[JobT, ResultT]):
    """One thread that runs ``work`` on each submitted job, in submission order.

    :meth:`submit` is cheap (a queue put) and returns the job's
    :class:`~concurrent.futures.Future`: its result, or the exception ``work`` raised (the
    worker itself never dies of one). The thread starts at the first job, so that it is
    made after the runtime has scheduled the site's threads for realtime mode
    (:class:`WorkerScheduling`); ``on_exit`` runs in it when the worker is closed (the
    renderer's GL context is freed by the thread that made it current). The thread is a
    daemon: a process that stops without :meth:`close` (an abort) does not hang on it.
    """

    def __init__(
        self,
        name: str,
        work: Callable[[JobT], ResultT],
        *,
        on_exit: Callable[[], None] | None = None,
        scheduling: WorkerScheduling | None = None,
    ) -> None:
        self.name = name
        self._work = work
        self._on_exit = on_exit
        self._scheduling = scheduling or WorkerScheduling()
        self._jobs: queue.SimpleQueue[tuple[JobT, Future[ResultT]] | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._closed = False

    def submit(self, job: JobT) -> Future[ResultT]:
        """Queue ``job``; its future is done once the jobs before it and it have run.

        Raises:
            RuntimeError: the worker is closed.
        """
        if self._closed:
            raise RuntimeError(f"the {self.name} worker is closed")
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
            self._thread.start()
        future: Future[ResultT] = Future()
        self._jobs.put((job, future))
        return future

    def close(self) -> None:
        """Run the jobs already queued, then ``on_exit``, and join the thread. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join()

    def _run(self) -> None:
        self._scheduling.apply(self.name)
        try:
            while (item := self._jobs.get()) is not None:
                job, future = item
                if not future.set_running_or_notify_cancel():
                    continue  # cancelled while it waited
                try:
                    future.set_result(self._work(job))
                except BaseException as exc:  # noqa: BLE001 - handed to whoever takes the result
                    future.set_exception(exc)
        finally:
            if self._on_exit is not None:
                try:
                    self._on_exit()
                except Exception:
                    log.exception("the %s worker failed to clean up", self.name)
