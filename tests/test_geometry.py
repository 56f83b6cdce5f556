"""Tests of the shared geometry (sides/geometry.py): quaternions, the SO(3) exponential and
logarithm, poses, the angle wrap (DESIGN.md §2)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sides.bus import messages
from sides.geometry import (
    Pose,
    compose,
    inverse,
    matrix_to_quat,
    quat_canonical,
    quat_conjugate,
    quat_derivative,
    quat_error,
    quat_exp,
    quat_from_yaw,
    quat_from_yaw_pitch,
    quat_log,
    quat_mul,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_matrix,
    quat_yaw,
    relative,
    so3_exp,
    so3_log,
    wrap_angle,
)
from sides.units import NS_PER_MS, NS_PER_S
from tests.support.geometry import (
    N_RANDOM,
    random_pose,
    random_quat,
    random_rotvec,
    same_rotation,
)

# -- quaternions -------------------------------------------------------------------------------


def test_product_matches_matrix_product(rng):
    for _ in range(N_RANDOM):
        a, b = random_quat(rng), random_quat(rng)
        np.testing.assert_allclose(
            quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12
        )


def test_conjugate_is_inverse(rng):
    for _ in range(20):
        q = random_quat(rng)
        np.testing.assert_allclose(quat_multiply(q, quat_conjugate(q)), [1, 0, 0, 0], atol=1e-12)


def test_normalize_refuses_zero_and_nan():
    with pytest.raises(ValueError):
        quat_normalize([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        quat_normalize([math.nan, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(quat_normalize([2.0, 0.0, 0.0, 0.0]), [1, 0, 0, 0])


def test_matrix_quat_round_trip(rng):
    for _ in range(N_RANDOM):
        q = random_quat(rng)
        r = quat_to_matrix(q)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        back = matrix_to_quat(r)
        assert back[0] >= 0.0
        np.testing.assert_allclose(back, quat_canonical(q), atol=1e-12)


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -1, 1)])
def test_matrix_to_quat_at_pi(axis):
    n = np.array(axis, dtype=float) / np.linalg.norm(axis)
    r = 2.0 * np.outer(n, n) - np.eye(3)  # rotation by π about n
    q = matrix_to_quat(r)
    np.testing.assert_allclose(quat_to_matrix(q), r, atol=1e-12)
    assert abs(q[0]) < 1e-12


def test_rotate_matches_matrix_and_known_case():
    q = quat_from_yaw(math.pi / 2)
    np.testing.assert_allclose(quat_rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)


# -- exp / log -----------------------------------------------------------------------------


def test_exp_log_round_trip(rng):
    for _ in range(N_RANDOM):
        r = random_rotvec(rng)
        np.testing.assert_allclose(so3_log(so3_exp(r)), r, atol=1e-12)
        q = random_quat(rng)
        assert same_rotation(so3_exp(so3_log(q)), q)


def test_exp_of_axis_angle():
    q = so3_exp([0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(q, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(so3_exp([0.0, 0.0, 0.0]), [1, 0, 0, 0], atol=0)


def test_log_is_the_shortest_rotation():
    # a rotation of 1.5π about z is the rotation of −0.5π
    q = so3_exp([0.0, 0.0, 1.5 * math.pi])
    np.testing.assert_allclose(so3_log(q), [0.0, 0.0, -0.5 * math.pi], atol=1e-12)
    np.testing.assert_allclose(so3_log(-q), so3_log(q), atol=1e-15)  # −q is the same rotation


@pytest.mark.parametrize("eps", [0.0, 1e-15, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3])
def test_log_near_identity(eps):
    r = eps * np.array([0.6, -0.8, 0.0])
    np.testing.assert_allclose(so3_log(so3_exp(r)), r, rtol=1e-12, atol=1e-300)
    # a tiny, slightly non-unit quaternion
    q = np.array([1.0, eps, 0.0, 0.0]) * (1.0 + 1e-9)
    np.testing.assert_allclose(so3_log(q), [2.0 * math.atan2(eps, 1.0), 0, 0], rtol=1e-12)


@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_log_near_pi(eps):
    n = np.array([1.0, 2.0, -2.0]) / 3.0
    angle = math.pi - eps
    r = so3_log(so3_exp(angle * n))
    assert np.linalg.norm(r) == pytest.approx(angle, abs=1e-12)
    assert abs(abs(float(np.dot(r, n))) - angle) < 1e-12
    # a rotation just past π comes back as the shorter one the other way
    past = so3_log(so3_exp((math.pi + eps) * n))
    assert np.linalg.norm(past) <= math.pi + 1e-15
    if eps > 0.0:
        np.testing.assert_allclose(past, -(math.pi - eps) * n, atol=1e-12)


def test_exp_finite_difference_matches_omega(rng):
    """d/dt exp(ω t) = ½ (0, ω) ⊗ exp(ω t), and log(q(t+h) ⊗ q(t)*) / h = ω."""
    h = 1e-6
    for _ in range(20):
        omega = rng.normal(size=3)
        t = rng.uniform(0.0, 2.0)
        q_minus, q, q_plus = (so3_exp(omega * s) for s in (t - h, t, t + h))
        numeric = (q_plus - q_minus) / (2.0 * h)
        np.testing.assert_allclose(numeric, quat_derivative(q, omega), atol=1e-8)
        np.testing.assert_allclose(
            so3_log(quat_multiply(q_plus, quat_conjugate(q))) / h, omega, rtol=1e-8, atol=1e-8
        )


def test_yaw_helpers():
    assert quat_yaw(quat_from_yaw(0.3)) == pytest.approx(0.3)
    assert quat_yaw(quat_from_yaw_pitch(-2.0, 0.4)) == pytest.approx(-2.0)
    # positive pitch looks down: the forward axis x turns toward −z
    forward = quat_rotate(quat_from_yaw_pitch(0.0, 0.3), [1.0, 0.0, 0.0])
    assert forward[2] == pytest.approx(-math.sin(0.3))


def test_wrap_angle_is_into_minus_pi_exclusive_to_pi_inclusive() -> None:
    """One convention, (−π, π], the range of quat_yaw; exact inside it."""
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(0.5 - 4 * math.pi) == pytest.approx(0.5)
    for angle in (-0.1, 0.1, 1e-300, -3.0, 3.14):
        assert wrap_angle(angle) == angle  # bit for bit
    for angle in np.linspace(-20.0, 20.0, 2001):
        wrapped = wrap_angle(float(angle))
        assert -math.pi < wrapped <= math.pi
        assert math.remainder(wrapped - float(angle), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_time_units() -> None:
    assert NS_PER_S == 1000 * NS_PER_MS == 1_000_000_000


# -- poses ---------------------------------------------------------------------------------


def test_pose_is_frozen_and_validated():
    p = Pose(np.array([1.0, 2.0, 3.0]), np.array([2.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(p.quat, [1, 0, 0, 0])  # normalized
    with pytest.raises(ValueError):
        p.position[0] = 5.0  # read-only array
    with pytest.raises(AttributeError):
        p.position = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError):
        Pose(np.array([math.nan, 0.0, 0.0]), np.array([1.0, 0, 0, 0]))
    with pytest.raises(ValueError):
        Pose(np.zeros(2), np.array([1.0, 0, 0, 0]))


def test_compose_inverse_round_trip(rng):
    ident = Pose.identity()
    for _ in range(N_RANDOM):
        a, b = random_pose(rng), random_pose(rng)
        assert compose(a, inverse(a)).isclose(ident, 1e-12, 1e-12)
        assert compose(inverse(a), a).isclose(ident, 1e-12, 1e-12)
        assert relative(a, b).isclose(compose(inverse(a), b), 1e-12, 1e-12)
        assert compose(a, relative(a, b)).isclose(b, 1e-12, 1e-12)
        point = rng.normal(size=3)
        np.testing.assert_allclose(
            (a @ b).transform_point(point), a.transform_point(b.transform_point(point)), atol=1e-12
        )


def test_from_planar_and_messages():
    p = Pose.from_planar(1.0, -2.0, math.pi / 2, z_m=0.5)
    np.testing.assert_allclose(p.position, [1.0, -2.0, 0.5])
    assert p.yaw_rad == pytest.approx(math.pi / 2)
    msg = p.to_message()
    assert isinstance(msg, messages.Pose)
    assert Pose.from_message(msg).isclose(p, 1e-12, 1e-12)


def _unit_quats(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Random unit quaternions, with rotations near 0 and near π among them."""
    out = [quat_normalize(q) for q in rng.normal(size=(n, 4))]
    out.append(so3_exp([1e-7, -2e-7, 5e-8]))
    out.append(so3_exp(np.array([0.0, 0.6, 0.8]) * (math.pi - 1e-9)))
    return out


def test_the_float_quaternion_functions_agree_with_the_numpy_ones() -> None:
    rng = np.random.default_rng(7)
    quats = _unit_quats(rng, N_RANDOM)
    for a, b in itertools.pairwise(quats):
        np.testing.assert_allclose(quat_mul(a, b), quat_multiply(a, b), atol=1e-15)
        np.testing.assert_allclose(quat_log(a), so3_log(a), atol=1e-12)
        expected = so3_log(quat_multiply(a, quat_conjugate(b)))
        np.testing.assert_allclose(quat_error(a, b), expected, atol=1e-12)
    for r in [*rng.normal(size=(N_RANDOM, 3)), np.array([1e-6, 0.0, -2e-6]), np.zeros(3)]:
        np.testing.assert_allclose(quat_exp(r), so3_exp(r), atol=1e-15)
