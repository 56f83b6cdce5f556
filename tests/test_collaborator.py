"""The collaborator at the robot site: the operator's person model, facing the robot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.geometry import Pose
from sides.scenario import Collaborator as ScenarioCollaborator
from sides.slave.collaborator import Collaborator, CollaboratorConfig

CONFIG = CollaboratorConfig()


def _at_rest(hands: dict[str, np.ndarray]) -> dict[str, tuple[Pose, np.ndarray]]:
    return {arm: (Pose(p, np.array([1.0, 0, 0, 0])), np.zeros(6)) for arm, p in hands.items()}


def _facing_robot(role: str) -> ScenarioCollaborator:
    # The person stands 0.6 m in front of a robot at the origin, facing it (yaw π).
    return ScenarioCollaborator(
        role=role,
        stiffness_N_per_m=100.0,
        damping_Ns_per_m=20.0,
        path=[{"t": 0, "x": 0.6, "y": 0.0, "yaw": math.pi}],
    )


def test_facing_the_robot_its_right_hand_is_in_the_persons_left() -> None:
    person = Collaborator(CONFIG, _facing_robot("follower"))
    out = person.step(0.0, 0.001, _at_rest({"right": np.zeros(3), "left": np.zeros(3)}))
    want_r = out.hand_targets["right"].position
    want_l = out.hand_targets["left"].position
    assert want_r[0] == pytest.approx(0.6 - 0.30) and want_l[0] == pytest.approx(0.30)
    assert want_r[1] == pytest.approx(-0.20)  # robot's right (−y) is the person's left
    assert want_l[1] == pytest.approx(+0.20)


def test_grip_is_a_capped_spring_damper() -> None:
    person = Collaborator(CONFIG, _facing_robot("leader"))
    out = person.step(0.0, 0.001, _at_rest({"right": np.zeros(3), "left": np.zeros(3)}))
    f = person.forces(out)
    target = out.hand_targets["right"].position
    expected = 100.0 * target
    if np.linalg.norm(expected) > CONFIG.max_force_N:
        expected *= CONFIG.max_force_N / np.linalg.norm(expected)
    assert np.allclose(f["right"], expected)
    assert np.linalg.norm(f["left"]) <= CONFIG.max_force_N + 1e-9


def test_leader_gives_way_less_than_a_follower() -> None:
    hands = _at_rest({"right": np.array([0.2, -0.2, 0.85]), "left": np.array([0.2, 0.2, 0.85])})
    leader = Collaborator(CONFIG, _facing_robot("leader"))
    follower = Collaborator(CONFIG, _facing_robot("follower"))
    for k in range(500):
        a = leader.step(k * 0.001, 0.001, hands)
        b = follower.step(k * 0.001, 0.001, hands)
    # both are pulled toward the robot; the leader holds to its path (B_lead, and its return)
    assert b.body.position[0] < 0.6 - 0.01
    assert b.body.position[0] < a.body.position[0] < 0.6 - 0.005
