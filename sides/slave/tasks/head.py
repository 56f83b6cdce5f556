"""The orientation of the head: the paper's e_head (Sec. III-E, task 6).

    e = log(q ⊗ q*⁻¹)  (3,) [rad, world axes],     J = J_l⁻¹(e) J_ω  (3 × nv),

q the orientation of the ``head`` site (head → world), q* the one the master's head-mounted
display asks for, J_ω the site's world angular Jacobian (``mj_jacSite``'s jacr), J_l⁻¹ the
inverse left Jacobian of SO(3) (:mod:`.rotation`), so ė = J q̇ exactly at any error; the columns
are MuJoCo's ``qvel`` (:mod:`.state`).

Why 3D and not yaw/pitch: the operator's head gives a full orientation and the paper controls
"the orientation of the head"; the neck has 2 joints (yaw, pitch), but the chest and the legs
move the head too, so the roll row is not singular on the whole body. Where the higher tasks
(feet, CoM, hands) leave no room for it, the stack's rank-thresholded inverse drops the
unreachable direction instead of blowing up. To leave the roll mostly free, give the task a
small row weight on the head's forward world axis (:class:`~sides.slave.sot.Task` weights).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.mjnames import object_id
from sides.slave.sot import Feature
from sides.slave.tasks.rotation import ROT_DIM, SiteOrientation
from sides.slave.tasks.state import FloatArray, RobotState

HEAD_SITE: str = "head"


class HeadOrientationFeature(Feature):
    """Head orientation (module): e (3,), J (3, nv); returns its own buffers.

    Attributes:
        site_id: the id of the head site.
    """

    def __init__(
        self, model: mujoco.MjModel, target_quat: ArrayLike, site: str = HEAD_SITE
    ) -> None:
        """The orientation of ``site`` toward ``target_quat`` (w, x, y, z, head → world)."""
        super().__init__(ROT_DIM, model.nv)
        self.site_id: int = object_id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self._orientation = SiteOrientation(model, self.site_id, target_quat)
        self._error = np.zeros(ROT_DIM)
        self._jacobian = np.zeros((ROT_DIM, model.nv))

    @property
    def target_quat(self) -> FloatArray:
        """q* (a copy)."""
        return self._orientation.target_quat.copy()

    def set_target(self, target_quat: ArrayLike) -> None:
        """q* ← ``target_quat`` (normalized)."""
        self._orientation.set_target(target_quat)

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = log(q ⊗ q*⁻¹), world axes."""
        return self._orientation.error(state.data, self._error)

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = J_l⁻¹(e) J_ω, 3 × nv."""
        return self._orientation.jacobian(state.model, state.data, self._jacobian)
