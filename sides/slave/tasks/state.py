"""The robot state the task features read: a MuJoCo model/data pair kept current once a step.

Contract (one control step of the slave's Stack of Tasks, paper Sec. III-A):

1. the site writes the measured configuration q (``nq`` = 37: the free joint's position (3)
   and quaternion (w, x, y, z) (4), then the 30 joints) with :meth:`RobotState.update`, which
   runs ``mj_kinematics`` and ``mj_comPos`` **once** (site frames, body CoMs, subtree CoMs and
   the motion subspaces ``cdof`` that ``mj_jacSite``/``mj_jacSubtreeCom`` need);
2. the features (:mod:`sides.slave.tasks`) then only read ``data`` and call MuJoCo's Jacobian
   functions into preallocated arrays: nothing in them recomputes the kinematics;
3. the stack's q̇ (``nv`` = 36) is applied with :meth:`RobotState.integrate`,
   q ← q ⊕ q̇ dt by ``mj_integratePos``, which calls :meth:`update` again.

Velocity convention (MuJoCo's ``qvel``, the columns of every feature's J): the free joint's 6
first entries are the linear velocity of the WAIST frame's origin **in the world frame**, then
its angular velocity **in the WAIST (body) frame**; then one rate per hinge. ``mj_integratePos``
integrates exactly that: p ← p + v dt (world), quat ← quat ⊗ exp(ω dt / 2) (body ω), and
q_j ← q_j + q̇_j dt. MuJoCo's Jacobians (``jacp``, ``jacr``) map this q̇ to the world-frame
linear velocity of a point and the world-frame angular velocity of a body.

Use a ``MjData`` of the controller's own (not the simulation's): after ``mj_step`` the
simulation's kinematics describe the configuration *before* the step's integration.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.geometry import FloatArray

FREE_JOINT_DOF: int = 6
"""Velocity entries of the free joint: linear (world), then angular (body frame)."""


class RobotState:
    """The model, the controller's data and q, with the kinematics current (see the module).

    Attributes:
        model: the ``mujoco.MjModel`` of the humanoid.
        data: the controller's ``mujoco.MjData``; after :meth:`update`, ``site_xpos``,
            ``site_xmat``, ``xipos``, ``subtree_com`` and ``cdof`` describe ``data.qpos``.
        step: the number of :meth:`update` calls (a cache key for callers).
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData | None = None, q: ArrayLike | None = None
    ) -> None:
        """Wrap ``model`` and ``data`` (a fresh ``MjData`` by default) and :meth:`update` at
        ``q`` (default: the data's current ``qpos``)."""
        self.model: mujoco.MjModel = model
        self.data: mujoco.MjData = data if data is not None else mujoco.MjData(model)
        self.step: int = 0
        self.update(q)

    @property
    def q(self) -> FloatArray:
        """The configuration (nq,), a view of ``data.qpos`` (do not write it: use
        :meth:`update`)."""
        return self.data.qpos

    @property
    def nv(self) -> int:
        """n, the number of generalized velocities (36 for the humanoid)."""
        return int(self.model.nv)

    def update(self, q: ArrayLike | None = None) -> None:
        """Set q (if given) and run ``mj_kinematics`` + ``mj_comPos``: once per control step."""
        if q is not None:
            self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        self.step += 1

    def integrate(self, qdot: ArrayLike, dt_s: float) -> None:
        """q ← q ⊕ q̇ dt (``mj_integratePos``, the convention of the module), then
        :meth:`update`."""
        velocity = np.ascontiguousarray(qdot, dtype=np.float64)
        mujoco.mj_integratePos(self.model, self.data.qpos, velocity, dt_s)
        self.update()
