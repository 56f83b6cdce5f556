"""The robot's head cameras, rendered off the control loop (DESIGN.md §2: ``slave/camera/*``).

When the frames go out (simulated time): as they always did, at the camera rate
(``slave.cameras.rate_hz``), the frame of each multiple of the period at the first physics
tick that ends at or after it. What a frame shows: the scene a fixed latency earlier,
:attr:`HeadCameraConfig.latency_ms` (the camera's exposure, read-out and encoding; 100 ms by
default). At the end of the tick that is that much earlier the site *captures*: it copies
the configuration (``qpos``: a few hundred bytes, microseconds) and hands it to a
:class:`~sides.cameras.FrameWorker`, whose thread computes the kinematics of that
configuration in a ``MjData`` of its own, renders both eyes and JPEG-encodes them while the
control loop goes on. When the frame is due the site publishes it from its own thread (the
outbox is the site thread's): in lockstep it waits for the worker if the worker is not done
yet, so the recording repeats message for message (a frame's bytes depend on the captured
configuration only, its time on the schedule only). In realtime mode the control loop never
waits: a frame the worker has not finished goes out at the first tick after it is done
(counted as late), and a capture whose predecessor is still being rendered is skipped
(counted), so a worker that cannot keep up costs frames, never a deadline.

No frame is lost at the end: a capture is made only if its frame is due within the
scenario's duration, and the tick that reaches the duration waits for every frame still in
the worker. A fall changes nothing here (the robot site keeps stepping; the cameras keep
filming). A failure of the worker (no OpenGL for rendering, or an error while rendering)
reaches the site with that frame's result: it is logged with the site and the simulated
time, and the cameras go off for the rest of the run; the process goes on.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import wait as wait_for
from dataclasses import dataclass
from typing import Final, Protocol

import mujoco
import numpy as np

from sides.cameras import (
    FrameWorker,
    WorkerScheduling,
    jpeg_base64,
    publish_frame,
    worker_scheduling,
)
from sides.runtime import SiteContext
from sides.slave.robot import CAMERAS
from sides.units import NS_PER_MS, NS_PER_S

CAMERA_LATENCY_MS: Final[float] = 100.0
"""From a frame's capture to its publication, simulated ms (a whole number of physics ticks;
at most a camera period less one tick, or the first frames after the start are not sent)."""
#: The eyes of ``slave/camera/<eye>`` and their cameras in the model, in publication order.
EYES: Final[tuple[tuple[str, str], ...]] = (("left", CAMERAS[0]), ("right", CAMERAS[1]))
MS_PER_S: Final[float] = 1e3

#: One eye's frame: the eye and its JPEG, base64.
EyeFrame = tuple[str, str]


@dataclass(frozen=True)
class Capture:
    """What the renderer needs of one instant: the configuration, the image size, and when
    the frames are due (simulated ns)."""

    capture_ns: int
    due_ns: int
    width: int
    height: int
    qpos: np.ndarray


@dataclass(frozen=True)
class Rendered:
    """A capture's frames (eye, JPEG) in :data:`EYES` order, and the worker's wall time."""

    frames: tuple[EyeFrame, ...]
    render_ms: float


class NoRendererError(RuntimeError):
    """No renderer could be made here (no OpenGL): the cameras go off."""


class EyeRenderer(Protocol):
    """Renders both eyes of a capture; used by the worker's thread only."""

    def render(self, capture: Capture) -> tuple[EyeFrame, ...]:
        """Both eyes' JPEGs of ``capture``, in :data:`EYES` order."""
        ...

    def close(self) -> None:
        """Free what rendering holds (the GL context)."""
        ...


