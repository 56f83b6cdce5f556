"""The posture task: all 30 actuated joints toward a reference, half-sitting by default.

    e = q_act − q_ref  (30,) [rad],     J = S  (30 × nv: a 1 in each joint's ``qvel`` column),

q_act the 30 joints in HRP-2's order (:data:`sides.slave.robot.LIMB_JOINTS`: legs, chest,
head, arms, grippers); the free joint (the waist's 6 DOF) is excluded: its columns of J are
zero. The lowest task of the paper's stack (Sec. III-A: the vector z of eq. (2) spent on a
"rest" posture); it uses the redundancy the tasks above leave, and keeps the velocity
unique.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.mjnames import object_id
from sides.slave.robot import HALF_SITTING, LIMB_JOINTS
from sides.slave.sot import Feature
from sides.slave.tasks.gripper import GRIPPER_JOINTS
from sides.slave.tasks.state import FloatArray, RobotState

ACTUATED_JOINTS: tuple[str, ...] = tuple(n for names in LIMB_JOINTS.values() for n in names)
"""The 30 actuated joints, in HRP-2's order."""

BODY_JOINTS: tuple[str, ...] = tuple(n for n in ACTUATED_JOINTS if n not in GRIPPER_JOINTS)
"""The 28 joints without the grippers: the posture of a stack that has a gripper task (its
rows on the grippers would lie in that task's range, doing nothing but inflate the error)."""


class PostureFeature(Feature):
    """The actuated joints toward q_ref (module): e (30,), J (30, nv) constant.

    Attributes:
        qpos_adr, dof_adr: the joints' addresses in ``qpos`` and ``qvel``.
        target: q_ref (30,) [rad].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        q_ref: ArrayLike | None = None,
        joints: tuple[str, ...] = ACTUATED_JOINTS,
    ) -> None:
        """``q_ref``: a full configuration (nq) or one angle per joint; by default the
        keyframe ``half_sitting``."""
        super().__init__(len(joints), model.nv)
        ids = np.array([object_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints])
        self.qpos_adr = model.jnt_qposadr[ids].copy()
        self.dof_adr = model.jnt_dofadr[ids].copy()
        self.target: FloatArray = np.zeros(self.dim)
        self._nq: int = int(model.nq)
        self._error = np.zeros(self.dim)
        self._jacobian = np.zeros((self.dim, model.nv))
        self._jacobian[np.arange(self.dim), self.dof_adr] = 1.0
        if q_ref is None:
            key = object_id(model, mujoco.mjtObj.mjOBJ_KEY, HALF_SITTING)
            q_ref = model.key_qpos[key]
        self.set_target(q_ref)

    def set_target(self, q_ref: ArrayLike) -> None:
        """q_ref ← ``q_ref``: nq numbers (a configuration: the joints are picked) or one per
        joint; ValueError otherwise or if not finite."""
        q = np.asarray(q_ref, dtype=np.float64).reshape(-1)
        if q.shape == (self._nq,):
            q = q[self.qpos_adr]
        if q.shape != (self.dim,) or not np.isfinite(q).all():
            raise ValueError(f"PostureFeature: q_ref must be {self._nq} or {self.dim} numbers")
        self.target[:] = q

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = q_act − q_ref."""
        return np.subtract(state.data.qpos[self.qpos_adr], self.target, out=self._error)

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = S (constant)."""
        del state
        return self._jacobian
