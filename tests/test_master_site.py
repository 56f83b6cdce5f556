"""The master site with the mobile haptic interface, stepped in-process (no bus).

- eq. (8) in the running site: a constant wrench applied in the physics gives the
  handle velocity f/B (K = 0) or the offset f/K (K > 0), also on a rotational axis;
- looped back without a robot: the master's own handle poses come back 280 ms
  later as the "robot hands"; the operator walks 3 m forward and back, the base
  follows, the handles stay in the workspace and no joint reaches a limit;
- camera frames (synthetic JPEGs) are decoded at the rate they arrive;
- bad hand poses from the link (NaN, non-unit quaternion, a 10 m jump) are
  rejected and counted, and the arms stay inside their limits;
- the tick is the model's time step and realtime mode's step: 20 steps of 1 ms give the
  same telemetry and per-tick samples as one 20 ms step.
"""

from __future__ import annotations

import base64
import io
import json
import math
import subprocess
import sys
from collections import deque
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from PIL import Image

from sides.bus.messages import CameraFrame, Pose, SlaveOut
from sides.geometry import quat_yaw
from sides.human.operator import Grip, Operator
from sides.master.config import CONFIG
from sides.master.device import ARMS
from sides.master.site import MasterMhi
from sides.master.workspace import workspace_contains
from sides.runtime import Inbound, SiteContext
from sides.scenario import Scenario
from sides.units import NS_PER_S
from tests.conftest import ROOT, SHARED_CHECKS, site_context, telewalk
from tests.support.master_site import STEP_NS, master_scenario

LOOPBACK_EXAMPLE = ROOT / "scenarios" / "examples" / "mhi-loopback.yaml"
ROUND_TRIP_NS = 280_000_000
#: Tolerance of the admittance checks in the running site: eq. (8) within 2 %.
ADMITTANCE_RTOL = 0.02
#: How close to a joint limit counts as hitting it.
LIMIT_MARGIN = 1e-3


class PushingOperator(Operator):
    """The scenario's operator, who still walks (body, head, grippers), but whose grip is a
    constant wrench ``push`` (6, world axes) at the right handle and nothing at the left."""

    def __init__(self, ctx: SiteContext) -> None:
        super().__init__(CONFIG.operator, ctx.scenario.master.operator)
        self.push = np.zeros(6)

    def grip(
        self,
        t_s: float,
        h_s: float,
        positions: Sequence[Sequence[float]],
        quats: Sequence[Sequence[float]],
        twists: Sequence[Sequence[float]],
    ) -> Grip:
        walked = super().grip(t_s, h_s, positions, quats, twists)
        push = tuple(self.push.tolist())
        return replace(walked, wrenches=tuple(push if a == "right" else (0.0,) * 6 for a in ARMS))


def _pushed_site(admittance: dict[str, float]) -> tuple[MasterMhi, PushingOperator]:
    """The master site whose handles a :class:`PushingOperator` holds, and that holder."""
    ctx = site_context("master", master_scenario(admittance))
    pushing = PushingOperator(ctx)
    return MasterMhi(ctx, holder=pushing), pushing


def _run(site: MasterMhi, seconds: float, inbox: list[Inbound] | None = None) -> None:
    for k in range(round(seconds * NS_PER_S / STEP_NS)):
        site.step(k * STEP_NS, STEP_NS, inbox or [])
        site.ctx.outbox.take()


@pytest.mark.parametrize(("stiffness", "force_n"), [(0.0, 10.0), (100.0, 10.0)], ids=["K=0", "K>0"])
def test_eq8_translation_in_the_running_site(stiffness: float, force_n: float) -> None:
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": stiffness}
    site, pushing = _pushed_site(adm)
    start = site._handle_pose("right").position.copy()
    pushing.push = np.array([force_n, 0, 0, 0, 0, 0])
    _run(site, 2.0)
    p0 = site._handle_pose("right").position.copy()
    _run(site, 0.5)
    p1 = site._handle_pose("right").position.copy()
    if stiffness == 0.0:
        v = (p1[0] - p0[0]) / 0.5
        assert v == pytest.approx(force_n / 50.0, rel=ADMITTANCE_RTOL)
    else:
        assert p1[0] - start[0] == pytest.approx(force_n / stiffness, rel=ADMITTANCE_RTOL)
    # Nothing pushes sideways: what remains is the servo's tracking error while the base
    # turns under the moving handle (well under 1 % of the way travelled).
    assert abs(p1[1] - start[1]) < 0.01 * abs(p1[0] - start[0])


