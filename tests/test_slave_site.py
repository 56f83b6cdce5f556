"""The robot site (slave.robot: hrp2), stepped in-process: it stands, holding hands with the
collaborator, balanced by the Stack of Tasks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orchestrator.scenario import Scenario
from sides.slave.robot import foot_tilt_rad
from sides.slave.site import SlaveHrp2
from tests.conftest import ROOT, site_context, telewalk

BOTH_SITES = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"
STEP_NS = 20_000_000
NS_PER_S = 1_000_000_000
#: The issue's balance bounds: ZMP at least 1 cm inside the support polygon, feet under 1°.
ZMP_MARGIN_MIN_M = 0.01
FOOT_TILT_MAX_RAD = np.radians(1.0)


def _scenario() -> Scenario:
    return Scenario.model_validate(
        {
            "schema": "telewalk/scenario/v1",
            "name": "robot-site",
            "duration_s": 60,
            "seed": 1,
            "master": {"device": "mass_1dof", "mass_1dof": {}},
            "slave": {"robot": "hrp2", "cameras": {"rate_hz": 0}},
        }
    )


def test_the_robot_stands_holding_hands_with_the_collaborator() -> None:
    site = SlaveHrp2(site_context("slave", _scenario()))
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


def test_slave_out_carries_the_hands_and_the_waist() -> None:
    site = SlaveHrp2(site_context("slave", _scenario()))
    site.step(0, STEP_NS, [])
    outs = [m for key, m in site.ctx.outbox.take() if key == "slave/out"]
    assert outs
    right = np.asarray(outs[-1].right.position)
    hand = site.sim.site_xpos[site.robot.hands["right"].grasp_site_id]
    assert right == pytest.approx(hand, abs=1e-9)
    assert outs[-1].body.position[2] == pytest.approx(0.648, abs=0.01)


class PushedRobot(SlaveHrp2):
    """The robot site with the collaborator replaced by a constant push on the right hand."""

    push = np.zeros(3)

    def _person(self) -> None:
        idx = self.robot.hands["right"]
        for hand in ("right", "left"):
            self.sim.xfrc_applied[self.robot.hands[hand].body_id, :] = 0.0
        lever = self.sim.site_xpos[idx.grasp_site_id] - self.sim.xipos[idx.body_id]
        self.sim.xfrc_applied[idx.body_id, :3] = self.push
        self.sim.xfrc_applied[idx.body_id, 3:] = np.cross(lever, self.push)


def _steps(site: SlaveHrp2, first: int, count: int) -> None:
    for k in range(first, first + count):
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()


def test_eq7_compliance_a_20_n_push_moves_the_hand_at_b_inverse_f() -> None:
    """Eq. (4) with M = Λ (eq. 7): the steady hand velocity is B⁻¹f, the balance unchanged."""
    site = PushedRobot(site_context("slave", _scenario()))
    hand = site.robot.hands["right"].grasp_site_id
    b = site.ctx.scenario.slave.hand_admittance.damping_Ns_per_m
    _steps(site, 0, 25)
    feet0 = [site.sim.site_xpos[site.robot.feet[f].sole_site_id].copy() for f in ("right", "left")]
    com0 = site.sim.subtree_com[site.robot.waist_body_id].copy()
    start = site.sim.site_xpos[hand].copy()
    site.push = np.array([0.0, 0.0, 20.0])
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
    site.push = np.zeros(3)
    _steps(site, 60, 20)
    q0 = site.sim.site_xpos[hand].copy()
    _steps(site, 80, 10)
    assert np.linalg.norm(site.sim.site_xpos[hand] - q0) < 0.005  # released: the hand stops
    assert not site.fell


def test_master_references_reach_the_grippers_head_and_hands() -> None:
    """A master/out message: grippers and head references taken, forces saturated and counted."""
    from sides.bus.messages import ArmReference, MasterOut
    from sides.runtime import Inbound

    site = SlaveHrp2(site_context("slave", _scenario()))
    big = ArmReference(wrench=(1e4, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=0.2)
    calm = ArmReference(wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=0.9)
    msg = MasterOut(t_ns=0, seq=7, right=big, left=calm, head=(1.0, 0.0, 0.0, 0.0))
    site.step(0, STEP_NS, [Inbound("master/out", 0, msg, msg.encode())])
    assert site.gripper.aperture.tolist() == pytest.approx([0.2, 0.9])
    assert np.linalg.norm(site.f_ref["right"][:3]) == pytest.approx(
        site.config.max_reference_force_N
    )
    assert site.saturated["right"] == 1 and site.saturated["left"] == 0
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
