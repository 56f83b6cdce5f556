"""sides.cameras: the JPEG frames, and the worker thread that renders and decodes them off the
control loops (jobs in order, failures handed back, close that finishes the queue, a thread
scheduled below the loop that feeds it)."""

from __future__ import annotations

import base64
import io
import os
import sys
import threading
import time

import numpy as np
import pytest
from PIL import Image

from sides.cameras import (
    REALTIME_WORKER_NICENESS,
    FrameWorker,
    WorkerScheduling,
    jpeg_base64,
    worker_scheduling,
)

#: How long a test waits for a worker's result before it calls the worker stuck, s.
RESULT_TIMEOUT_S = 10.0
LINUX_ONLY = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux scheduling")


def test_a_jpeg_frame_decodes_to_its_image() -> None:
    pixels = np.zeros((24, 32, 3), np.uint8)
    pixels[:, 16:] = (200, 100, 50)
    decoded = np.asarray(Image.open(io.BytesIO(base64.b64decode(jpeg_base64(pixels)))))
    assert decoded.shape == (24, 32, 3)
    assert np.abs(decoded.astype(int) - pixels).mean() < 3.0  # JPEG is lossy, not by much


def test_the_worker_runs_jobs_in_order_in_a_thread_of_its_own() -> None:
    threads: list[int] = []

    def work(job: int) -> int:
        threads.append(threading.get_ident())
        time.sleep(0.001 * (job % 3))  # jobs of different lengths
        return job * job

    worker: FrameWorker[int, int] = FrameWorker("test-order", work)
    futures = [worker.submit(k) for k in range(20)]
    assert [f.result(timeout=RESULT_TIMEOUT_S) for f in futures] == [k * k for k in range(20)]
    worker.close()
    assert set(threads) == {threads[0]} and threads[0] != threading.get_ident()


def test_the_thread_starts_at_the_first_job() -> None:
    """Made after the runtime schedules the site's threads for realtime mode, not before."""
    before = threading.active_count()
    worker: FrameWorker[int, int] = FrameWorker("test-lazy", lambda k: k)
    assert threading.active_count() == before
    assert worker.submit(1).result(timeout=RESULT_TIMEOUT_S) == 1
    worker.close()


def test_a_failing_job_hands_its_error_back_and_the_worker_goes_on() -> None:
    def work(job: int) -> int:
        if job == 1:
            raise RuntimeError("no GL")
        return job

    worker: FrameWorker[int, int] = FrameWorker("test-failure", work)
    first, failing, last = (worker.submit(k) for k in range(3))
    assert first.result(timeout=RESULT_TIMEOUT_S) == 0
    with pytest.raises(RuntimeError, match="no GL"):
        failing.result(timeout=RESULT_TIMEOUT_S)
    assert last.result(timeout=RESULT_TIMEOUT_S) == 2
    worker.close()


def test_close_finishes_the_queue_then_cleans_up_in_the_worker_thread() -> None:
    release = threading.Event()
    done: list[int] = []
    exit_thread: list[int] = []

    def work(job: int) -> int:
        release.wait(RESULT_TIMEOUT_S)
        done.append(job)
        return job

    worker: FrameWorker[int, int] = FrameWorker(
        "test-close", work, on_exit=lambda: exit_thread.append(threading.get_ident())
    )
    futures = [worker.submit(k) for k in range(3)]
    threading.Timer(0.05, release.set).start()
    worker.close()  # returns once every queued job ran
    assert done == [0, 1, 2] and all(f.done() for f in futures)
    assert exit_thread and exit_thread[0] != threading.get_ident()
    worker.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        worker.submit(4)


def test_a_failing_clean_up_is_logged_not_raised(caplog: pytest.LogCaptureFixture) -> None:
    def broken_exit() -> None:
        raise OSError("context lost")

    worker: FrameWorker[int, int] = FrameWorker("test-exit", lambda k: k, on_exit=broken_exit)
    worker.submit(0).result(timeout=RESULT_TIMEOUT_S)
    worker.close()
    assert "test-exit worker failed to clean up" in caplog.text


@LINUX_ONLY
def test_the_worker_runs_at_its_niceness() -> None:
    niceness = 5

    def own_niceness(_: int) -> int:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    worker: FrameWorker[int, int] = FrameWorker(
        "test-nice", own_niceness, scheduling=WorkerScheduling(niceness=niceness)
    )
    assert worker.submit(0).result(timeout=RESULT_TIMEOUT_S) >= niceness
    worker.close()
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) < niceness  # ours unchanged


def test_realtime_workers_run_at_the_lowest_priority_lockstep_ones_as_ordinary_threads() -> None:
    assert worker_scheduling("realtime").niceness == REALTIME_WORKER_NICENESS == 19
    assert worker_scheduling("lockstep").niceness == 0


@LINUX_ONLY
def test_a_worker_started_by_a_fifo_control_loop_leaves_fifo_and_keeps_its_cpus() -> None:
    """As the master's display worker in realtime mode: started by a SCHED_FIFO thread pinned
    to one CPU, it runs under SCHED_OTHER on that CPU (rendering or decoding on another
    site's CPU would take that site's time)."""
    seen: dict[str, object] = {}

    def own_scheduling(_: int) -> tuple[int, set[int]]:
        return os.sched_getscheduler(0), os.sched_getaffinity(0)

    def control_loop() -> None:
        try:
            os.sched_setaffinity(0, {0})
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        except OSError as exc:
            seen["refused"] = exc
            return
        worker: FrameWorker[int, tuple[int, set[int]]] = FrameWorker(
            "test-fifo", own_scheduling, scheduling=worker_scheduling("realtime")
        )
        seen["worker"] = worker.submit(0).result(timeout=RESULT_TIMEOUT_S)
        worker.close()
        seen["control"] = os.sched_getscheduler(0)

    thread = threading.Thread(target=control_loop)
    thread.start()
    thread.join()
    if "refused" in seen:
        pytest.skip(f"no SCHED_FIFO here ({seen['refused']})")
    assert seen["worker"] == (os.SCHED_OTHER, {0})
    assert seen["control"] == os.SCHED_FIFO
