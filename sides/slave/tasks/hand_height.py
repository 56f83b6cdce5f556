"""The height of a hand: the paper's e_zr and e_zl (Sec. III-E, tasks 3 and 4).

    e = z − z*  (1,) [m],      J = e_zᵀ J_p  (1 × nv, the z row of ``mj_jacSite``'s jacp),

z the world height of the grasp site (``rhand``/``lhand``). "Position of the end-effectors r_r
and r_l is controlled by taking into account only the z component of the vector": the hands
are held at a fixed height while the robot walks, and these tasks are removed (or their
activation brought to 0) when it stops. The columns are MuJoCo's ``qvel`` (:mod:`.state`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sides.mjnames import object_id
from sides.slave.sot import Feature
from sides.slave.tasks.state import FloatArray, RobotState

Z: int = 2
"""The world's vertical axis."""
SPATIAL_DIM: int = 3


class HandHeightFeature(Feature):
    """z of a site (module): e (1,) = z − z*, J (1, nv); returns its own buffers.

    Attributes:
        site: the site's name (``rhand``/``lhand``); ``site_id`` its id.
        z_target: z* [m, world].
    """

    def __init__(self, model: mujoco.MjModel, site: str, z_target: float) -> None:
        """The height of ``site`` toward ``z_target``."""
        super().__init__(1, model.nv)
        self.site: str = site
        self.site_id: int = object_id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self.z_target: float = 0.0
        self._error = np.zeros(1)
        self._jacp = np.zeros((SPATIAL_DIM, model.nv))
        self._jacobian = np.zeros((1, model.nv))
        self.set_target(z_target)

    def set_target(self, z_target: float) -> None:
        """z* ← ``z_target`` (m, finite)."""
        if not math.isfinite(z_target):
            raise ValueError(f"HandHeightFeature: z target must be finite, got {z_target!r}")
        self.z_target = float(z_target)

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = z − z*."""
        self._error[0] = state.data.site_xpos[self.site_id, Z] - self.z_target
        return self._error

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = the z row of the site's position Jacobian."""
        mujoco.mj_jacSite(state.model, state.data, self._jacp, None, self.site_id)
        self._jacobian[0] = self._jacp[Z]
        return self._jacobian
