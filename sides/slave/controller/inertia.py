"""The joint-space inertia A of the controller's model and each hand's apparent inertia Λ.

A weights the stack's solve (W = A, eq. (7)); Λ = (J A⁻¹ Jᵀ)⁻¹ is the inertia M of the hand's
admittance, eq. (4), so the hand responds to a force as the arm's own dynamics would.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sides.slave.robot import HumanoidModel
from sides.slave.tasks import RobotState
from sides.slave.walking.footsteps import Side


class JointSpaceInertia:
    """A and Λ of the controller's model, in buffers reused every period."""

    def __init__(self, robot: HumanoidModel, state: RobotState) -> None:
        self.robot = robot
        self.state = state
        nv = int(robot.model.nv)
        self.matrix = np.zeros((nv, nv))
        """A (nv, nv) of the last :meth:`update`."""
        self.jacobian = np.zeros((6, nv))
        """J (6, nv) of the hand of the last :meth:`hand` (translation rows first)."""
        self._inv_inertia_jt = np.zeros((6, nv))  # (A⁻¹ Jᵀ)ᵀ of a hand

    def update(self) -> np.ndarray:
        """A (nv, nv) at the controller's configuration (``mj_crb``), and its sparse
        factorization A = Lᵀ D L (``mj_factorM``) for :meth:`hand`; returns A."""
        model, data = self.robot.model, self.state.data
        mujoco.mj_crb(model, data)
        mujoco.mj_factorM(model, data)
        mujoco.mj_fullM(model, data, self.matrix)
        return self.matrix

    def hand(self, hand: Side) -> np.ndarray:
        """Λ = (J A⁻¹ Jᵀ)⁻¹ of eq. (7), the hand's apparent inertia (6×6, world axes), at the
        grasp point, after :meth:`update`.

        A⁻¹ Jᵀ by back-substitution in A's factorization (``mj_solveM``, on the 6 rows of J:
        O(6 nv) on the tree's sparsity) instead of the dense inverse of A (O(nv³)); the 6×6
        J A⁻¹ Jᵀ is then inverted and symmetrized."""
        model, data, j = self.robot.model, self.state.data, self.jacobian
        sid = self.robot.hands[hand].grasp_site_id
        mujoco.mj_jacSite(model, data, j[:3], j[3:], sid)
        mujoco.mj_solveM(model, data, self._inv_inertia_jt, j)
        lam = np.linalg.inv(j @ self._inv_inertia_jt.T)
        return (lam + lam.T) / 2.0