@pytest.mark.parametrize(("stiffness", "torque_n_m"), [(0.0, 0.3), (2.0, 0.3)], ids=["K=0", "K>0"])
def test_eq8_rotation_in_the_running_site(stiffness: float, torque_n_m: float) -> None:
    adm = {
        "mass_kg": 2.0,
        "damping_Ns_per_m": 50.0,
        "inertia_kgm2": 0.02,
        "damping_Nms_per_rad": 1.0,
        "stiffness_Nm_per_rad": stiffness,
    }
    site, pushing = _pushed_site(adm)
    yaw_start = quat_yaw(site._handle_pose("right").quat)
    pushing.push = np.array([0, 0, 0, 0, 0, torque_n_m])
    _run(site, 1.5)
    y0 = quat_yaw(site._handle_pose("right").quat)
    _run(site, 0.5)
    y1 = quat_yaw(site._handle_pose("right").quat)
    if stiffness == 0.0:
        assert (y1 - y0) / 0.5 == pytest.approx(torque_n_m / 1.0, rel=ADMITTANCE_RTOL)
    else:
        assert y1 - yaw_start == pytest.approx(torque_n_m / stiffness, rel=ADMITTANCE_RTOL)


def _echo(site: MasterMhi, t_ns: int, seq: int) -> SlaveOut:
    """A "robot" that returns the master's own handle poses (world) as its hand poses."""
    poses = {}
    for arm in ARMS:
        p = site._handle_pose(arm)
        poses[arm] = Pose(position=tuple(p.position.tolist()), orientation=tuple(p.quat.tolist()))
    return SlaveOut(
        t_ns=t_ns,
        seq=seq,
        right=poses["right"],
        left=poses["left"],
        body=Pose(position=(0.0, 0.0, 0.0)),
        master_seq=-1,
        master_t_ns=-1,
    )


def test_looped_back_the_operator_walks_3_m_and_back_and_the_base_follows() -> None:
    speed_m_s, distance_m = 0.3, 3.0
    walk_s = distance_m / speed_m_s
    path = [
        {"t": 0.0, "x": 0.0},
        {"t": 1.0, "x": 0.0},
        {"t": 1.0 + walk_s, "x": distance_m},
        {"t": 2.0 + walk_s, "x": distance_m},
        {"t": 2.0 + 2 * walk_s, "x": 0.0},
    ]
    # The loop closes through the master's own position, 280 ms late: x_d(t) = x(t − T) + xΔ.
    # It needs the damping of a real delayed coupling; with the 1-DOF example's lighter
    # B = 40 N·s/m, K = 150 N/m it oscillates once the operator stops (and so would a
    # real device).
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 150.0, "stiffness_N_per_m": 300.0}
    site = MasterMhi(site_context("master", master_scenario(adm, path)))
    in_flight: deque[tuple[int, SlaveOut]] = deque()  # one pose per 20 ms: the link's 50 Hz
    base_x, body_x, worst_margin = [], [], math.inf
    n_steps = round((4.0 + 2 * walk_s) * NS_PER_S / STEP_NS)
    for k in range(n_steps):
        t = k * STEP_NS
        in_flight.append((t + ROUND_TRIP_NS, _echo(site, t, k)))
        inbox = []
        while in_flight and in_flight[0][0] < t + STEP_NS:
            due, msg = in_flight.popleft()
            inbox.append(Inbound("slave/out", max(due, t), msg, msg.encode()))
        site.step(t, STEP_NS, inbox)
        site.ctx.outbox.take()
        base = site.data.qpos[site.mhi.base.qpos_adr].copy()
        base_x.append(base[0])
        body_x.append(site.operator.body_pose((t + STEP_NS) / NS_PER_S).position[0])
        for arm in ARMS:
            p = site._handle_pose(arm).position
            assert workspace_contains(site.mhi, arm, p, base), (arm, t / NS_PER_S, p, base)
            idx = site.mhi.arms[arm]
            q = site.data.qpos[idx.qpos_adr]
            margin = float(np.min(np.minimum(q - idx.q_lower, idx.q_upper - q)))
            worst_margin = min(worst_margin, margin)
    assert worst_margin > LIMIT_MARGIN  # no joint limit hit
    # The operator leads, held back by the device through the delayed loop (a leader gives
    # way: sides.human.operator) but walking most of the path …
    assert max(body_x) - body_x[0] > 0.75 * distance_m
    # … and the base goes along with the operator's body …
    assert max(base_x) - base_x[0] > max(body_x) - body_x[0] - 0.3
    assert abs(body_x[-1] - body_x[0]) < 0.25 * distance_m  # the operator walks back …
    # … and the base with the operator
    assert abs((base_x[-1] - base_x[0]) - (body_x[-1] - body_x[0])) < 0.3


