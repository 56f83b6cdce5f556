"""sides.slave.head_cameras: the robot's head cameras off the control loop.

Driven tick by tick with a scripted renderer (the pipeline's ``renderer`` seam) whose "JPEG"
names the capture it shows: the frames go out at the camera rate, in order, showing the
configuration one latency earlier; lockstep waits for a slow worker and so repeats exactly;
realtime never waits; the end of a run loses no frame; a failing worker turns the cameras off
with a log line. The last test runs the real thing, MuJoCo's renderer in the robot site's
process, twice: the same recording, frames included."""

from __future__ import annotations

import base64
import io
import json
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from PIL import Image

from orchestrator.compare import compare_recordings
from sides.bus.messages import CameraFrame, Decoder
from sides.runtime import SiteContext
from sides.scenario import Scenario
from sides.slave.config import CONFIG
from sides.slave.head_cameras import (
    Capture,
    EyeFrame,
    HeadCameraConfig,
    HeadCameras,
    NoRendererError,
)
from sides.slave.site import SlaveHrp2
from sides.units import NS_PER_MS, NS_PER_S
from tests.conftest import ROOT, site_context, telewalk
from tests.support.robot_site import STEP_NS, robot_scenario

#: The physics tick the cameras are driven by.
TICK_NS = NS_PER_MS
RATE_HZ = 5.0
PERIOD_NS = round(NS_PER_S / RATE_HZ)
LATENCY_MS = 100.0
LATENCY_NS = round(LATENCY_MS * NS_PER_MS)
DURATION_S = 1.0
#: A worker slower than a camera period of ticks driven without pause.
SLOW_RENDER_S = 0.03
#: How long a test waits for a worker before it calls it stuck, s.
STUCK_S = 10.0
#: A model with one slide joint: its qpos[0] is the simulated time of the tick, s.
TINY_MODEL = (
    "<mujoco><worldbody><body><joint type='slide'/><geom size='0.1'/></body></worldbody></mujoco>"
)
#: A waist height the standing robot is always below: it has fallen from the first step on.
FALLEN_AT_ANY_HEIGHT_M = 5.0
STANDING = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"


class ScriptedEyes:
    """A renderer whose frames say which capture they show (``capture ns:qpos[0]``),
    optionally slow, failing from some capture on, or held (from capture ``gate_from`` on,
    counted from 1) until ``gate`` is set."""

    def __init__(
        self,
        model: mujoco.MjModel | None = None,
        *,
        delay_s: float = 0.0,
        fail_from: int | None = None,
        error: Exception | None = None,
        gate: threading.Event | None = None,
        gate_from: int = 1,
    ) -> None:
        self.delay_s = delay_s
        self.gate_from = gate_from
        self.fail_from = fail_from
        self.error = error or RuntimeError("the GL context was lost")
        self.gate = gate
        self.renders = 0
        self.closed_in: int | None = None

    def render(self, capture: Capture) -> tuple[EyeFrame, ...]:
        if self.gate is not None and self.renders + 1 >= self.gate_from:
            self.gate.wait(STUCK_S)
        time.sleep(self.delay_s)
        self.renders += 1
        if self.fail_from is not None and self.renders >= self.fail_from:
            raise self.error
        name = f"{capture.capture_ns}:{capture.qpos[0]:.3f}"
        return (("left", f"L{name}"), ("right", f"R{name}"))

    def close(self) -> None:
        self.closed_in = threading.get_ident()


def cameras_ctx(mode: str = "lockstep", duration_s: float = DURATION_S) -> SiteContext:
    doc = robot_scenario().to_data()
    doc |= {"mode": mode, "duration_s": duration_s}
    doc["slave"]["cameras"] = {"rate_hz": RATE_HZ, "width": 32, "height": 24}
    return site_context("slave", Scenario.model_validate(doc))


