"""The centre of mass of the whole robot: the paper's e_com (Sec. III-E, task 2).

    e = c − c*  (3,) [m, world],     J = ∂c/∂q (3 × nv) = ``mj_jacSubtreeCom`` on ``WAIST``,

c = Σ m_i c_i / Σ m_i over the bodies of the WAIST subtree (the whole robot: objects in the
scene outside the robot's tree are not counted), ``data.subtree_com`` after ``mj_comPos``.
The columns are MuJoCo's ``qvel`` (:mod:`.state`): ċ = J q̇. The target c* is the pattern
generator's CoM trajectory (Sec. III-C), updated every step with :meth:`ComFeature.set_target`.

``excluded_dofs``: columns of J set to zero, the joints the task may not use (the error is
still the whole robot's CoM). The robot site excludes the arms, grippers and head: the CoM is
then kept by the legs and the waist, and what a moving arm does to it is corrected in the next
period. With the arms' columns in J, the CoM task's null-space projector couples the two arms:
the minimum-norm increment of one hand then also moves the other arm, as a counterweight, which
that arm's own hand task must undo. When it cannot (its level slowed to zero by the speed
limits, with both hands pulled out of reach), the other hand flew out sideways (measured: to
0.83 m from the body's centre).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.mjnames import object_id
from sides.slave.sot import Feature
from sides.slave.tasks.state import FloatArray, RobotState

COM_DIM: int = 3
ROOT_BODY: str = "WAIST"
"""The free-floating root: its subtree is the whole robot."""


class ComFeature(Feature):
    """CoM position (module): e (3,) = c − c*, J (3, nv); returns its own buffers.

    Attributes:
        body_id: the root body whose subtree CoM is controlled.
        target: c* (3,) [m, world].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        target: ArrayLike,
        root_body: str = ROOT_BODY,
        excluded_dofs: ArrayLike | None = None,
    ) -> None:
        """The CoM of ``root_body``'s subtree toward ``target``, without the columns of
        ``excluded_dofs`` (``qvel`` indices; see the module)."""
        super().__init__(COM_DIM, model.nv)
        self.excluded_dofs = (
            np.zeros(0, dtype=int)
            if excluded_dofs is None
            else np.asarray(excluded_dofs, dtype=int).reshape(-1)
        )
        self.body_id: int = object_id(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
        self.target: FloatArray = np.zeros(COM_DIM)
        self._error = np.zeros(COM_DIM)
        self._jacobian = np.zeros((COM_DIM, model.nv))
        self.set_target(target)

    def set_target(self, target: ArrayLike) -> None:
        """c* ← ``target`` (3 finite numbers, m, world)."""
        c = np.asarray(target, dtype=np.float64).reshape(-1)
        if c.shape != (COM_DIM,) or not np.isfinite(c).all():
            raise ValueError(f"ComFeature: the target must be 3 finite numbers, got {target!r}")
        self.target[:] = c

    def compute_error(self, state: RobotState) -> FloatArray:
        """e = c − c* (``subtree_com`` of the root)."""
        return np.subtract(state.data.subtree_com[self.body_id], self.target, out=self._error)

    def compute_jacobian(self, state: RobotState) -> FloatArray:
        """J = ``mj_jacSubtreeCom`` of the root, 3 × nv, the excluded columns zeroed."""
        mujoco.mj_jacSubtreeCom(state.model, state.data, self._jacobian, self.body_id)
        self._jacobian[:, self.excluded_dofs] = 0.0
        return self._jacobian