class MujocoEyes:
    """Both head cameras rendered by MuJoCo from a capture, in a ``MjData`` and a
    ``mujoco.Renderer`` of their own (the model is shared: MuJoCo only reads it).

    The renderer is made at the first capture, in the worker's thread, and made again when
    the image size changes; a failure to make it raises :class:`NoRendererError`.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self._renderer: mujoco.Renderer | None = None
        self._size = (0, 0)

    def render(self, capture: Capture) -> tuple[EyeFrame, ...]:
        renderer = self._renderer_for(capture.width, capture.height)
        m, d = self.model, self.data
        d.qpos[:] = capture.qpos
        mujoco.mj_kinematics(m, d)  # bodies and geoms of the captured configuration
        mujoco.mj_comPos(m, d)  # subtree centres of mass (cameras that track one)
        mujoco.mj_camlight(m, d)  # the cameras and the light
        frames = []
        for eye, camera in EYES:
            renderer.update_scene(d, camera=camera)
            frames.append((eye, jpeg_base64(renderer.render())))
        return tuple(frames)

    def _renderer_for(self, width: int, height: int) -> mujoco.Renderer:
        if self._renderer is None or self._size != (width, height):
            self.close()
            try:
                self._renderer = mujoco.Renderer(self.model, height, width)
            except Exception as exc:  # any GL failure means no cameras here
                raise NoRendererError(f"no OpenGL for rendering ({exc})") from exc
            self._size = (width, height)
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


#: Makes the renderer of a model (the seam through which tests give a scripted one).
RendererFactory = Callable[[mujoco.MjModel], EyeRenderer]


@dataclass(frozen=True)
class HeadCameraConfig:
    """The head cameras' pipeline (the scenario has their rate and image size)."""

    latency_ms: float = CAMERA_LATENCY_MS
    """From capture to publication, simulated ms (see :data:`CAMERA_LATENCY_MS`)."""
    renderer: RendererFactory = MujocoEyes
    """Makes what renders a capture (MuJoCo's offscreen renderer)."""
    scheduling: WorkerScheduling | None = None
    """The worker thread's scheduling; None: by the mode (:func:`~sides.cameras.worker_scheduling`:
    in realtime mode the lowest priority on the robot's own CPU)."""


#: The default pipeline.
HEAD_CAMERAS: Final = HeadCameraConfig()