def make_cameras(
    ctx: SiteContext, eyes: ScriptedEyes | None = None, latency_ms: float = LATENCY_MS
) -> tuple[HeadCameras, ScriptedEyes]:
    made: list[ScriptedEyes] = []

    def factory(model: mujoco.MjModel) -> ScriptedEyes:
        made.append(eyes or ScriptedEyes(model))
        return made[0]

    config = HeadCameraConfig(latency_ms=latency_ms, renderer=factory)
    cams = HeadCameras(ctx, mujoco.MjModel.from_xml_string(TINY_MODEL), TICK_NS, config)
    return cams, made[0]


def run_ticks(cams: HeadCameras, start_ns: int, end_ns: int) -> None:
    """Tick the cameras over (start, end], the configuration's qpos[0] the time in s."""
    qpos = np.zeros(1)
    for t_end in range(start_ns + TICK_NS, end_ns + 1, TICK_NS):
        qpos[0] = t_end / NS_PER_S
        cams.tick(t_end, qpos)


def frames_of(ctx: SiteContext) -> list[CameraFrame]:
    return [msg for key, msg in ctx.outbox.take() if isinstance(msg, CameraFrame)]


def test_frames_go_out_at_the_camera_rate_showing_the_scene_one_latency_earlier() -> None:
    ctx = cameras_ctx()
    cams, _ = make_cameras(ctx)
    run_ticks(cams, 0, round(DURATION_S * NS_PER_S))
    frames = frames_of(ctx)
    due = [k * PERIOD_NS for k in range(1, round(DURATION_S * RATE_HZ) + 1)]
    assert [f.t_ns for f in frames] == [t for t in due for _ in ("left", "right")]
    assert [f.side for f in frames] == ["left", "right"] * len(due)
    assert [f.seq for f in frames[::2]] == list(range(len(due)))
    for frame in frames:  # each shows the capture one latency before it goes out
        captured_ns = frame.t_ns - LATENCY_NS
        assert frame.data == f"{frame.side[0].upper()}{captured_ns}:{captured_ns / NS_PER_S:.3f}"
    assert cams.in_flight == 0 and cams.frames_sent == len(frames)
    cams.close()


def test_latency_zero_renders_the_frame_of_the_tick_itself() -> None:
    ctx = cameras_ctx()
    cams, _ = make_cameras(ctx, latency_ms=0.0)
    run_ticks(cams, 0, 2 * PERIOD_NS)
    assert [f.data for f in frames_of(ctx)][::2] == [
        f"L{t}:{t / NS_PER_S:.3f}" for t in (PERIOD_NS, 2 * PERIOD_NS)
    ]
    cams.close()


def test_lockstep_waits_for_a_slow_worker_and_gives_the_same_frames() -> None:
    """The frames do not depend on how fast the worker is: lockstep repeats exactly."""
    fast_ctx, slow_ctx = cameras_ctx(), cameras_ctx()
    fast, _ = make_cameras(fast_ctx)
    slow, eyes = make_cameras(slow_ctx, ScriptedEyes(delay_s=SLOW_RENDER_S))
    end_ns = round(DURATION_S * NS_PER_S)
    run_ticks(fast, 0, end_ns)
    run_ticks(slow, 0, end_ns)
    assert eyes.renders == round(DURATION_S * RATE_HZ)
    assert [m.model_dump() for m in frames_of(fast_ctx)] == [
        m.model_dump() for m in frames_of(slow_ctx)
    ]
    assert slow.take_timing()["camera_wait_ms"] > 0.0
    fast.close()
    slow.close()


