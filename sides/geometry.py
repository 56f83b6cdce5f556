"""Geometry and units both sites use: rigid poses (SE(3)), quaternions, the SO(3) exponential
and logarithm, one angle wrap, the array type and the time units. numpy only.

Conventions (DESIGN.md §2): SI units; right-handed frames, z up; quaternions are
``(w, x, y, z)`` as in MuJoCo and in :mod:`sides.bus.messages`, unit norm, and a
rotation vector ``r = θ·n`` is the axis ``n`` scaled by the angle ``θ`` (rad). Angles are
wrapped into (−π, π] (:func:`wrap_angle`, the range of :func:`quat_yaw`'s ``atan2``).
Times on the bus are integer nanoseconds (:mod:`sides.units`).

- Quaternion algebra: :func:`quat_multiply` (Hamilton product, ``a ⊗ b`` rotates
  by ``b`` first, then by ``a``), :func:`quat_conjugate`, :func:`quat_normalize`,
  :func:`quat_to_matrix` / :func:`matrix_to_quat`, :func:`quat_rotate`.
- SO(3) exponential and logarithm: :func:`so3_exp` (rotation vector → quaternion,
  ``exp(r) = (cos θ/2, sin(θ/2)·n)``) and :func:`so3_log` (quaternion → the shortest
  rotation vector, ``θ ∈ [0, π]``), both robust near θ = 0 and θ = π.
- :class:`Pose` ``T = (p, q)``, the map ``x ↦ R(q)·x + p`` from its own frame to the
  parent frame; :func:`compose` ``T_a·T_b``, :func:`inverse` ``T⁻¹`` and
  :func:`relative` ``T_a⁻¹·T_b`` (``T_b`` expressed in frame ``T_a``).
- On tuples of Python floats, for per-tick code: :func:`quat_mul`, :func:`quat_exp`
  (= ``so3_exp``), :func:`quat_log` (= ``so3_log``), :func:`quat_error` (``log(a ⊗ b*)``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "IDENTITY_QUAT",
    "FloatArray",
    "Pose",
    "Quat",
    "Vec3",
    "as_vector",
    "compose",
    "inverse",
    "matrix_to_quat",
    "quat_angle_between",
    "quat_canonical",
    "quat_conjugate",
    "quat_derivative",
    "quat_error",
    "quat_exp",
    "quat_from_yaw",
    "quat_from_yaw_pitch",
    "quat_log",
    "quat_mul",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_matrix",
    "quat_yaw",
    "relative",
    "so3_exp",
    "so3_log",
    "vector_norm",
    "wrap_angle",
]

FloatArray = npt.NDArray[np.float64]
"""A float64 numpy array."""


IDENTITY_QUAT: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
"""The identity rotation (w, x, y, z), the same as :data:`sides.bus.messages.IDENTITY`."""

QUAT_NORM_MIN = 1e-12
"""Smallest quaternion norm that :func:`quat_normalize` accepts (below it there is no
direction to normalize)."""

SMALL_ANGLE_RAD = 1e-4
"""Below this angle (rad) :func:`so3_exp` and :func:`so3_log` use their Taylor series
(to second order; the first term left out is O(θ⁴) < 1e-16 relative there)."""

TWO_PI = 2.0 * math.pi

_POSITION_SIZE = 3
_QUAT_SIZE = 4
_WRENCH_SIZE = 6
_ROTVEC_SIZE = 3


_FLOAT64 = np.dtype(np.float64)


def as_vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` as a float64 vector of length ``size`` (a ValueError names ``name``)."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    return v


def _floats(value: npt.ArrayLike, size: int, name: str) -> list[float]:
    """``value`` (a float64 vector of length ``size``, as :func:`_vector` checks) as Python
    floats: the arithmetic of the helpers below on them has the bits of numpy's float64
    scalars (IEEE double, the same operations in the same order) at a fraction of the cost.
    A float64 array of the right shape, the per-cycle case, skips the conversion."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,):
        return value.tolist()
    return as_vector(value, size, name).tolist()


def vector_norm(v: npt.ArrayLike) -> float:
    """Euclidean norm of a small vector (``√(v·v)``; cheaper than ``np.linalg.norm`` there)."""
    a = np.asarray(v, dtype=np.float64)
    return math.sqrt(float(np.dot(a, a)))