def _jpeg(width: int, height: int, shade: int) -> str:
    buf = io.BytesIO()
    Image.new("RGB", (width, height), (shade, 128, 255 - shade)).save(buf, format="JPEG")
    return base64.b64encode(buf.getvalue()).decode()


def test_camera_frames_are_decoded_at_the_rate_they_arrive() -> None:
    """Decoded off the control loop (sides.master.display), collected as they are done; the
    step that ends the run waits for the last of them, so its counts are exact."""
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": 100.0}
    rate_hz, seconds, w, h = 5.0, 2.0, 320, 240
    doc = master_scenario(adm).to_data()
    doc["duration_s"] = seconds
    site = MasterMhi(site_context("master", Scenario.model_validate(doc)))
    period_ns = round(NS_PER_S / rate_hz)
    sent = 0
    for k in range(round(seconds * NS_PER_S / STEP_NS)):
        t = k * STEP_NS
        inbox = []
        if t % period_ns == 0:
            for side in ("left", "right"):
                frame = CameraFrame(
                    t_ns=t, seq=sent, side=side, width=w, height=h, data=_jpeg(w, h, sent % 255)
                )
                inbox.append(Inbound(f"slave/camera/{side}", t, frame, frame.encode()))
                sent += 1
        site.step(t, STEP_NS, inbox)
        site.ctx.outbox.take()
    assert site.frames_received == sent == 2 * round(seconds * rate_hz)
    assert site.ctx.timing["frames_received"] == sent  # the run's last timing values
    assert site.frames_rejected == 0 and site.display.pending == 0
    assert site.hmd_view["left"].shape == (h, w, 3)
    site.close()


def test_bad_hand_poses_are_rejected_and_the_arms_stay_in_their_limits() -> None:
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": 100.0}
    site = MasterMhi(site_context("master", master_scenario(adm)))
    good = _echo(site, 0, 0)
    nan = good.model_copy(update={"seq": 1}).model_dump()
    nan["right"]["position"] = (float("nan"), 0.0, 0.0)
    skew = good.model_dump()
    skew["left"]["orientation"] = (0.9, 0.1, 0.0, 0.0)
    jump = good.model_dump()
    x, y, z = good.right.position
    jump["right"]["position"] = (x + 10.0, y, z)

    def unchecked(doc: dict) -> SlaveOut:  # what a decoder would never let through
        arms = {a: Pose.model_construct(**doc[a]) for a in ("right", "left", "body")}
        return SlaveOut.model_construct(**(doc | arms))

    bad = [unchecked(nan), unchecked(skew), SlaveOut(**jump)]
    for k in range(100):
        t = k * STEP_NS
        inbox = [Inbound("slave/out", t, good.model_copy(update={"t_ns": t}), b"")]
        if 20 <= k < 20 + len(bad):
            msg = bad[k - 20].model_copy(update={"t_ns": t + 1})
            inbox.append(Inbound("slave/out", t, msg, b""))
        site.step(t, STEP_NS, inbox)
        site.ctx.outbox.take()
        for arm in ARMS:
            idx = site.mhi.arms[arm]
            q = site.data.qpos[idx.qpos_adr]
            assert np.all(q >= idx.q_lower - 1e-9) and np.all(q <= idx.q_upper + 1e-9)
    counts = site.ctx.timing
    assert counts["hand_pose.right.invalid"] >= 1
    assert counts["hand_pose.left.invalid"] >= 1
    assert counts["hand_pose.right.jump"] >= 1
    hand = site._handle_pose("right").position
    assert np.linalg.norm(hand - np.asarray(good.right.position)) < 0.05  # never followed the jump