def test_the_end_of_the_run_loses_no_frame() -> None:
    """Realtime mode (which otherwise never waits): the last capture is still in the worker
    when the run reaches its duration, and that tick waits for it; a capture whose frame
    would be due after the end is not made at all."""
    ctx = cameras_ctx("realtime")
    gate = threading.Event()
    captures = round(DURATION_S * RATE_HZ)
    cams, eyes = make_cameras(ctx, ScriptedEyes(gate=gate, gate_from=captures))
    end_ns = round(DURATION_S * NS_PER_S)
    qpos = np.zeros(1)
    for t_end in range(TICK_NS, end_ns, TICK_NS):
        qpos[0] = t_end / NS_PER_S
        cams.tick(t_end, qpos)
        made = (t_end + LATENCY_NS) // PERIOD_NS if (t_end + LATENCY_NS) % PERIOD_NS == 0 else 0
        deadline = time.perf_counter() + STUCK_S
        while 0 < made < captures and eyes.renders < made and time.perf_counter() < deadline:
            time.sleep(0.001)  # the worker in time for every frame but the last
    assert cams.in_flight == 1  # the last capture, held in the worker
    threading.Timer(SLOW_RENDER_S, gate.set).start()
    began = time.perf_counter()
    cams.tick(end_ns, qpos)
    assert time.perf_counter() - began >= SLOW_RENDER_S / 2  # waited for it
    frames = frames_of(ctx)
    assert cams.in_flight == 0 and cams.frames_late == 0
    assert [f.t_ns for f in frames[::2]] == [k * PERIOD_NS for k in range(1, captures + 1)]
    assert frames[-1].data == f"R{end_ns - LATENCY_NS}:{(end_ns - LATENCY_NS) / NS_PER_S:.3f}"
    cams.tick(end_ns + TICK_NS, qpos)  # after the end (a realtime site's last tick may be)
    assert cams.in_flight == 0
    cams.close()


def test_realtime_never_waits_a_late_frame_goes_out_when_done() -> None:
    """A worker held past a frame's due time: the ticks go on without it, the next capture
    is skipped (the worker is a period behind), and the frame goes out at the first tick
    after the worker is done, counted as late."""
    ctx = cameras_ctx("realtime", duration_s=60.0)
    gate = threading.Event()
    cams, _ = make_cameras(ctx, ScriptedEyes(gate=gate))
    try:
        began = time.perf_counter()
        run_ticks(cams, 0, 2 * PERIOD_NS)  # past the first frame's due time and a capture
        assert time.perf_counter() - began < STUCK_S / 2  # did not wait for the worker
        assert frames_of(ctx) == [] and cams.in_flight == 1
        assert cams.frames_skipped == 1
    finally:
        gate.set()
    deadline = time.perf_counter() + STUCK_S
    t_ns = 2 * PERIOD_NS
    frames: list[CameraFrame] = []
    while not frames and time.perf_counter() < deadline:
        t_ns += TICK_NS
        time.sleep(0.001)  # ticks at the wall clock's pace, the worker now free
        cams.tick(t_ns, np.zeros(1))
        frames = frames_of(ctx)
    assert [f.t_ns for f in frames] == [t_ns, t_ns]  # out at the tick after the worker
    assert [f.data for f in frames] == [f"L{LATENCY_NS}:0.100", f"R{LATENCY_NS}:0.100"]
    assert cams.frames_late == 1 and cams.in_flight == 0
    cams.close()


def test_a_failing_worker_turns_the_cameras_off_with_a_log_line(
    caplog: pytest.LogCaptureFixture,
) -> None:
    ctx = cameras_ctx()
    cams, _ = make_cameras(ctx, ScriptedEyes(fail_from=2))
    run_ticks(cams, 0, round(DURATION_S * NS_PER_S))  # the ticks go on after the failure
    frames = frames_of(ctx)
    assert [f.t_ns for f in frames] == [PERIOD_NS, PERIOD_NS]  # the first capture only
    assert cams.off and cams.in_flight == 0
    error = next(r for r in caplog.records if "head cameras off" in r.getMessage())
    assert error.levelname == "ERROR"
    assert "from t = 0.400 s" in error.getMessage()
    assert "capture of t = 0.300 s" in error.getMessage()
    assert "GL context was lost" in error.getMessage()
    cams.close()


def test_no_opengl_turns_the_cameras_off_with_a_warning(caplog: pytest.LogCaptureFixture) -> None:
    ctx = cameras_ctx()
    eyes = ScriptedEyes(fail_from=1, error=NoRendererError("no OpenGL for rendering"))
    cams, _ = make_cameras(ctx, eyes)
    run_ticks(cams, 0, round(DURATION_S * NS_PER_S))
    assert frames_of(ctx) == [] and cams.off
    warning = next(r for r in caplog.records if "head cameras off" in r.getMessage())
    assert warning.levelname == "WARNING" and "no OpenGL" in warning.getMessage()
    assert eyes.renders == 1  # no capture after the failure
    cams.close()


