"""Tests of the hand reference's anti-windup (sides/slave/hand_reference.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sides.geometry import quat_angle_between, so3_exp
from sides.slave.hand_reference import HandReference
from sides.slave.tasks.frame import Pose

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
EPS_P = 0.02
EPS_R = 0.1


def _reference() -> HandReference:
    return HandReference(Pose(np.array([0.1, -0.3, 0.6]), IDENTITY.copy()), EPS_P, EPS_R)


def test_within_the_bounds_the_target_is_start_plus_r_and_the_feedforward_is_rdot() -> None:
    ref = _reference()
    r = np.array([0.01, 0.0, -0.005, 0.0, 0.05, 0.0])
    rdot = np.array([0.1, 0.0, 0.0, 0.0, 0.2, 0.0])
    hand = Pose(ref.start.position + r[:3], so3_exp(r[3:]))
    target, ff, corrected = ref.target(r, rdot, hand)
    assert not corrected and ref.saturated == 0
    np.testing.assert_allclose(target.position, ref.start.position + r[:3], atol=1e-12)
    assert quat_angle_between(target.quat, so3_exp(r[3:])) < 1e-9
    np.testing.assert_allclose(ff, rdot)


def test_a_blocked_hand_keeps_its_reference_on_the_sphere_and_unwinds_at_once() -> None:
    """The admittance keeps integrating a push the hand cannot follow: the reference stays
    ε_p ahead of the hand, the outward feed-forward is dropped, and when the force reverses
    the reference comes back toward the hand immediately (no windup to unwind)."""
    ref = _reference()
    hand = Pose(ref.start.position.copy(), IDENTITY.copy())  # held where it started
    rdot = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = np.zeros(6)
    for _ in range(200):  # 1 s at 0.5 m/s: 0.5 m of admittance travel
        r = r + 0.005 * rdot
        target, ff, corrected = ref.target(r, rdot, hand)
        assert np.linalg.norm(target.position - hand.position) <= EPS_P + 1e-12
    assert corrected and ref.saturated > 0
    np.testing.assert_allclose(ref.blocked_direction, [1.0, 0.0, 0.0])  # held back along +x
    assert ff[0] == pytest.approx(0.0)  # outward: dropped
    back = r - np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # the force reversed: r moves back
    target, _, corrected = ref.target(back, -rdot, hand)
    assert not corrected and ref.blocked_direction is None
    assert target.position[0] == pytest.approx(hand.position[0] + EPS_P - 0.01)


def test_the_rotation_is_bounded_likewise() -> None:
    ref = _reference()
    hand = Pose(ref.start.position.copy(), IDENTITY.copy())
    r = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # 1 rad about z ahead
    rdot = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    target, ff, corrected = ref.target(r, rdot, hand)
    assert corrected
    assert quat_angle_between(target.quat, hand.quat) == pytest.approx(EPS_R)
    assert ff[5] == pytest.approx(0.0)


def test_bounds_must_be_positive() -> None:
    with pytest.raises(ValueError, match="max_position_error_m"):
        HandReference(Pose(np.zeros(3), IDENTITY.copy()), 0.0, EPS_R)
