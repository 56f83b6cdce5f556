"""The reference pose of a force-controlled hand, with anti-windup at the workspace's edge.

The hand admittance of eq. (4), Λ r̈ + B ṙ = f (the ``SlaveAdmittance`` FMU), integrates the
forces into an offset r = (r_p, r_R) from the hand's pose at the start (p₀, q₀); the hand task
tracks the pose

    p* = p₀ + r_p + o_p,        q* = q_o ⊗ exp(r_R) ⊗ q₀,

with ṙ as its feed-forward. o = (o_p, q_o) is this module's correction, zero until the hand
cannot follow: a person pushing the hand beyond the arm's reach, or a joint limit (kept above
every task, :mod:`sides.slave.sot.limits`) holding it. A pure damper has no memory of where the
hand is, so r would keep integrating the force and the reference run away from the hand
(windup): the hand task's error and its velocity would grow without bound near the arm's
singularity, and the hand would only come back once the force had "unwound" r. So, with h the
hand's pose in the controller's model and (ε_p, ε_R) the largest tracking errors allowed,

    if |p* − h_p| > ε_p:   o_p ← o_p + (h_p + ε_p u − p*),   u = (p* − h_p)/|p* − h_p|,
    if |log(q* ⊗ h_q⁻¹)| > ε_R:   q_o ← exp(ε_R w) ⊗ h_q ⊗ q*⁻¹ ⊗ q_o,   w the unit axis,

which puts the reference on the sphere of radius ε around the hand, in the direction the force
pushes, and drops the outward part of the feed-forward ṙ (the hand cannot move along it).
When the force reverses, the reference leaves the sphere toward the hand at once. The master
sees the hand where it is (``slave/out``), so the operator feels the edge of the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from sides.geometry import (
    FloatArray,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    so3_exp,
    so3_log,
    vector_norm,
)
from sides.slave.tasks.frame import Pose

POSITION_DIM = 3


@dataclass
class HandReference:
    """One hand's reference pose from the admittance's offset r (module docstring).

    Attributes:
        start: the hand's pose (p₀, q₀) when the admittance started.
        max_position_error_m: ε_p [m], > 0.
        max_rotation_error_rad: ε_R [rad], > 0.
        position_offset_m: o_p (3,) [m].
        rotation_offset: q_o (w, x, y, z).
        saturated: how many calls corrected the reference (a count, for telemetry).
    """

    start: Pose
    max_position_error_m: float
    max_rotation_error_rad: float
    position_offset_m: FloatArray = field(default_factory=lambda: np.zeros(POSITION_DIM))
    rotation_offset: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    saturated: int = 0
    #: Where the last :meth:`target` found the hand held back from its reference (a unit
    #: vector, world), or None: the hand did not follow its admittance (end of its reach).
    blocked_direction: FloatArray | None = None

    def __post_init__(self) -> None:
        """ValueError for non-positive bounds."""
        for name in ("max_position_error_m", "max_rotation_error_rad"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"HandReference: {name} must be > 0, got {value!r}")

    def target(self, r: ArrayLike, rdot: ArrayLike, hand: Pose) -> tuple[Pose, FloatArray, bool]:
        """The hand task's target and feed-forward for the admittance's (r, ṙ) (6,) each.

        Args:
            r: the offset (position m, rotation vector rad), world axes.
            rdot: its rate (m/s, rad/s).
            hand: the hand's pose in the controller's model now.

        Returns:
            (target pose, feed-forward (6,), whether the reference was corrected).
        """
        r = np.asarray(r, dtype=np.float64)
        feedforward = np.array(rdot, dtype=np.float64)
        p0, q0 = self.start
        position = p0 + r[:POSITION_DIM] + self.position_offset_m
        quat = quat_multiply(self.rotation_offset, quat_multiply(so3_exp(r[POSITION_DIM:]), q0))
        corrected = False
        self.blocked_direction = None
        gap = position - hand.position
        distance = vector_norm(gap)
        if distance > self.max_position_error_m:
            unit = gap / distance
            self.blocked_direction = unit
            edge = hand.position + self.max_position_error_m * unit
            self.position_offset_m += edge - position
            position = edge
            velocity = feedforward[:POSITION_DIM]
            feedforward[:POSITION_DIM] = velocity - max(0.0, float(unit @ velocity)) * unit
            corrected = True
        turn = so3_log(quat_multiply(quat, quat_conjugate(hand.quat)))
        angle = vector_norm(turn)
        if angle > self.max_rotation_error_rad:
            axis = turn / angle
            edge_quat = quat_multiply(so3_exp(self.max_rotation_error_rad * axis), hand.quat)
            correction = quat_multiply(edge_quat, quat_conjugate(quat))
            self.rotation_offset = quat_normalize(quat_multiply(correction, self.rotation_offset))
            quat = edge_quat
            omega = feedforward[POSITION_DIM:]
            feedforward[POSITION_DIM:] = omega - max(0.0, float(axis @ omega)) * axis
            corrected = True
        if corrected:
            self.saturated += 1
        return Pose(position, quat_normalize(quat)), feedforward, corrected