def test_close_stops_the_worker_and_frees_the_renderer_in_its_thread() -> None:
    ctx = cameras_ctx(duration_s=60.0)
    cams, eyes = make_cameras(ctx, ScriptedEyes(delay_s=SLOW_RENDER_S))
    run_ticks(cams, 0, PERIOD_NS - LATENCY_NS // 2)  # a capture in flight, not due yet
    assert cams.in_flight == 1
    cams.close()
    assert cams.in_flight == 0
    assert eyes.closed_in is not None and eyes.closed_in != threading.get_ident()


def test_the_robot_site_films_on_after_a_fall() -> None:
    """The site ticks the cameras every physics tick, falls or not (a fall is sticky but the
    site keeps stepping): every frame of the run goes out, the timing says what it cost."""
    ctx = cameras_ctx()
    eyes = ScriptedEyes()
    site = SlaveHrp2(
        ctx,
        CONFIG.model_copy(update={"fall_waist_height_m": FALLEN_AT_ANY_HEIGHT_M}),
        cameras=HeadCameraConfig(renderer=lambda _model: eyes),
    )
    frames: list[CameraFrame] = []
    for k in range(round(DURATION_S * NS_PER_S / STEP_NS)):
        site.step(k * STEP_NS, STEP_NS, [])
        frames += frames_of(ctx)
        timing, ctx.timing = ctx.timing, {}
    site.close()
    assert site.fell
    due = [k * PERIOD_NS for k in range(1, round(DURATION_S * RATE_HZ) + 1)]
    assert [f.t_ns for f in frames[::2]] == due
    assert eyes.renders == len(due)
    assert {"camera_wait_ms", "camera_render_ms", "camera_frames_late"} <= set(timing)


@pytest.mark.parametrize("latency_ms", [-1.0, 0.5])
def test_a_latency_of_no_whole_number_of_ticks_is_refused(latency_ms: float) -> None:
    with pytest.raises(ValueError, match="camera latency"):
        make_cameras(cameras_ctx(), latency_ms=latency_ms)


def test_two_runs_with_the_robots_cameras_give_the_same_recording(tmp_path: Path) -> None:
    """``mhi-hrp2-standing`` shortened, both sites over the link, MuJoCo rendering in the
    robot's worker: the recordings are the same message for message (the frames' bytes
    included), the frames show the scene, and the report counts them exactly."""
    doc = yaml.safe_load(STANDING.read_text())
    doc["duration_s"] = 2
    scenario = tmp_path / "standing.yaml"
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    for name in ("a", "b"):
        done = telewalk("run", str(scenario), "--out", str(tmp_path / name), "--no-progress")
        assert done.returncode == 0, done.stderr[-2000:]
    assert compare_recordings(tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap") == []
    decoder = Decoder()
    frames: list[CameraFrame] = []
    with (tmp_path / "a" / "run.mcap").open("rb") as fh:
        for _s, channel, message in make_reader(fh).iter_messages():
            if channel.topic.startswith("slave/camera/"):
                frame = decoder.decode(channel.topic, message.data)
                assert isinstance(frame, CameraFrame)
                frames.append(frame)
    rate_hz = doc["slave"]["cameras"]["rate_hz"]
    assert len(frames) == 2 * round(doc["duration_s"] * rate_hz) > 0
    image = np.asarray(Image.open(io.BytesIO(base64.b64decode(frames[-1].data))))
    assert image.shape == (frames[-1].height, frames[-1].width, 3)
    assert image.std() > 5.0, "the camera image is blank"
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert metrics["camera_frames_sent"] == len(frames)
    # Received: every frame due at the master within the run (140 ms of link, < 1 % loss).
    assert len(frames) - 4 <= metrics["camera_frames_received"] <= len(frames)
    assert metrics["camera_frames_rejected"] == 0
