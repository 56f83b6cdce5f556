"""The operator's head-mounted display: the robot's camera frames, decoded off the 1 ms loop.

The master site hands each :class:`~sides.bus.messages.CameraFrame` it receives to
:meth:`HeadMountedDisplay.show`, which only queues it; a
:class:`~sides.cameras.FrameWorker` decodes it (base64, JPEG: a few ms, PIL's codec
without the GIL) while the haptic loop goes on. :meth:`HeadMountedDisplay.collect`, called
by the site's own thread, takes the decoded frames in arrival order, never waiting unless
asked to: each becomes its eye's view and is counted as received, or, not decodable or not
of the size it says, is counted as rejected and logged.

The counts are the site's (``frames_received``, ``frames_rejected`` on ``master/timing``,
the report's ``camera_frames_received`` and ``camera_frames_rejected``). During a run they
trail the arrivals by the frames still in the worker; the site collects with ``wait=True``
at the end of the run, so the last values are exact and the same in every run of a
lockstep scenario (they depend on the frames delivered, not on when the worker ran).
"""

from __future__ import annotations

import base64
import io
import logging
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import wait as wait_for
from dataclasses import dataclass

import numpy as np

from sides.bus.messages import CameraFrame
from sides.cameras import FrameWorker, WorkerScheduling

#: The channels of a decoded view (RGB).
RGB_CHANNELS = 3


@dataclass(frozen=True)
class Decoded:
    """A frame's decoding: its view (height, width, 3 uint8), or why it has none."""

    view: np.ndarray | None
    rejected: str = ""


def decode_frame(frame: CameraFrame) -> Decoded:
    """``frame``'s JPEG as an RGB view, or the reason it cannot be shown (never raises for
    a bad frame: the bytes come over the link)."""
    from PIL import Image  # only needed when frames arrive

    try:
        image = Image.open(io.BytesIO(base64.b64decode(frame.data, validate=True)))
        view = np.asarray(image.convert("RGB"))
    except Exception as exc:  # noqa: BLE001 - any decoder error: the frame is not shown
        return Decoded(None, f"not decoded: {exc}")
    if view.shape != (frame.height, frame.width, RGB_CHANNELS):
        return Decoded(None, f"has the wrong size {view.shape}")
    return Decoded(view)


#: Decodes one frame (the seam through which tests give a scripted decoder).
FrameDecoder = Callable[[CameraFrame], Decoded]


class HeadMountedDisplay:
    """The operator's view of the robot's cameras: the last decoded frame of each eye."""

    def __init__(
        self,
        log: logging.Logger,
        *,
        decode: FrameDecoder = decode_frame,
        scheduling: WorkerScheduling | None = None,
        name: str = "master-display",
    ) -> None:
        """``log`` says which frames were rejected; ``decode`` decodes one frame (in the
        worker's thread); ``scheduling`` is the worker's (the site gives its mode's,
        :func:`~sides.cameras.worker_scheduling`; the default: an ordinary thread)."""
        self.log = log
        self._worker: FrameWorker[CameraFrame, Decoded] = FrameWorker(
            name, decode, scheduling=scheduling
        )
        self._pending: deque[tuple[CameraFrame, Future[Decoded]]] = deque()
        #: The last frame shown of each eye (``left``, ``right``).
        self.view: dict[str, np.ndarray] = {}
        self.frames_received = 0
        self.frames_rejected = 0  # not decodable, or not the size they say

    @property
    def pending(self) -> int:
        """Frames handed to the display and not collected yet."""
        return len(self._pending)

    def show(self, frame: CameraFrame) -> None:
        """Queue ``frame`` for decoding (cheap: the control loop's part)."""
        self._pending.append((frame, self._worker.submit(frame)))

    def collect(self, *, wait: bool = False) -> None:
        """Take the decoded frames, in the order they were shown: those done, or with
        ``wait`` every one (the end of a run, before the counts are read)."""
        pending = self._pending
        while pending:
            frame, future = pending[0]
            if not future.done():
                if not wait:
                    return
                wait_for([future])
            pending.popleft()
            try:
                decoded = future.result()
            except Exception as exc:  # noqa: BLE001 - a failing decoder rejects, never stops
                decoded = Decoded(None, f"not decoded: {exc!r}")
            if decoded.view is None:
                self.log.warning("camera frame %d (%s) %s", frame.seq, frame.side, decoded.rejected)
                self.frames_rejected += 1
            else:
                self.view[frame.side] = decoded.view
                self.frames_received += 1

    def close(self) -> None:
        """Collect every frame still decoding, then stop the worker."""
        self.collect(wait=True)
        self._worker.close()