def test_the_master_site_runs_as_a_process_over_the_link(tmp_path: Path) -> None:
    """``telewalk run`` of the master site with the loopback robot: processes, bus, link.

    A shortened ``mhi-loopback`` example: the operator walks 1 m forward; the run
    completes, passes the shared contract check, and the recording shows the base
    following and the hand poses coming back one round trip late.
    """
    doc = yaml.safe_load(LOOPBACK_EXAMPLE.read_text())
    doc["duration_s"] = 6
    doc["master"]["operator"]["path"] = [
        {"t": 0, "x": 0.0},
        {"t": 1, "x": 0.0},
        {"t": 4.5, "x": 1.0},
    ]
    scenario = tmp_path / "loopback.yaml"
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = tmp_path / "run"
    done = telewalk("run", str(scenario), "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr[-2000:]
    if (SHARED_CHECKS / "check_run.py").is_file():  # the workplace's contract check
        check = subprocess.run(
            [sys.executable, str(SHARED_CHECKS / "check_run.py"), str(out)],
            capture_output=True,
            text=True,
            check=False,
        )
        assert check.returncode == 0, check.stdout + check.stderr
    base_x = []
    with (out / "run.mcap").open("rb") as fh:
        for _s, channel, message in make_reader(fh).iter_messages():
            if channel.topic == "master/telemetry":
                base_x.append(json.loads(message.data)["values"]["base_pose"][0])
    assert base_x[-1] - base_x[0] > 0.8  # the base walked along
    # The loopback's synthetic camera frames (both eyes, 5 Hz) crossed the link and were
    # decoded: all but those still in flight at the end and the few the link lost.
    frames = 0.0
    with (out / "run.mcap").open("rb") as fh:
        for _s, _channel, message in make_reader(fh).iter_messages(topics=["master/timing"]):
            frames = json.loads(message.data)["values"]["frames_received"]
    rate_hz = doc.get("slave", {}).get("cameras", {}).get("rate_hz", 5.0)
    expected = 2 * rate_hz * (doc["duration_s"] - 0.2)
    assert 0.9 * expected <= frames <= expected + 2
    metrics = json.loads((out / "metrics.json").read_text())
    # 2 × 140 ms of link, plus up to one 20 ms step before the loopback sends the pose back
    assert 270.0 <= metrics["rtt_measured_ms"] <= 320.0


def test_scenario_events_script_the_grippers_and_the_head() -> None:
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": 100.0}
    site = MasterMhi(site_context("master", master_scenario(adm)))
    _run(site, 0.1)
    site.ctx.scenario = site.ctx.scenario.apply_set(
        {"master.operator.gripper.right": 0.2, "master.operator.head.yaw_rad": 0.3}
    )
    site.on_set({})
    site.step(5 * STEP_NS, STEP_NS, [])  # the step after the 0.1 s already run
    outs = [m for key, m in site.ctx.outbox.take() if key == "master/out"]
    assert outs and outs[-1].right.gripper == pytest.approx(0.2)
    assert outs[-1].left.gripper == pytest.approx(1.0)
    w, _, _, z = outs[-1].head
    assert 2 * math.atan2(z, w) == pytest.approx(0.3, abs=1e-6)  # the head turned 0.3 rad


def test_the_tick_is_the_model_time_step_and_the_realtime_step() -> None:
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": 100.0}
    site = MasterMhi(site_context("master", master_scenario(adm)))
    assert MasterMhi.realtime_step_ns == MasterMhi.TICK_NS
    assert round(site.model.opt.timestep * NS_PER_S) == MasterMhi.TICK_NS
    with pytest.raises(ValueError, match="whole number"):
        site.step(0, MasterMhi.TICK_NS // 2, [])


def test_stepping_tick_by_tick_is_stepping_by_communication_steps() -> None:
    """Realtime mode's 20 × 1 ms steps: the same telemetry (count and values) and per-tick
    samples as lockstep's one 20 ms step."""
    adm = {"mass_kg": 2.0, "damping_Ns_per_m": 50.0, "stiffness_N_per_m": 100.0}
    path = [{"t": 0.0, "x": 0.0}, {"t": 10.0, "x": 3.0}]
    coarse = MasterMhi(site_context("master", master_scenario(adm, path)))
    fine = MasterMhi(site_context("master", master_scenario(adm, path)))
    tick = MasterMhi.TICK_NS
    steps = 10

    def run(site: MasterMhi, h_ns: int) -> tuple[list[Any], int]:
        published, samples = [], 0
        for k in range(steps * STEP_NS // h_ns):
            site.step(k * h_ns, h_ns, [])
            published += site.ctx.outbox.take()
            samples += len(site.ctx.samples.pop("tick_ms", []))
            assert len(site.ctx.samples.pop("mj_step_ms", [])) == h_ns // tick
        return published, samples

    (coarse_out, coarse_samples), (fine_out, fine_samples) = run(coarse, STEP_NS), run(fine, tick)
    telemetry = [
        [m for key, m in out if key.endswith("telemetry")] for out in (coarse_out, fine_out)
    ]
    assert len(telemetry[0]) == len(telemetry[1]) == steps
    assert [m.t_ns for m in telemetry[0]] == [m.t_ns for m in telemetry[1]]
    assert [m.values for m in telemetry[0]] == [m.values for m in telemetry[1]]
    assert coarse_samples == fine_samples == steps * STEP_NS // tick
    outs = [[m for key, m in out if key == "master/out"] for out in (coarse_out, fine_out)]
    assert [m.t_ns for m in outs[0]] == [m.t_ns for m in outs[1]]
