"""The robot site (slave.robot: hrp2), stepped in-process: it stands, holding hands with the
collaborator, balanced by the Stack of Tasks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sides.scenario import Scenario
from sides.slave.config import SlaveSiteConfig
from sides.slave.robot import HALF_SITTING
from sides.slave.site import SlaveHrp2
from sides.slave.soles import foot_tilt_rad
from sides.units import NS_PER_S
from tests.conftest import ROOT, site_context, telewalk
from tests.support.robot_site import (
    FOOT_TILT_MAX_RAD,
    STEP_NS,
    ZMP_MARGIN_MIN_M,
    robot_scenario,
    walking_scenario,
)

BOTH_SITES = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"
#: A footprint at least this far ahead of the foot's previous one is a step forward, m.
MIN_STEP_FORWARD_M = 0.01


def test_the_robot_stands_holding_hands_with_the_collaborator() -> None:
    site = SlaveHrp2(site_context("slave", robot_scenario()))
    waist0 = site.sim.site_xpos[site.robot.waist_site_id].copy()
    margins, tilts = [], []
    for k in range(round(5.0 * NS_PER_S / STEP_NS)):
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()
        margins.append(site.zmp_margin_m)
        tilts.append(max(foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")))
    assert not site.fell
    assert min(margins) >= ZMP_MARGIN_MIN_M
    assert max(tilts) < FOOT_TILT_MAX_RAD
    waist = site.sim.site_xpos[site.robot.waist_site_id]
    assert np.linalg.norm(waist - waist0) < 0.02
    assert site.ctx.timing["sot_solve_ms"] > 0.0


#: The collaborator's push-pull: a sine of the person's body (the leader), ramped in over
#: the first seconds, with a stiff grip and the person's force capped at 30 N per hand (the
#: ±30 N the robot must stand; uncapped, the grip's spring gives 40–50 N spikes whenever a
#: hand reaches the edge of its workspace). The amplitude is what makes the grip reach the
#: cap: with both hands in one level of the stack they give way more than with the right hand
#: above the left, and at 0.15 m the person's force peaked at 27.7 N.
PUSH_PULL_AMPLITUDE_M = 0.18
PUSH_PULL_FREQUENCY_HZ = 0.5
PUSH_PULL_RAMP_S = 2.0
PUSH_PULL_STIFFNESS_N_PER_M = 300.0
PATH_SAMPLE_S = 0.05
PUSH_PULL_FORCE_N = 30.0
#: A leader who holds to its path (a person pushing through), N·s/m: the push-pull reaches
#: its force whatever the robot does.
FIRM_LEADER_DAMPING_NS_PER_M = 1.0e5


def _from_half_sitting() -> SlaveSiteConfig:
    """The robot site starting with half-sitting's hanging arms (not ``hold_hands``): for the
    tests of the stack and of eq. (7) measured from there, which push a hand straight up. From
    ``hold_hands`` an upright hand rises about 0.15 m before the elbow's flexion limit stops
    it (sides/slave/model/hrp2.xml), so a 20 N push-up for 0.7 s ends at the arm's edge and
    the left hand pulled up at 100 N stays within 2.5 cm of its reference."""
    return SlaveSiteConfig(start_keyframe=HALF_SITTING)


def _push_pull_site(duration_s: float) -> SlaveHrp2:
    from sides.slave.collaborator import CollaboratorConfig
    from sides.slave.config import SlaveSiteConfig

    # a person who pushes through: the push-pull is the test's stimulus, ±30 N at the hands
    person = CollaboratorConfig(
        max_force_N=PUSH_PULL_FORCE_N, leader_body_damping_Ns_per_m=FIRM_LEADER_DAMPING_NS_PER_M
    )
    return SlaveHrp2(
        site_context("slave", _push_pull(duration_s)), SlaveSiteConfig(collaborator=person)
    )


def _push_pull(duration_s: float) -> Scenario:
    """The robot site, the collaborator leading a push-pull along x (sampled as waypoints)."""
    start = 1.0
    path = [{"t": 0.0, "x": 0.0}]
    for i in range(round((duration_s + 1.0) / PATH_SAMPLE_S)):
        t = i * PATH_SAMPLE_S
        ramp = min(1.0, t / PUSH_PULL_RAMP_S)
        x = PUSH_PULL_AMPLITUDE_M * ramp * np.sin(2 * np.pi * PUSH_PULL_FREQUENCY_HZ * t)
        path.append({"t": start + t, "x": float(x)})
    doc = robot_scenario().to_data()
    doc["duration_s"] = duration_s
    doc["slave"]["collaborator"] = {
        "role": "leader",
        "stiffness_N_per_m": PUSH_PULL_STIFFNESS_N_PER_M,
        "path": path,
    }
    return Scenario.model_validate(doc)


def _stand(site: SlaveHrp2, duration_s: float, inbox_at_0: list | None = None) -> dict:
    """Step the site; the balance and the tasks' worst errors (controller model) on the way."""
    stats: dict = {"margin": np.inf, "tilt": 0.0, "f_min": 0.0, "f_max": 0.0, "error": {}}
    for k in range(round(duration_s * NS_PER_S / STEP_NS)):
        site.step(k * STEP_NS, STEP_NS, inbox_at_0 if (k == 0 and inbox_at_0) else [])
        site.ctx.outbox.take()
        stats["margin"] = min(stats["margin"], site.zmp_margin_m)
        tilts = [foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")]
        stats["tilt"] = max(stats["tilt"], *tilts)
        fx = [site.person_wrench[h][0] for h in ("right", "left")]
        stats["f_min"], stats["f_max"] = min(stats["f_min"], *fx), max(stats["f_max"], *fx)
        for name, e in site.controller.task_errors().items():
            stats["error"][name] = max(stats["error"].get(name, 0.0), e)
        if site.fell:
            break
    stats["fell"] = site.fell
    return stats


def _assert_balanced(stats: dict) -> None:
    assert not stats["fell"]
    assert stats["margin"] >= ZMP_MARGIN_MIN_M, stats["margin"]
    assert stats["tilt"] < FOOT_TILT_MAX_RAD, np.degrees(stats["tilt"])
    assert stats["error"]["feet"] < 1e-4  # the feet task: exact (controller model)
    assert stats["error"]["com"] < 1e-3


def test_the_robot_stands_while_the_collaborator_pushes_and_pulls_at_30_n() -> None:
    """12 s of the push-pull (the 30 s version is slow): ±30 N on each hand, balanced."""
    site = _push_pull_site(12.0)
    stats = _stand(site, 12.0)
    assert stats["f_max"] >= 0.95 * PUSH_PULL_FORCE_N  # it does pull …
    assert stats["f_min"] <= -0.95 * PUSH_PULL_FORCE_N  # … and push
    _assert_balanced(stats)


@pytest.mark.slow
def test_the_robot_stands_30_s_while_the_collaborator_pushes_and_pulls_at_30_n() -> None:
    """30 s of ±30 N within the balance bounds: ZMP ≥ 1 cm inside the support polygon, feet
    under 1°."""
    site = _push_pull_site(30.0)
    stats = _stand(site, 30.0)
    assert stats["f_max"] >= 0.95 * PUSH_PULL_FORCE_N
    assert stats["f_min"] <= -0.95 * PUSH_PULL_FORCE_N
    _assert_balanced(stats)


def test_an_infeasible_stack_degrades_the_lower_tasks_never_the_feet_or_the_balance() -> None:
    """The master pulls the right hand forward and the left one up at the saturated force (out
    of reach) and asks the head to look straight down (past its pitch limit): the hands, the
    head and the tasks below them degrade; the feet, the CoM, the waist and the chest stay
    exact and the robot balanced."""
    from sides.bus.messages import ArmReference, MasterOut
    from sides.runtime import Inbound

    site = SlaveHrp2(site_context("slave", robot_scenario()), _from_half_sitting())
    cap = site.config.max_reference_force_N
    right = ArmReference(wrench=(cap, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)
    left = ArmReference(wrench=(0.0, 0.0, cap, 0.0, 0.0, 0.0), gripper=1.0)
    down = (float(np.sqrt(0.5)), 0.0, float(np.sqrt(0.5)), 0.0)  # 90° pitch
    msg = MasterOut(t_ns=0, seq=1, right=right, left=left, head=down)
    stats = _stand(site, 5.0, [Inbound("master/out", 0, msg, msg.encode())])
    _assert_balanced(stats)
    for name in ("waist", "chest"):
        assert stats["error"][name] < 1e-3
    assert stats["error"]["hand_right"] > 0.04 and stats["error"]["hand_left"] > 0.04
    assert stats["error"]["head"] > 1.0
    assert all(
        ref.saturated > 0 for ref in site.controller.hands.reference.values()
    )  # anti-windup on
    assert site.controller.joints_at_limit > 0


def test_slave_out_carries_the_hands_and_the_waist() -> None:
    site = SlaveHrp2(site_context("slave", robot_scenario()))
    site.step(0, STEP_NS, [])
    outs = [m for key, m in site.ctx.outbox.take() if key == "slave/out"]
    assert outs
    right = np.asarray(outs[-1].right.position)
    hand = site.sim.site_xpos[site.robot.hands["right"].grasp_site_id]
    assert right == pytest.approx(hand, abs=1e-9)
    assert outs[-1].body.position[2] == pytest.approx(0.648, abs=0.01)


class Push:
    """Holds the robot's hands instead of the collaborator: a constant force (N, world) on
    the right hand at its grasp point, nothing on the left."""

    def __init__(self) -> None:
        self.push = np.zeros(3)

    @property
    def wrenches(self) -> dict[str, np.ndarray]:
        return {"right": np.concatenate([self.push, np.zeros(3)]), "left": np.zeros(6)}

    def step(self, _t_s: float, _h_s: float, _hands: object) -> Push:
        return self

    def configure(self, _scenario: object) -> None:
        return None


def _steps(site: SlaveHrp2, first: int, count: int) -> None:
    for k in range(first, first + count):
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()


def test_eq7_compliance_a_20_n_push_moves_the_hand_at_b_inverse_f() -> None:
    """Eq. (4) with M = Λ (eq. 7): the steady hand velocity is B⁻¹f, the balance unchanged."""
    pushed = Push()
    site = SlaveHrp2(site_context("slave", robot_scenario()), _from_half_sitting(), holder=pushed)
    hand = site.robot.hands["right"].grasp_site_id
    b = site.ctx.scenario.slave.hand_admittance.damping_Ns_per_m
    _steps(site, 0, 25)
    feet0 = [site.sim.site_xpos[site.robot.feet[f].sole_site_id].copy() for f in ("right", "left")]
    com0 = site.sim.subtree_com[site.robot.waist_body_id].copy()
    start = site.sim.site_xpos[hand].copy()
    pushed.push = np.array([0.0, 0.0, 20.0])
    _steps(site, 25, 25)  # the admittance settles within M/B
    p0 = site.sim.site_xpos[hand].copy()
    _steps(site, 50, 10)
    p1 = site.sim.site_xpos[hand].copy()
    velocity = (p1 - p0) / (10 * STEP_NS / NS_PER_S)
    assert velocity[2] == pytest.approx(20.0 / b, rel=0.05)
    assert p1[2] - start[2] >= 0.1  # over at least 0.1 m of travel
    for f, before in zip(("right", "left"), feet0, strict=True):
        assert np.linalg.norm(site.sim.site_xpos[site.robot.feet[f].sole_site_id] - before) < 1e-3
    assert np.linalg.norm(site.sim.subtree_com[site.robot.waist_body_id] - com0) < 5e-3
    pushed.push = np.zeros(3)
    _steps(site, 60, 20)
    q0 = site.sim.site_xpos[hand].copy()
    _steps(site, 80, 10)
    assert np.linalg.norm(site.sim.site_xpos[hand] - q0) < 0.005  # released: the hand stops
    assert not site.fell


def test_master_references_reach_the_grippers_head_and_hands() -> None:
    """A master/out message: grippers and head references taken, forces saturated and counted."""
    from sides.bus.messages import ArmReference, MasterOut
    from sides.runtime import Inbound

    site = SlaveHrp2(site_context("slave", robot_scenario()))
    big = ArmReference(wrench=(1e4, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=0.2)
    calm = ArmReference(wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=0.9)
    msg = MasterOut(t_ns=0, seq=7, right=big, left=calm, head=(1.0, 0.0, 0.0, 0.0))
    site.step(0, STEP_NS, [Inbound("master/out", 0, msg, msg.encode())])
    assert site.controller.stack.gripper.aperture.tolist() == pytest.approx([0.2, 0.9])
    assert np.linalg.norm(site.controller.hands.f_ref["right"][:3]) == pytest.approx(
        site.config.max_reference_force_N
    )
    assert site.controller.hands.saturated == {"right": 1, "left": 0}
    assert site.last_master == (7, 0)


def test_both_sites_of_the_paper_run_together_over_the_link(tmp_path: Path) -> None:
    """``mhi-hrp2-standing``: the operator leans 10 cm forward and back; the robot's hand
    follows through the 280 ms link, the robot stays up."""
    out = tmp_path / "run"
    done = telewalk("run", str(BOTH_SITES), "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fell"] is False
    assert metrics["zmp_margin_min_m"] >= ZMP_MARGIN_MIN_M
    assert 270.0 <= metrics["rtt_measured_ms"] <= 320.0
    assert metrics["ee_tracking_rms_m"] < 0.05  # in the worlds aligned at the start
    assert metrics["sot_solve_ms_p99"] > 0.0


def test_the_hand_height_tasks_switch_on_and_off() -> None:
    """z_r, z_l (the walking's tasks 3–4) are in the stack at activation 0 (exactly absent:
    sides.slave.sot.task); ramped to 1 over 0.5 s toward 2 cm higher, the right hand rises
    to it with the feet exact and the robot up; ramped back to 0, the hand is free again."""
    site = SlaveHrp2(site_context("slave", robot_scenario()))
    task = site.controller.stack.height_tasks["right"]
    assert task.activation == 0.0 and "height_right" in site.controller.stack.stack
    _steps(site, 0, 10)
    hand = site.robot.hands["right"].grasp_site_id
    z0 = float(site.sim.site_xpos[hand][2])
    task.feature.set_target(z0 + 0.02)
    for k in range(10, 60):  # 1 s: a 0.5 s ramp, then held
        task.activation = min(1.0, (k - 10) * STEP_NS / NS_PER_S / 0.5)
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()
        assert (
            np.linalg.norm(site.controller.stack.feet.compute_error(site.controller.state)) < 1e-6
        )
    assert site.sim.site_xpos[hand][2] == pytest.approx(z0 + 0.02, abs=0.005)
    for k in range(60, 86):
        task.activation = max(0.0, 1.0 - (k - 60) * STEP_NS / NS_PER_S / 0.5)
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()
    assert task.activation == 0.0 and not site.fell


@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_the_robot_walks_forward_in_the_planner_mode(generator: str) -> None:
    """slave.walking: true, the step decision replaced by a scripted wish (0.1 m forward for
    3.5 s, then none): the footprints carry the robot forward in MuJoCo, with the CoM from the
    preview control or from the online MPC (which stops sooner: it replans beyond its window),
    and it stops, the feet task exact, the
    measured ZMP at least 1 cm inside the support polygon (one foot in single support) and the
    feet under 1° throughout."""
    clock = {"t": 0.0}

    def scripted(*_args: object) -> tuple[float, float, float]:
        return (0.1, 0.0, 0.0) if 0.5 <= clock["t"] < 4.0 else (0.0, 0.0, 0.0)

    site = SlaveHrp2(site_context("slave", walking_scenario(generator)), step_rule=scripted)
    waist0 = site.sim.site_xpos[site.robot.waist_site_id].copy()
    walked = False
    margin, tilt = np.inf, 0.0
    for k in range(round(11.0 * NS_PER_S / STEP_NS)):
        clock["t"] = k * STEP_NS / NS_PER_S
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()
        walked |= bool(
            site.controller.walking.walk_ref is not None
            and site.controller.walking.walk_ref.walking
        )
        assert (
            np.linalg.norm(site.controller.stack.feet.compute_error(site.controller.state)) < 5e-3
        )
        assert not site.fell
        margin = min(margin, site.zmp_margin_m)
        tilt = max(tilt, *(foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")))
    assert margin >= ZMP_MARGIN_MIN_M and tilt < FOOT_TILT_MAX_RAD
    assert walked and not site.controller.walking.walk_ref.walking  # type: ignore[union-attr]
    travel = site.sim.site_xpos[site.robot.waist_site_id][0] - waist0[0]
    # The planner mode walks the queue frozen when the wish ends (4 × 0.1 m more); the MPC
    # replans beyond its 0.8 s window, so it stops after the steps already frozen.
    low, high = (0.5, 1.3) if generator == "preview" else (0.3, 0.6)
    assert low < travel < high
    assert max(site.controller.stack.height_tasks[h].activation for h in ("right", "left")) == 0.0


def test_both_hands_pulled_out_of_reach_stop_at_their_reach_side_by_side() -> None:
    """The master pulls both hands forward at 30 N: both stop at the arms' reach, mirrored.
    (Before the CoM task left the arms alone, its projector coupled them: one hand's increment
    dragged the other arm, and once that hand's level was speed-limited the lower-priority
    hand flew out to 0.83 m sideways.)"""
    from sides.bus.messages import ArmReference, MasterOut
    from sides.runtime import Inbound

    site = SlaveHrp2(site_context("slave", robot_scenario()))
    pull = ArmReference(wrench=(30.0, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)
    msg = MasterOut(t_ns=0, seq=1, right=pull, left=pull, head=(1.0, 0.0, 0.0, 0.0))
    stats = _stand(site, 1.5, [Inbound("master/out", 0, msg, msg.encode())])
    assert not stats["fell"] and stats["margin"] >= ZMP_MARGIN_MIN_M
    right = site.sim.site_xpos[site.robot.hands["right"].grasp_site_id]
    left = site.sim.site_xpos[site.robot.hands["left"].grasp_site_id]
    assert right[0] > 0.25 and left[0] > 0.25  # reached forward
    assert abs(right[1] + left[1]) < 0.03 and abs(right[2] - left[2]) < 0.03  # mirrored
    assert abs(left[1]) < 0.45  # not flung out sideways


def _master_pull(force_n: float, seq: int) -> list:
    """One master message: a forward wrench of ``force_n`` on both hands."""
    from sides.bus.messages import ArmReference, MasterOut
    from sides.runtime import Inbound

    pull = ArmReference(wrench=(force_n, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)
    msg = MasterOut(t_ns=0, seq=seq, right=pull, left=pull, head=(1.0, 0.0, 0.0, 0.0))
    return [Inbound("master/out", 0, msg, msg.encode())]


@pytest.mark.parametrize(
    ("generator", "force_n"), [("preview", 20.0), ("preview", 30.0), ("preview", 40.0)]
)
def test_a_pull_on_both_hands_walks_the_robot_after_it_and_it_stops(
    generator: str, force_n: float
) -> None:
    """Driven only by hand forces (no footstep script): a forward pull of 20, 30 or 40 N (the
    range the walking is specified for) on both hands for 5 s, the collaborator holding them.
    The step decision (Sec. III-D) takes at least 3 steps forward, each foot ahead of where it
    was, and decides no step later than two step periods after the pull ends; the robot stays
    up, its ZMP 1 cm inside the support polygon and the feet under 1°.
    (Steps decided before the pull ended still land: the planner mode's 3.2 s window
    freezes them, the paper's design.)"""
    site = SlaveHrp2(site_context("slave", walking_scenario(generator)))
    assert site.controller.walking is not None
    pull_s, after_s = 5.0, 8.0
    period_s = site.config.walking.step_period_s
    feet_x = {
        side: float(site.sim.site_xpos[site.model.site(f"{side[0]}sole").id][0])
        for side in ("right", "left")
    }
    end = round(pull_s * NS_PER_S / STEP_NS)
    margin, tilt = np.inf, 0.0
    for k in range(round((pull_s + after_s) * NS_PER_S / STEP_NS)):
        inbox = _master_pull(force_n, 1) if k == 0 else _master_pull(0.0, 2) if k == end else []
        site.step(k * STEP_NS, STEP_NS, inbox)
        site.ctx.outbox.take()
        assert not site.fell
        margin = min(margin, site.zmp_margin_m)
        tilt = max(tilt, *(foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")))
    assert margin >= ZMP_MARGIN_MIN_M and tilt < FOOT_TILT_MAX_RAD
    assert site.controller.walking.walker.idle  # the walk has ended
    decisions = site.controller.walking.walker.decisions
    forward = 0
    for _, foot in decisions:  # each foot's step from its previous footprint
        forward += foot.x_m > feet_x[foot.side] + MIN_STEP_FORWARD_M
        feet_x[foot.side] = foot.x_m
    assert forward >= 3, decisions
    assert max(t for t, _ in decisions) <= pull_s + 2 * period_s, decisions


def test_four_control_periods_step_like_one_communication_step() -> None:
    """Realtime mode steps the site one control period (5 ms) at a time: 4 × 5 ms give the
    same state, the same messages (telemetry once, at the communication step's end; slave/out
    at the link rate) and the same per-tick samples as one 20 ms step."""
    from sides.slave.config import CONFIG

    assert SlaveHrp2.realtime_step_ns == round(CONFIG.control_period_s * NS_PER_S)
    period = SlaveHrp2.realtime_step_ns
    assert period is not None and STEP_NS % period == 0
    whole = SlaveHrp2(site_context("slave", robot_scenario()))
    parts = SlaveHrp2(site_context("slave", robot_scenario()))
    inbox = _master_pull(20.0, 1)  # due at t = 0: a force that moves the hands
    for k in range(3):
        t_ns = k * STEP_NS
        whole.step(t_ns, STEP_NS, inbox if k == 0 else [])
        for i in range(STEP_NS // period):
            parts.step(t_ns + i * period, period, inbox if k == 0 and i == 0 else [])
        sent_whole, sent_parts = whole.ctx.outbox.take(), parts.ctx.outbox.take()
        assert [sent[0] for sent in sent_whole] == [sent[0] for sent in sent_parts]
        assert sum("telemetry" in sent[0] for sent in sent_parts) == 1
        for a, b in zip(sent_whole, sent_parts, strict=True):
            assert a[1] == b[1]
        assert whole.ctx.timing.keys() == parts.ctx.timing.keys()
        assert (
            {n: len(v) for n, v in whole.ctx.samples.items()}
            == {n: len(v) for n, v in parts.ctx.samples.items()}
            == {"control_ms": 4, "mj_step_ms": 20, "cycle_ms": 4}
        )
        whole.ctx.samples.clear()
        parts.ctx.samples.clear()
    np.testing.assert_array_equal(whole.sim.qpos, parts.sim.qpos)
    np.testing.assert_array_equal(whole.sim.qvel, parts.sim.qvel)
    np.testing.assert_array_equal(whole.controller.state.q, parts.controller.state.q)
