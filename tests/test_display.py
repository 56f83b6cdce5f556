"""sides.master.display: the operator's head-mounted display decodes the robot's frames in a
worker thread: showing a frame never waits for its decoding, the frames are taken in arrival
order, the counts are exact once collected with ``wait``, and a bad frame or a failing decoder
is counted as rejected and logged, never raised."""

from __future__ import annotations

import base64
import io
import logging
import threading
import time

import numpy as np
import pytest
from PIL import Image

from sides.bus.messages import CameraFrame
from sides.master.display import Decoded, HeadMountedDisplay, decode_frame

WIDTH, HEIGHT = 32, 24
#: How long a test waits for the worker before it calls it stuck, s.
STUCK_S = 10.0
LOG = logging.getLogger("test.master")


def jpeg(shade: int, width: int = WIDTH, height: int = HEIGHT) -> str:
    buf = io.BytesIO()
    Image.new("RGB", (width, height), (shade, 128, 255 - shade)).save(buf, format="JPEG")
    return base64.b64encode(buf.getvalue()).decode()


def frame(seq: int, side: str = "left", data: str | None = None) -> CameraFrame:
    return CameraFrame(
        t_ns=seq, seq=seq, side=side, width=WIDTH, height=HEIGHT, data=data or jpeg(seq % 255)
    )


def test_a_frame_decodes_to_its_view_or_says_why_not() -> None:
    good = decode_frame(frame(7))
    assert good.view is not None and good.view.shape == (HEIGHT, WIDTH, 3)
    assert decode_frame(frame(1, data="not base64!")).rejected.startswith("not decoded")
    assert decode_frame(frame(1, data=base64.b64encode(b"no jpeg").decode())).view is None
    wrong = decode_frame(frame(1, data=jpeg(1, WIDTH * 2, HEIGHT)))
    assert wrong.view is None and "wrong size" in wrong.rejected


def test_frames_are_shown_in_arrival_order_and_counted_exactly() -> None:
    display = HeadMountedDisplay(LOG)
    sent = [frame(k, side) for k in range(10) for side in ("left", "right")]
    for f in sent:
        display.show(f)
    display.collect(wait=True)
    assert (display.frames_received, display.frames_rejected, display.pending) == (20, 0, 0)
    last = decode_frame(sent[-1]).view
    assert last is not None and np.array_equal(display.view["right"], last)
    display.close()


def test_showing_a_frame_never_waits_for_its_decoding() -> None:
    gate = threading.Event()

    def held(f: CameraFrame) -> Decoded:
        gate.wait(STUCK_S)
        return decode_frame(f)

    display = HeadMountedDisplay(LOG, decode=held)
    try:
        began = time.perf_counter()
        for k in range(3):
            display.show(frame(k))
        display.collect()  # takes what is done: nothing yet
        assert time.perf_counter() - began < STUCK_S / 2
        assert display.pending == 3 and display.frames_received == 0
    finally:
        gate.set()
    display.collect(wait=True)
    assert display.frames_received == 3 and display.pending == 0
    display.close()


def test_bad_frames_and_a_failing_decoder_are_rejected_and_logged(
    caplog: pytest.LogCaptureFixture,
) -> None:
    def fragile(f: CameraFrame) -> Decoded:
        if f.seq == 2:
            raise MemoryError("decoder out of memory")
        return decode_frame(f)

    display = HeadMountedDisplay(LOG, decode=fragile)
    display.show(frame(0))
    display.show(frame(1, data="%%%"))
    display.show(frame(2))
    display.show(frame(3, data=jpeg(3, WIDTH, HEIGHT * 2)))
    display.show(frame(4))
    display.close()  # collects what is left
    assert (display.frames_received, display.frames_rejected) == (2, 3)
    messages = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("camera frame 1 (left) not decoded" in m for m in messages)
    assert any("camera frame 2 (left) not decoded: MemoryError" in m for m in messages)
    assert any("camera frame 3 (left) has the wrong size" in m for m in messages)
