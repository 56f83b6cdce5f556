"""``telewalk render RUN.mcap --out run.mp4``: the run as people watch it, replayed from the
recording alone.

The recording holds both sites' configurations at the link rate: the robot's whole ``qpos``
(``slave/telemetry``) and the operator's device, its two arms' joints and its base
(``q_right``, ``q_left``, ``base_pose`` in ``master/telemetry``). Each video frame takes the
latest sample at its time, sets the models' configurations (``mj_forward``) and renders them
headless (``MUJOCO_GL=egl``) side by side: the operator's site on the left, the robot's on the
right, a camera following each body. The simulated time and the forces are written over the
frames: the force the robot's right wrist measures and the collaborator's on both hands.
MuJoCo has no notion of the recording's rate, so a frame between two samples shows the
earlier one.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; must precede MuJoCo's import

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from orchestrator.replay import MASTER_ARM_JOINTS, MASTER_BASE_POSE, ROBOT_QPOS, master_qpos
from orchestrator.report import RunData, read_run
from sides.master.device import default_mhi
from sides.slave.robot import HumanoidModel
from sides.units import NS_PER_S

FPS = 25
"""Frames per second of the video (the recording has 50 samples per second)."""
VIEW_WIDTH_PX = 480
VIEW_HEIGHT_PX = 360
"""One site's view; the video is two of them side by side."""
CAMERA_DISTANCE_M = 3.2
CAMERA_AZIMUTH_DEG = 120.0
CAMERA_ELEVATION_DEG = -15.0
"""The free camera that follows each site's body: its distance and its angles."""
TEXT_MARGIN_PX = 8
TEXT_LINE_PX = 16


class RenderError(Exception):
    """The recording cannot be rendered (the message says why)."""


@dataclass
class _Site:
    """One site's model, its data, its renderer and its camera."""

    model: mujoco.MjModel
    data: mujoco.MjData
    renderer: Any
    camera: mujoco.MjvCamera

    @classmethod
    def of(cls, model: mujoco.MjModel) -> _Site:
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.distance = CAMERA_DISTANCE_M
        camera.azimuth = CAMERA_AZIMUTH_DEG
        camera.elevation = CAMERA_ELEVATION_DEG
        try:
            renderer = mujoco.Renderer(model, VIEW_HEIGHT_PX, VIEW_WIDTH_PX)
        except Exception as exc:
            raise RenderError(f"no OpenGL for headless rendering (MUJOCO_GL=egl): {exc}") from exc
        return cls(model, mujoco.MjData(model), renderer, camera)

    def frame(self, qpos: np.ndarray, lookat_xy: np.ndarray) -> np.ndarray:
        """The site at ``qpos``, the camera looking at ``lookat_xy`` (m, world)."""
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)
        self.camera.lookat[:] = (float(lookat_xy[0]), float(lookat_xy[1]), 0.7)
        self.renderer.update_scene(self.data, camera=self.camera)
        return np.asarray(self.renderer.render())

    def close(self) -> None:
        self.renderer.close()


def _series(data: RunData, site: str, name: str) -> tuple[np.ndarray, list[Any]]:
    """A telemetry signal's sample times (ns) and values, in time order."""
    samples = data.telemetry.get(site, {}).get(name, [])
    return np.array([t for t, _ in samples], dtype=np.int64), [v for _, v in samples]


def _at(times_ns: np.ndarray, values: list[Any], t_ns: int) -> Any | None:
    """The latest value sampled at or before ``t_ns`` (None before the first)."""
    i = int(np.searchsorted(times_ns, t_ns, side="right")) - 1
    return values[i] if i >= 0 else None


def _overlay(image: np.ndarray, lines: list[str]) -> np.ndarray:
    """``lines`` written at the top left of ``image``, white on a dark band."""
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    band = TEXT_MARGIN_PX * 2 + TEXT_LINE_PX * len(lines)
    draw.rectangle((0, 0, picture.width, band), fill=(0, 0, 0))
    for i, line in enumerate(lines):
        draw.text((TEXT_MARGIN_PX, TEXT_MARGIN_PX + i * TEXT_LINE_PX), line, fill=(255, 255, 255))
    return np.asarray(picture)


def _norm(value: Any | None) -> str:
    return "–" if value is None else f"{float(np.linalg.norm(np.asarray(value)[:3])):5.1f} N"


def render(recording: Path, out: Path, fps: int = FPS) -> int:
    """Write the video of ``recording`` to ``out`` (H.264 in MP4); returns its frame count."""
    import av

    if not recording.is_file():
        raise RenderError(f"{recording}: no such recording")
    data = read_run(recording)
    robot_t, robot_q = _series(data, "slave", ROBOT_QPOS)
    if not robot_q:
        raise RenderError(
            f"{recording}: the robot's configuration (slave telemetry 'qpos') is not recorded; "
            "it is from before telewalk recorded it, or its robot is not the hrp2"
        )
    base_t, base_q = _series(data, "master", MASTER_BASE_POSE)
    right_t, right_q = _series(data, "master", MASTER_ARM_JOINTS["right"])
    left_t, left_q = _series(data, "master", MASTER_ARM_JOINTS["left"])
    force_t, force_v = _series(data, "slave", "hand_force_right")
    person = {h: _series(data, "slave", f"person_force_{h}") for h in ("right", "left")}
    robot = HumanoidModel()
    mhi = default_mhi() if base_q else None
    sites = [_Site.of(robot.model)]
    if mhi is not None:
        sites.insert(0, _Site.of(mhi.model))
    qpos0_master = mhi.make_data().qpos.copy() if mhi is not None else None
    end_ns = int(robot_t[-1])
    step_ns = round(NS_PER_S / fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = 0
    try:
        with av.open(str(out), mode="w") as container:
            stream = container.add_stream("libx264", rate=fps)
            stream.width = VIEW_WIDTH_PX * len(sites)
            stream.height = VIEW_HEIGHT_PX
            stream.pix_fmt = "yuv420p"
            for t_ns in range(int(robot_t[0]), end_ns + 1, step_ns):
                views = []
                if mhi is not None and qpos0_master is not None:
                    base, right, left = (
                        _at(base_t, base_q, t_ns),
                        _at(right_t, right_q, t_ns),
                        _at(left_t, left_q, t_ns),
                    )
                    if base is not None and right is not None and left is not None:
                        q = master_qpos(mhi, base, right, left, qpos0_master)
                        view = sites[0].frame(q, np.asarray(base)[:2])
                    else:
                        view = np.zeros((VIEW_HEIGHT_PX, VIEW_WIDTH_PX, 3), dtype=np.uint8)
                    views.append(_overlay(view, ["operator (master site)"]))
                q_robot = np.asarray(_at(robot_t, robot_q, t_ns), dtype=float)
                view = sites[-1].frame(q_robot, q_robot[:2])
                lines = [
                    f"robot (slave site)   t = {t_ns / NS_PER_S:6.2f} s",
                    f"right wrist force {_norm(_at(force_t, force_v, t_ns))}",
                    "collaborator "
                    + ", ".join(f"{h} {_norm(_at(*person[h], t_ns))}" for h in ("right", "left")),
                ]
                views.append(_overlay(view, lines))
                frame = av.VideoFrame.from_ndarray(np.hstack(views), format="rgb24")
                for packet in stream.encode(frame):
                    container.mux(packet)
                frames += 1
            for packet in stream.encode():
                container.mux(packet)
    finally:
        for site in sites:
            site.close()
    return frames