# --------------------------------------------------------------------------------------------
# quaternions


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> FloatArray:
    """Hamilton product ``a ⊗ b`` of two quaternions (w, x, y, z).

    With unit quaternions, ``R(a ⊗ b) = R(a)·R(b)``: the rotation ``b`` is applied first.
    """
    aw, ax, ay, az = _floats(a, _QUAT_SIZE, "a")
    bw, bx, by, bz = _floats(b, _QUAT_SIZE, "b")
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conjugate(q: npt.ArrayLike) -> FloatArray:
    """Conjugate ``q* = (w, −x, −y, −z)``; for a unit quaternion, the inverse rotation."""
    w, x, y, z = _floats(q, _QUAT_SIZE, "q")
    return np.array([w, -x, -y, -z])


def quat_normalize(q: npt.ArrayLike) -> FloatArray:
    """``q / ‖q‖``.

    Raises:
        ValueError: a non-finite quaternion, or one whose norm is below
            :data:`QUAT_NORM_MIN`.
    """
    v = as_vector(q, _QUAT_SIZE, "q")
    norm = vector_norm(v)
    if not math.isfinite(norm) or norm < QUAT_NORM_MIN:
        raise ValueError(f"cannot normalize the quaternion {v.tolist()} (norm {norm:g})")
    return v / norm


def quat_canonical(q: npt.ArrayLike) -> FloatArray:
    """The same rotation with ``w ≥ 0`` (``q`` and ``−q`` are the same rotation)."""
    v = as_vector(q, _QUAT_SIZE, "q")
    return -v if v[0] < 0.0 else v.copy()


def quat_to_matrix(q: npt.ArrayLike) -> FloatArray:
    """Rotation matrix ``R(q)`` (3×3) of a quaternion (normalized first)."""
    w, x, y, z = quat_normalize(q).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rotation: npt.ArrayLike) -> FloatArray:
    """Unit quaternion (``w ≥ 0``) of a rotation matrix, by Shepperd's method.

    The branch on the largest of (trace, R₀₀, R₁₁, R₂₂) keeps the square root away from
    zero, so the result is accurate for every rotation, θ = π included.
    """
    m = np.asarray(rotation, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f"rotation must have shape (3, 3), got {m.shape}")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)  # s = 4w
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])  # s = 4x
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])  # s = 4y
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])  # s = 4z
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    return quat_canonical(quat_normalize(q))


def quat_rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
    """``R(q)·v`` for a 3-vector ``v``."""
    return quat_to_matrix(q) @ as_vector(v, 3, "v")


def so3_exp(rotvec: npt.ArrayLike) -> FloatArray:
    """Exponential map of SO(3): rotation vector ``r = θ·n`` → unit quaternion.

    ``exp(r) = (cos(θ/2), sin(θ/2)/θ · r)``; below :data:`SMALL_ANGLE_RAD` the factor
    ``sin(θ/2)/θ`` is its series ``1/2 − θ²/48``, so ``exp(0)`` is exactly the identity.
    """
    r = as_vector(rotvec, _ROTVEC_SIZE, "rotvec")
    theta = vector_norm(r)
    small = theta < SMALL_ANGLE_RAD
    k = 0.5 - theta * theta / 48.0 if small else math.sin(0.5 * theta) / theta
    x, y, z = r.tolist()
    return np.array([math.cos(0.5 * theta), k * x, k * y, k * z])


