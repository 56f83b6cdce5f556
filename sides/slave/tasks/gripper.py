"""The grippers' aperture: the paper's e_grip (Sec. III-E, task 7).

Each hand has one finger joint (``RHAND_JOINT0``, ``LHAND_JOINT0``; range −40…29°, positive
closes). The master sends an aperture a ∈ [0, 1] (0 closed, 1 fully open), mapped linearly to
the joint range

    q*(a) = q_closed + a (q_open − q_closed),    q_closed = q_max − m,  q_open = q_min + m

(m = ``LIMIT_MARGIN_RAD``: the fully open or closed gripper stops short of its mechanical stop,
as a servo's soft limits do, so that holding it there does not keep the joint limits of the
stack — :mod:`sides.slave.sot.limits` — clamping it every cycle)

and the feature is, over the 2 gripper joints (right, left),

    e = q_grip − q*(a)  (2,) [rad],      J = S  (2 × nv, a 1 in each joint's ``qvel`` column).
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.mjnames import object_id
from sides.slave.sot import Feature
from sides.slave.tasks.state import FloatArray, RobotState

GRIPPER_JOINTS: Final[tuple[str, str]] = ("RHAND_JOINT0", "LHAND_JOINT0")
"""The finger joints, right then left."""
APERTURE_CLOSED: Final[float] = 0.0
APERTURE_OPEN: Final[float] = 1.0
LIMIT_MARGIN_RAD: Final[float] = 0.02
"""How far inside its range the fully open / closed gripper stops, rad."""


class GripperFeature(Feature):
    """Gripper joints toward an aperture (module): e (2,), J (2, nv) constant.

    Attributes:
        joints: the joint names; ``qpos_adr`` and ``dof_adr`` their addresses.
        q_closed, q_open: the joint angles of a = 0 and a = 1 (rad).
        aperture: the target a per gripper (2,), in [0, 1].
        target: q*(a) (2,) [rad].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        target_aperture: ArrayLike = APERTURE_OPEN,
        joints: tuple[str, ...] = GRIPPER_JOINTS,
    ) -> None:
        """The grippers ``joints`` toward ``target_aperture`` (a scalar for all, or one each)."""
        super().__init__(len(joints), model.nv)
        ids = np.array([object_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints])
        self.joints: tuple[str, ...] = tuple(joints)
        self.qpos_adr = model.jnt_qposadr[ids].copy()
        self.dof_adr = model.jnt_dofadr[ids].copy()
        self.q_closed: FloatArray = model.jnt_range[ids, 1] - LIMIT_MARGIN_RAD
        self.q_open: FloatArray = model.jnt_range[ids, 0] + LIMIT_MARGIN_RAD
        self.aperture: FloatArray = np.zeros(self.dim)
        self.target: FloatArray = np.zeros(self.dim)
        self._error = np.zeros(self.dim)
        self._jacobian = np.zeros((self.dim, model.nv))
        self._jacobian[np.arange(self.dim), self.dof_adr] = 1.0
        self.set_target(target_aperture)

    def set_target(self, aperture: ArrayLike) -> None:
        """a ← ``aperture`` (scalar or one per gripper), clipped to [0, 1]; q* ← q*(a).
        ValueError if not finite."""
        a = np.broadcast_to(np.asarray(aperture, dtype=np.float64), (self.dim,))
        if not np.isfinite(a).all():
            raise ValueError(f"GripperFeature: aperture must be finite, got {aperture!r}")
        np.clip(a, APERTURE_CLOSED, APERTURE_OPEN, out=self.aperture)
        self.target[:] = self.q_closed + self.aperture * (self.q_open - self.q_closed)

    def current_aperture(self, state: RobotState) -> FloatArray:
        """The grippers' aperture a(q) = (q − q_closed) / (q_open − q_closed) (unclipped)."""
        return (state.data.qpos[self.qpos_adr] - self.q_closed) / (self.q_open - self.q_closed)

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = q_grip − q*(a)."""
        return np.subtract(state.data.qpos[self.qpos_adr], self.target, out=self._error)

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = S (constant)."""
        del state
        return self._jacobian
