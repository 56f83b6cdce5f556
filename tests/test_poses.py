"""Tests of eq. (9) with poses and the wrench frames (sides/master/poses.py; DESIGN.md §2,
"Poses and eq. (9)"), and of the master's scalar kernels against them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.geometry import (
    Pose,
    compose,
    quat_angle_between,
    quat_from_yaw,
    quat_from_yaw_pitch,
    quat_multiply,
    quat_normalize,
    quat_yaw,
    relative,
    so3_exp,
)
from sides.master import scalar
from sides.master.poses import (
    desired_handle_pose,
    offset_between,
    wrench_in_frame,
    wrench_to_world,
)
from tests.support.geometry import N_RANDOM, random_pose, random_rotvec, same_rotation

# -- eq. (9) -------------------------------------------------------------------------------


def test_eq9_without_rotation_is_the_paper_formula():
    """No rotation anywhere: x_d = x_Δ + (x_S − x_B), eq. (9) of the paper."""
    base = Pose.from_planar(0.4, 0.1, 0.0)
    hand = Pose(np.array([1.0, -0.2, 1.0]), np.array([1.0, 0, 0, 0]))
    x_delta = np.array([0.05, 0.0, -0.02, 0.0, 0.0, 0.0])
    xd = desired_handle_pose(x_delta, base, hand)
    np.testing.assert_allclose(xd.position, x_delta[:3] + hand.position - base.position)
    np.testing.assert_allclose(xd.quat, [1, 0, 0, 0])


def test_eq9_with_a_base_turned_90_degrees():
    """A base at (1, 0) turned +90° about z: world +x is the base's −y, world +y its +x."""
    base = Pose.from_planar(1.0, 0.0, math.pi / 2)
    hand_world = Pose(np.array([1.0, 0.5, 1.0]), quat_from_yaw(math.pi / 2))  # 0.5 m ahead
    xd = desired_handle_pose(np.zeros(6), base, hand_world)
    np.testing.assert_allclose(xd.position, [0.5, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(xd.quat, [1, 0, 0, 0], atol=1e-12)  # faces the way the base does
    # a hand in world +x direction of the base lies on the base's right (−y)
    right = desired_handle_pose(np.zeros(6), base, Pose.from_planar(1.3, 0.0, 0.0, 1.0))
    np.testing.assert_allclose(right.position, [0.0, -0.3, 1.0], atol=1e-12)
    assert quat_yaw(right.quat) == pytest.approx(-math.pi / 2)
    # the same world pose back through the base
    assert compose(base, xd).isclose(hand_world, 1e-12, 1e-12)


def test_eq9_offset_is_in_the_base_frame_and_left_composed():
    base = Pose.from_planar(0.0, 0.0, math.pi / 2)
    hand = Pose(np.array([0.0, 0.5, 1.0]), quat_from_yaw_pitch(math.pi / 2, 0.3))
    x_delta = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.2])  # 0.1 m along base x, 0.2 rad about base z
    xd = desired_handle_pose(x_delta, base, hand)
    rel = relative(base, hand)
    np.testing.assert_allclose(xd.position, rel.position + np.array([0.1, 0.0, 0.0]), atol=1e-12)
    expected = quat_multiply(so3_exp([0, 0, 0.2]), rel.quat)  # about the base's z axis
    assert same_rotation(xd.quat, expected)
    # in the world, the offset's translation points along the base's x = world +y
    np.testing.assert_allclose(
        compose(base, xd).position - hand.position, [0.0, 0.1, 0.0], atol=1e-12
    )


def test_offset_between_inverts_desired_handle_pose(rng):
    for _ in range(N_RANDOM):
        base, hand = random_pose(rng), random_pose(rng)
        x_delta = np.concatenate([rng.normal(scale=0.2, size=3), random_rotvec(rng, 3.0)])
        xd = desired_handle_pose(x_delta, base, hand)
        np.testing.assert_allclose(offset_between(xd, base, hand), x_delta, atol=1e-10)
        target = random_pose(rng)
        assert desired_handle_pose(offset_between(target, base, hand), base, hand).isclose(
            target, 1e-12, 1e-10
        )


def test_wrench_into_the_base_frame():
    base = Pose.from_planar(3.0, -1.0, math.pi / 2)  # the translation does not matter
    f_world = np.array([10.0, 0.0, -5.0, 0.0, 2.0, 1.0])
    f_base = wrench_in_frame(f_world, base)
    # world +x is the base's −y; world +y the base's +x
    np.testing.assert_allclose(f_base, [0.0, -10.0, -5.0, 2.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(wrench_to_world(f_base, base), f_world, atol=1e-12)


def test_rotation_distance():
    a = quat_from_yaw(0.2)
    assert quat_angle_between(a, quat_from_yaw(-0.3)) == pytest.approx(0.5)
    assert quat_angle_between(a, -a) == pytest.approx(0.0, abs=1e-7)


# --------------------------------------------------------------------------------------------
# the same arithmetic on floats (sides/master/scalar.py)


def _unit_quats(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Random unit quaternions, with rotations near 0 and near π among them."""
    out = [quat_normalize(q) for q in rng.normal(size=(n, 4))]
    out.append(so3_exp([1e-7, -2e-7, 5e-8]))
    out.append(so3_exp(np.array([0.0, 0.6, 0.8]) * (math.pi - 1e-9)))
    return out


def test_eq9_in_the_world_is_the_base_frame_composition() -> None:
    """T_B ∘ (R_Bᵀ xΔ ⊕ T_B⁻¹ T_S) = T_S ⊕ xΔ: the base pose cancels (any base pose)."""
    rng = np.random.default_rng(8)
    for _ in range(N_RANDOM):
        base = Pose(rng.normal(size=3), quat_normalize(rng.normal(size=4)))
        remote = Pose(rng.normal(size=3), quat_normalize(rng.normal(size=4)))
        x_delta = rng.normal(scale=0.3, size=6)
        expected = compose(base, desired_handle_pose(wrench_in_frame(x_delta, base), base, remote))
        p, q = scalar.desired_handle_world(x_delta, remote.position, remote.quat)
        assert Pose(np.array(p), np.array(q)).isclose(expected, atol_m=1e-12, atol_rad=1e-9)
