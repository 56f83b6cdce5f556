"""The 6D pose of a site: the feet (paper's e_walk / e_feet) and the hands (e_fr, e_fl).

For a site with world position p and orientation q (site → world), toward the target pose
(p*, q*)::

    e = [ p − p*                 ]   (m, world axes)
        [ log(q ⊗ q*⁻¹)          ]   (rad, world axes; = −log(q* ⊗ q⁻¹), :mod:`.rotation`)

    J = [ J_p                    ]   (3 × nv, ``mj_jacSite``'s jacp: ṗ = J_p q̇, world)
        [ J_l⁻¹(e_R) J_ω         ]   (3 × nv, ``mj_jacSite``'s jacr: ω = J_ω q̇, world)

with q̇ in MuJoCo's ``qvel`` convention (:mod:`.state`: the free joint's linear velocity in
the world, its angular velocity in the WAIST frame, then the joints), so ė = J q̇ exactly.

Paper Sec. III-E: task 1, "e_walk", controls "the absolute position and orientation of both
feet" (12 DOF): :class:`FeetFeature` (``rsole``/``lsole``), its targets the pattern
generator's foot trajectories. Tasks 5, "e_fr" and "e_fl", are the force-based hands of
Sec. III-B: the admittance (eq. (4)) integrates the measured + master forces into a reference
pose r of the grasp site; a :class:`FrameFeature` on ``rhand``/``lhand`` tracks r (its target
updated every step with :meth:`FrameFeature.set_target`), and the stack's weighted inverse
with W = A (eq. (5)–(7)) makes the whole thing the compliant behaviour of eq. (7).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.mjnames import object_id
from sides.slave.sot import Feature
from sides.slave.tasks.rotation import ROT_DIM, SiteOrientation, normalized_quat
from sides.slave.tasks.state import FloatArray, RobotState

POSE_DIM: int = 6
"""Rows of a pose feature: 3 of position, then 3 of orientation."""
FEET_SITES: tuple[str, str] = ("rsole", "lsole")
"""The sole sites (centre of each sole's bottom face), right then left."""


class Pose(NamedTuple):
    """A frame's pose in the world: ``position`` (3,) [m] and ``quat`` (4,) (w, x, y, z),
    frame → world."""

    position: FloatArray
    quat: FloatArray


def site_pose(state: RobotState, site: str) -> Pose:
    """The current pose of ``site`` (copies), e.g. to hold a foot where it is."""
    sid = object_id(state.model, mujoco.mjtObj.mjOBJ_SITE, site)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, state.data.site_xmat[sid])
    return Pose(state.data.site_xpos[sid].copy(), quat)


class FrameFeature(Feature):
    """6D pose of a site (module): e (6,) = (p − p*, log(q ⊗ q*⁻¹)), J (6, nv).

    The state is a :class:`~sides.slave.tasks.state.RobotState` updated for this step. The
    returned e and J are this feature's buffers, overwritten on the next call.

    Attributes:
        site: the site's name; ``site_id`` its id.
        target: the target :class:`Pose` (p*, q*), world.
    """

    def __init__(self, model: mujoco.MjModel, site: str, target: Pose | None = None) -> None:
        """A pose feature of ``site``; ``target`` (p*, q*), by default the site's pose at the
        model's ``qpos0`` (call :meth:`set_target` before use)."""
        super().__init__(POSE_DIM, model.nv)
        self.site: str = site
        self.site_id: int = object_id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self._position_target = np.zeros(ROT_DIM)
        self._orientation = SiteOrientation(model, self.site_id, (1.0, 0.0, 0.0, 0.0))
        self._error = np.zeros(POSE_DIM)
        self._jacobian = np.zeros((POSE_DIM, model.nv))
        if target is None:
            target = site_pose(RobotState(model), site)
        self.set_target(target)

    @property
    def target(self) -> Pose:
        """The target pose (copies)."""
        return Pose(self._position_target.copy(), self._orientation.target_quat.copy())

    def set_target(self, target: Pose | tuple[ArrayLike, ArrayLike]) -> None:
        """(p*, q*) ← ``target`` (position in m, world; quaternion w, x, y, z, normalized)."""
        position, quat = target
        p = np.asarray(position, dtype=np.float64).reshape(-1)
        if p.shape != (ROT_DIM,) or not np.isfinite(p).all():
            raise ValueError(f"{self.site}: target position must be 3 finite numbers")
        self._position_target[:] = p
        self._orientation.set_target(normalized_quat(quat))

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = (p − p*, log(q ⊗ q*⁻¹)), world axes."""
        np.subtract(state.data.site_xpos[self.site_id], self._position_target, out=self._error[:3])
        self._orientation.error(state.data, self._error[3:])
        return self._error

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = (J_p, J_l⁻¹(e_R) J_ω), 6 × nv (J_p and J_ω from one ``mj_jacSite``)."""
        orientation = self._orientation
        mujoco.mj_jacSite(
            state.model,
            state.data,
            self._jacobian[:ROT_DIM],
            orientation.angular_jacobian,
            self.site_id,
        )
        orientation.jacobian(state.model, state.data, self._jacobian[ROT_DIM:], angular_ready=True)
        return self._jacobian


class FeetFeature(Feature):
    """Both feet's poses, the paper's e_walk (12 rows): right sole (6) then left sole (6),
    each as in :class:`FrameFeature`.

    Attributes:
        right, left: the two :class:`FrameFeature` (``rsole``, ``lsole``).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        right: Pose | None = None,
        left: Pose | None = None,
        sites: tuple[str, str] = FEET_SITES,
    ) -> None:
        """The feet task over ``sites`` (right, left), toward ``right`` and ``left``."""
        super().__init__(2 * POSE_DIM, model.nv)
        self.right: FrameFeature = FrameFeature(model, sites[0], right)
        self.left: FrameFeature = FrameFeature(model, sites[1], left)
        self._error = np.zeros(self.dim)
        self._jacobian = np.zeros((self.dim, model.nv))

    @classmethod
    def holding(cls, state: RobotState) -> FeetFeature:
        """The feet task with both feet held where they are in ``state``."""
        return cls(state.model, site_pose(state, FEET_SITES[0]), site_pose(state, FEET_SITES[1]))

    def set_target(self, right: Pose | None = None, left: Pose | None = None) -> None:
        """Update the right and/or left foot's target pose (the pattern generator's)."""
        if right is not None:
            self.right.set_target(right)
        if left is not None:
            self.left.set_target(left)

    def compute_error(self, state: Any) -> FloatArray:
        """e = (e_right (6), e_left (6))."""
        self._error[:POSE_DIM] = self.right.compute_error(state)
        self._error[POSE_DIM:] = self.left.compute_error(state)
        return self._error

    def compute_jacobian(self, state: Any) -> FloatArray:
        """J = (J_right; J_left), 12 × nv."""
        self._jacobian[:POSE_DIM] = self.right.compute_jacobian(state)
        self._jacobian[POSE_DIM:] = self.left.compute_jacobian(state)
        return self._jacobian
