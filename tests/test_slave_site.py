"""The robot site (slave.robot: hrp2), stepped in-process: it stands, holding hands with the
collaborator, balanced by the Stack of Tasks."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.scenario import Scenario
from sides.slave.robot import foot_tilt_rad
from sides.slave.site import SlaveHrp2
from tests.conftest import site_context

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