class HeadCameras:
    """The head cameras of a robot site: :meth:`tick` at the end of every physics tick."""

    def __init__(
        self,
        ctx: SiteContext,
        model: mujoco.MjModel,
        tick_ns: int,
        config: HeadCameraConfig = HEAD_CAMERAS,
    ) -> None:
        """``ctx``'s scenario gives the rate, the size, the mode and the duration; ``tick_ns``
        is the physics tick, of which the latency must be a whole number.

        Raises:
            ValueError: the latency is negative or not a whole number of ticks.
        """
        latency_ns = round(config.latency_ms * NS_PER_MS)
        if latency_ns < 0 or latency_ns % tick_ns:
            raise ValueError(
                f"camera latency {config.latency_ms} ms: not a whole number >= 0 of the "
                f"{tick_ns / NS_PER_MS:g} ms physics tick"
            )
        self.ctx = ctx
        self.tick_ns = tick_ns
        self.latency_ns = latency_ns
        #: Lockstep waits for the worker when a frame is due; realtime never does.
        self.waits = ctx.scenario.mode == "lockstep"
        self._eyes = config.renderer(model)
        self._worker: FrameWorker[Capture, Rendered] = FrameWorker(
            f"{ctx.role}-cameras",
            self._render,
            on_exit=self._eyes.close,
            scheduling=config.scheduling or worker_scheduling(ctx.scenario.mode),
        )
        self._in_flight: deque[tuple[Capture, Future[Rendered]]] = deque()
        self.off = False  # the worker failed: no more frames this run
        self.frames_sent = 0
        self.frames_late = 0  # realtime: published after they were due
        self.frames_skipped = 0  # realtime: not captured, the worker was behind
        self._wait_ms = 0.0  # this step's longest wait for the worker
        self._render_ms = 0.0  # this step's longest render of a published capture
        self.configure()

    def configure(self) -> None:
        """Take the scenario's camera rate and size (at the start, and after an event)."""
        cams = self.ctx.scenario.slave.cameras
        self.period_ns = round(NS_PER_S / cams.rate_hz) if cams.rate_hz > 0 else 0
        self.width, self.height = int(cams.width), int(cams.height)

    @property
    def in_flight(self) -> int:
        """Captures whose frames are not published yet."""
        return len(self._in_flight)

    def tick(self, t_end_ns: int, qpos: np.ndarray) -> None:
        """A physics tick ended at ``t_end_ns`` in configuration ``qpos``: capture if a
        frame is due one latency from now, publish the frames due by now."""
        due_ns = t_end_ns + self.latency_ns
        period = self.period_ns
        if (
            period
            and not self.off
            and due_ns // period > (due_ns - self.tick_ns) // period
            and due_ns <= self.ctx.scenario.duration_ns
        ):
            self._capture(t_end_ns, due_ns, qpos)
        if self._in_flight:
            self._publish_due(t_end_ns, last=t_end_ns >= self.ctx.scenario.duration_ns)

    def _capture(self, t_ns: int, due_ns: int, qpos: np.ndarray) -> None:
        if not self.waits and self._in_flight and not self._in_flight[-1][1].done():
            self.frames_skipped += 1  # realtime, the worker a whole period behind
            return
        capture = Capture(t_ns, due_ns, self.width, self.height, qpos.copy())
        self._in_flight.append((capture, self._worker.submit(capture)))

    def _render(self, capture: Capture) -> Rendered:
        """The worker's job: both eyes of ``capture``, timed."""
        began = time.perf_counter()
        frames = self._eyes.render(capture)
        return Rendered(frames, (time.perf_counter() - began) * MS_PER_S)

    def _publish_due(self, t_ns: int, *, last: bool) -> None:
        """Publish, in capture order, the frames due by ``t_ns``; wait for the worker in
        lockstep and at the ``last`` tick of the run, else leave the unfinished for later."""
        while self._in_flight and self._in_flight[0][0].due_ns <= t_ns:
            capture, future = self._in_flight[0]
            if not future.done():
                if not (self.waits or last):
                    return
                began = time.perf_counter()
                wait_for([future])
                self._wait_ms = max(self._wait_ms, (time.perf_counter() - began) * MS_PER_S)
            self._in_flight.popleft()
            try:
                rendered = future.result()
            except Exception as exc:  # noqa: BLE001 - the worker's failure: cameras off
                self._turn_off(capture, exc)
                return
            if t_ns > capture.due_ns:
                self.frames_late += 1
            self._render_ms = max(self._render_ms, rendered.render_ms)
            for eye, jpeg in rendered.frames:
                publish_frame(self.ctx, eye, t_ns, capture.width, capture.height, jpeg)
                self.frames_sent += 1

    def _turn_off(self, capture: Capture, exc: BaseException) -> None:
        """The worker failed on ``capture``: say so with the simulated time, film no more."""
        log: logging.Logger = self.ctx.log
        t_s = capture.due_ns / NS_PER_S
        if isinstance(exc, NoRendererError):
            log.warning("head cameras off from t = %.3f s: %s", t_s, exc)
        else:
            log.error(
                "head cameras off from t = %.3f s: rendering the capture of t = %.3f s failed: %r",
                t_s,
                capture.capture_ns / NS_PER_S,
                exc,
                exc_info=exc,
            )
        self.off = True
        for _, future in self._in_flight:
            future.cancel()
        self._in_flight.clear()

    def take_timing(self) -> dict[str, float]:
        """The communication step's wall-clock values (``<site>/timing``), once the cameras
        have sent or tried anything: the longest wait for the worker and the longest render
        of a published capture (ms), and the run's late and skipped frames so far."""
        if not (self.frames_sent or self._in_flight or self.off or self.frames_skipped):
            return {}
        out = {
            "camera_wait_ms": self._wait_ms,
            "camera_render_ms": self._render_ms,
            "camera_frames_late": float(self.frames_late),
            "camera_frames_skipped": float(self.frames_skipped),
        }
        self._wait_ms = self._render_ms = 0.0
        return out

    def close(self) -> None:
        """Stop the worker (the frames it still renders are dropped, said when any) and free
        the renderer."""
        if self._in_flight:
            self.ctx.log.info(
                "head cameras: %d capture(s) not published (the run ended before they were due)",
                len(self._in_flight),
            )
        for _, future in self._in_flight:
            future.cancel()
        self._in_flight.clear()
        self._worker.close()


__all__ = [
    "CAMERA_LATENCY_MS",
    "EYES",
    "HEAD_CAMERAS",
    "Capture",
    "EyeRenderer",
    "HeadCameraConfig",
    "HeadCameras",
    "MujocoEyes",
    "NoRendererError",
    "Rendered",
]