def so3_log(q: npt.ArrayLike) -> FloatArray:
    """Logarithm of SO(3): unit quaternion → the shortest rotation vector (θ ∈ [0, π]).

    ``q`` and ``−q`` are the same rotation; the sign with ``w ≥ 0`` is taken, which is the
    rotation of at most π. With ``s = ‖(x, y, z)‖``, ``θ = 2·atan2(s, w)`` and
    ``r = θ/s · (x, y, z)``: atan2 stays accurate near θ = π (w → 0), where ``acos(w)``
    loses digits, and below :data:`SMALL_ANGLE_RAD` the factor ``θ/s`` is its series
    ``(2/w)(1 − s²/(3w²))``. At exactly θ = π the two rotation vectors ``±π·n`` are the same
    rotation; the one along the quaternion's vector part is returned.
    """
    w, x, y, z = quat_normalize(q).tolist()
    if w < 0.0:  # quat_canonical
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < SMALL_ANGLE_RAD:
        factor = (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
    else:
        factor = 2.0 * math.atan2(s, w) / s
    return np.array([factor * x, factor * y, factor * z])


def quat_angle_between(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """The angle (rad, in [0, π]) of the rotation between two orientations, ``‖log(a*⊗b)‖``."""
    return vector_norm(so3_log(quat_multiply(quat_conjugate(a), b)))


def quat_derivative(q: npt.ArrayLike, omega_world: npt.ArrayLike) -> FloatArray:
    """Time derivative of an orientation turning at ``omega_world`` (rad/s, parent frame).

    ``q̇ = ½ (0, ω) ⊗ q`` — the kinematics that :func:`so3_exp` integrates exactly for a
    constant ω: ``q(t) = exp(ω t) ⊗ q(0)``.
    """
    omega = as_vector(omega_world, 3, "omega_world")
    return 0.5 * quat_multiply(np.array([0.0, *omega]), q)


def quat_from_yaw(yaw_rad: float) -> FloatArray:
    """Rotation by ``yaw_rad`` about the z axis (the heading of a body on the floor)."""
    return np.array([math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad)])


def quat_from_yaw_pitch(yaw_rad: float, pitch_rad: float) -> FloatArray:
    """Heading then tilt: ``q_z(yaw) ⊗ q_y(pitch)`` (intrinsic z–y).

    The pitch is about the turned y axis; with x forward and z up, a positive pitch turns the
    forward axis x toward −z, i.e. looks down.
    """
    q_pitch = np.array([math.cos(0.5 * pitch_rad), 0.0, math.sin(0.5 * pitch_rad), 0.0])
    return quat_multiply(quat_from_yaw(yaw_rad), q_pitch)


def quat_yaw(q: npt.ArrayLike) -> float:
    """Heading (rad, in (−π, π]) of an orientation: the angle of its x axis in the x–y plane."""
    w, x, y, z = quat_normalize(q).tolist()
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into (−π, π] (exact: ``math.remainder`` rounds nothing for an
    angle already in range)."""
    wrapped = math.remainder(angle_rad, TWO_PI)
    return math.pi if wrapped == -math.pi else wrapped


# --------------------------------------------------------------------------------------------
# poses


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid pose ``T = (p, q)``: the frame's origin ``p`` (m) and orientation ``q``
    (unit quaternion w, x, y, z) in its parent frame; ``T`` maps a point ``x`` given in the
    frame to ``R(q)·x + p`` in the parent frame.

    The arrays are float64 copies, read-only; ``quat`` is normalized on construction (a
    product of unit quaternions drifts from norm 1 by rounding). Use :meth:`isclose` to
    compare two poses (``q`` and ``−q`` are the same orientation).

    Raises:
        ValueError: wrong shapes, non-finite values, or a quaternion of (near) zero norm.
    """

    position: FloatArray
    quat: FloatArray

    def __post_init__(self) -> None:
        p = as_vector(self.position, _POSITION_SIZE, "position").copy()
        if not np.isfinite(p).all():
            raise ValueError(f"position must be finite, got {p.tolist()}")
        q = quat_normalize(self.quat)
        p.flags.writeable = False
        q.flags.writeable = False
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "quat", q)

    @classmethod
    def identity(cls) -> Pose:
        """The identity pose (origin, no rotation)."""
        return cls(np.zeros(3), np.array(IDENTITY_QUAT))

    @classmethod
    def from_planar(cls, x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> Pose:
        """A pose on the floor: position (x, y, z) and heading ``yaw_rad`` about z."""
        return cls(np.array([x_m, y_m, z_m]), quat_from_yaw(yaw_rad))

    @classmethod
    def from_message(cls, pose: Any) -> Pose:
        """From a :class:`sides.bus.messages.Pose` (fields ``position``, ``orientation``)."""
        return cls(np.asarray(pose.position, dtype=np.float64), np.asarray(pose.orientation))

    def to_message(self) -> Any:
        """As a :class:`sides.bus.messages.Pose` (``w ≥ 0``)."""
        from sides.bus import messages

        q = quat_canonical(self.quat)
        return messages.Pose(
            position=(float(self.position[0]), float(self.position[1]), float(self.position[2])),
            orientation=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        )

    @functools.cached_property
    def rotation(self) -> FloatArray:
        """The rotation matrix ``R(q)`` (computed once, read-only)."""
        r = quat_to_matrix(self.quat)
        r.flags.writeable = False
        return r

    @property
    def yaw_rad(self) -> float:
        """The heading of the pose's x axis about z, rad."""
        return quat_yaw(self.quat)

    def transform_point(self, point: npt.ArrayLike) -> FloatArray:
        """``R·x + p``: a point given in this frame, in the parent frame."""
        return self.rotation @ as_vector(point, 3, "point") + self.position

    def __matmul__(self, other: Pose) -> Pose:
        """``self @ other`` is :func:`compose` ``(self, other)``."""
        return compose(self, other)

    def inverse(self) -> Pose:
        """:func:`inverse` of this pose."""
        return inverse(self)

    def isclose(self, other: Pose, atol_m: float = 1e-9, atol_rad: float = 1e-9) -> bool:
        """Whether positions agree within ``atol_m`` and orientations within ``atol_rad``."""
        return bool(
            vector_norm(self.position - other.position) <= atol_m
            and quat_angle_between(self.quat, other.quat) <= atol_rad
        )


def compose(a: Pose, b: Pose) -> Pose:
    """``T_a·T_b = (p_a + R_a p_b, q_a ⊗ q_b)``: ``b`` given in frame ``a``, in ``a``'s parent."""
    return Pose(a.position + a.rotation @ b.position, quat_multiply(a.quat, b.quat))


def inverse(a: Pose) -> Pose:
    """``T_a⁻¹ = (−R_aᵀ p_a, q_a*)``."""
    return Pose(-(a.rotation.T @ a.position), quat_conjugate(a.quat))


def relative(a: Pose, b: Pose) -> Pose:
    """``T_a⁻¹·T_b = (R_aᵀ (p_b − p_a), q_a* ⊗ q_b)``: pose ``b`` expressed in frame ``a``."""
    return Pose(
        a.rotation.T @ (b.position - a.position), quat_multiply(quat_conjugate(a.quat), b.quat)
    )


# --------------------------------------------------------------------------------------------
# on Python floats: the same formulas on tuples, for per-tick code (a numpy call on a 3- or
# 4-vector costs about a microsecond of interpreter and allocation overhead, a float
# operation a few tens of nanoseconds). Inputs are trusted (finite, right lengths, unit
# quaternions where it says so): nothing is validated here.


Vec3 = tuple[float, float, float]
"""A 3-vector of floats (position m, rotation vector rad, force N …)."""
Quat = tuple[float, float, float, float]
"""A quaternion (w, x, y, z)."""


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a ⊗ b`` (``R(a ⊗ b) = R(a)·R(b)``: ``b`` is applied first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_exp(r: Sequence[float]) -> Quat:
    """``exp(r) = (cos θ/2, sin(θ/2)/θ · r)``, θ = ‖r‖ (the series ``1/2 − θ²/48`` below
    :data:`SMALL_ANGLE_RAD`), as :func:`so3_exp`."""
    rx, ry, rz = r
    theta = math.sqrt(rx * rx + ry * ry + rz * rz)
    k = 0.5 - theta * theta / 48.0 if theta < SMALL_ANGLE_RAD else math.sin(0.5 * theta) / theta
    return (math.cos(0.5 * theta), k * rx, k * ry, k * rz)


def quat_log(q: Sequence[float]) -> Vec3:
    """The shortest rotation vector of a quaternion (normalized first), θ ∈ [0, π].

    As :func:`so3_log`: the sign with ``w ≥ 0``, ``s = ‖(x, y, z)‖``,
    ``r = 2·atan2(s, w)/s · (x, y, z)``, the series ``(2/w)(1 − s²/(3w²))`` of the factor
    below :data:`SMALL_ANGLE_RAD`.
    """
    w, x, y, z = q
    scale = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        scale = -scale
    w, x, y, z = w * scale, x * scale, y * scale, z * scale
    s = math.sqrt(x * x + y * y + z * z)
    if s < SMALL_ANGLE_RAD:
        factor = (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
    else:
        factor = 2.0 * math.atan2(s, w) / s
    return (factor * x, factor * y, factor * z)


def quat_error(a: Sequence[float], b: Sequence[float]) -> Vec3:
    """``log(a ⊗ b*)``: the rotation vector e, on the parent frame's axes, with
    ``a = exp(e) ⊗ b`` (:func:`quat_log` of the product, in one call: the loop's most
    frequent pair)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return quat_log(
        (
            aw * bw + ax * bx + ay * by + az * bz,
            -aw * bx + ax * bw - ay * bz + az * by,
            -aw * by + ax * bz + ay * bw - az * bx,
            -aw * bz - ax * by + ay * bx + az * bw,
        )
    )


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b of two 3-vectors: (a_y b_z − a_z b_y, a_z b_x − a_x b_z, a_x b_y − a_y b_x), the
    same operations as ``np.cross`` (so the same bits) without its axis handling, which
    costs ten times the product on 3-vectors."""
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])
