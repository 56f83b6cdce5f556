"""The robot's Stack of Tasks: its features, its tasks, their order, and one solve per period.

The stack, highest first (Sec. III-E, eq. (5)–(7)):

1. both feet (tasks 1: the pattern generator's footprints and swing);
2. the CoM (task 2: the stabilizer's target, the generator's CoM when walking);
3. the waist and the chest upright (the paper's pattern generator gives the waist's attitude:
   without them the hands bent the chest into its 5° backward stop and drove the knees
   straight), turned with the walk;
4. the hand heights z_r, z_l (tasks 3–4), present from the start with activation 0 (exactly
   absent) and switched on smoothly while walking, so the solver's structure never changes;
5. both hands in one level (task 5, damped least squares near the arm's singularity);
6. the head, the grippers (tasks 6, 7) and the posture toward the start posture.

The joint limits sit above every task and the speed limits scale the tasks top down
(:mod:`sides.slave.sot.limits`); the solve is weighted by the joint-space inertia A
(W = A of eq. (7)). The structure is fixed, so one solver is generated and compiled (or
loaded from the cache) before the first period.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import cast

import mujoco
import numpy as np

from sides.geometry import quat_from_yaw, quat_multiply, quat_yaw, wrap_angle
from sides.slave.config import SlaveSiteConfig
from sides.slave.robot import HumanoidModel
from sides.slave.sot import ConcatenatedFeature, JointLimits, Stack, Task
from sides.slave.sot.limits import ClampResult
from sides.slave.tasks import (
    BODY_JOINTS,
    ComFeature,
    FeetFeature,
    FrameFeature,
    GripperFeature,
    HandHeightFeature,
    HeadOrientationFeature,
    PostureFeature,
    RobotState,
)
from sides.slave.tasks.frame import Pose as TaskPose
from sides.slave.walking import WalkingReference
from sides.slave.walking.footsteps import Side

HANDS: tuple[Side, Side] = ("right", "left")
"""The hands in the order of the hands' level (and of every per-hand pair here)."""
HAND_SITES: dict[Side, str] = {"right": "rhand", "left": "lhand"}
"""The hand tasks' sites in the model."""
FREE_DOFS = 6
"""The free-floating waist's dofs, first in q̇."""
UPPER_LIMBS = ("RARM", "LARM", "RHAND", "LHAND", "HEAD")
"""The limbs the CoM task may not move (:class:`~sides.slave.tasks.ComFeature`)."""


class RobotStack:
    """The features and tasks of the robot's stack and the solver of the whole hierarchy.

    Built on the controller's model ``state`` where it stands at the start: every target is
    the pose it has then, so the first period asks for no motion."""

    def __init__(
        self,
        robot: HumanoidModel,
        state: RobotState,
        config: SlaveSiteConfig,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        """The stack of ``robot`` on the controller's model ``state``; ``clock`` (s) times
        the solve (:attr:`solve_ms`)."""
        self.robot = robot
        self.clock = clock
        self.state = state
        self.config = config
        model, g = robot.model, config.gains
        self.nv = int(model.nv)
        self.feet = FeetFeature.holding(state)
        self.feet_task = Task(self.feet, gain_per_s=g.feet_per_s, name="feet")
        # The legs and the waist keep the CoM; the arms, grippers and head may not
        # (sides.slave.tasks.com: otherwise one hand's motion drags the other arm).
        upper = [d for limb in UPPER_LIMBS for d in robot.limbs[limb].dof_adr]
        self.com = ComFeature(model, self._com_now(), excluded_dofs=upper)
        self._upper_dofs = np.asarray(upper, dtype=int)
        self.last_qdot = np.zeros(self.nv)
        """q̇ of the last solve (zeros before the first)."""
        self._com_jacobian = np.zeros((3, self.nv))
        self.hands = {h: FrameFeature(model, HAND_SITES[h]) for h in HANDS}
        for h in HANDS:
            self.hands[h].set_target(self.site_pose(HAND_SITES[h]))
        self.head = HeadOrientationFeature(model, self.site_pose("head").quat)
        self.waist = HeadOrientationFeature(model, self.site_pose("waist").quat, site="waist")
        self.chest = HeadOrientationFeature(model, self.site_pose("chest").quat, site="chest")
        self.gripper = GripperFeature(model, 1.0)
        # Toward the posture the robot starts in (config.start_keyframe); the gripper task
        # has the grippers.
        self.posture = PostureFeature(model, state.q, joints=BODY_JOINTS)
        self.height_tasks = {
            h: Task(
                HandHeightFeature(
                    model, HAND_SITES[h], float(self.site_pose(HAND_SITES[h]).position[2])
                ),
                gain_per_s=g.hand_height_per_s,
                name=f"height_{h}",
                activation=0.0,
            )
            for h in HANDS
        }
        # The paper's task 5, "e_fr and e_fl": both hands in one level. (With the right hand
        # a level above the left, the right arm took the chest's reach first: pulled out of
        # reach at 40 N, the right hand stood 7 cm ahead of the left, which the step decision
        # read as a wish to turn.)
        self.hands_feature = ConcatenatedFeature([self.hands[h] for h in HANDS])
        self.hands_task = Task(
            self.hands_feature,
            gain_per_s=g.hands_per_s,
            name="hands",
            damping=config.hand_damping,
            feedforward=np.zeros(self.hands_feature.dim),
        )
        self.com_task = Task(self.com, gain_per_s=g.com_per_s, name="com")
        low = config.low_task_damping
        tasks = (
            self.feet_task,
            self.com_task,
            Task(self.waist, gain_per_s=g.waist_per_s, name="waist"),
            Task(self.chest, gain_per_s=g.waist_per_s, name="chest"),
            self.height_tasks["right"],
            self.height_tasks["left"],
            self.hands_task,
            Task(self.head, gain_per_s=g.head_per_s, name="head", damping=low),
            Task(self.gripper, gain_per_s=g.gripper_per_s, name="gripper", damping=low),
            Task(self.posture, gain_per_s=g.posture_per_s, name="posture", damping=low),
        )
        # One fixed structure, generated and compiled (or loaded from the cache) before the
        # first step; without a compiler the stack falls back to CasADi's own evaluation.
        self.stack = Stack(self.nv, weighted=True, limits=self._limits(), solver="generated")
        for task in tasks:
            self.stack.push(task)
        self.stack.prepare()
        self._position = np.zeros(self.nv)  # the dofs' positions for the limits, reused
        # The upright tasks turn with the walk (otherwise a turn twists the legs into their
        # hip-yaw limits): their standing targets, turned by the feet's mean turn.
        self._upright0 = {"waist": self.waist.target_quat, "chest": self.chest.target_quat}
        self._feet_yaw0 = {
            side: quat_yaw(self.site_pose(f"{side[0]}sole").quat) for side in ("right", "left")
        }
        self.solve_ms = 0.0
        """The time of the last :meth:`solve` by :attr:`clock`, ms."""

    def _limits(self) -> JointLimits:
        """The joints' position and speed bounds of the model, narrowed by
        ``config.joint_range_margins_rad``; the free-floating waist bounded in speed only."""
        model, config = self.robot.model, self.config
        q_min = np.full(self.nv, -np.inf)
        q_max = np.full(self.nv, np.inf)
        qd_max = np.full(self.nv, np.inf)
        for limb in self.robot.limbs.values():
            q_min[limb.dof_adr] = limb.q_lower
            q_max[limb.dof_adr] = limb.q_upper
            qd_max[limb.dof_adr] = config.joint_speed_limit_rad_s
        for name, margin in config.joint_range_margins_rad.items():
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)  # set-up only
            if joint < 0:
                raise ValueError(f"slave.joint_range_margins_rad: no joint {name!r} in the model")
            dof = int(model.jnt_dofadr[joint])
            if not 0.0 <= margin < (q_max[dof] - q_min[dof]) / 2.0:
                raise ValueError(
                    f"slave.joint_range_margins_rad[{name!r}] = {margin} rad must be >= 0 and "
                    f"less than half the joint's range ({q_max[dof] - q_min[dof]:.3f} rad)"
                )
            q_min[dof] += margin
            q_max[dof] -= margin
        # The free-floating waist: no position bound, but a speed no standing robot reaches
        # (it keeps a near-singular step from throwing the controller's model away).
        qd_max[:3] = config.waist_speed_limit_m_s
        qd_max[3:FREE_DOFS] = config.waist_rate_limit_rad_s
        dt = config.control_period_s
        return JointLimits(q_min, q_max, qd_max, dt, config.limit_damper_rate_per_s * dt)

    # -- the controller's model -------------------------------------------------------------

    def site_pose(self, name: str) -> TaskPose:
        """The pose of the model's site ``name`` in the controller's model (set-up: by name)."""
        sid = mujoco.mj_name2id(self.robot.model, mujoco.mjtObj.mjOBJ_SITE, name)
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.state.data.site_xmat[sid])
        return TaskPose(self.state.data.site_xpos[sid].copy(), q)

    def grasp_pose(self, hand: Side) -> TaskPose:
        """The hand's grasp pose in the controller's model (where the hand task has it)."""
        sid = self.robot.hands[hand].grasp_site_id
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.state.data.site_xmat[sid])
        return TaskPose(self.state.data.site_xpos[sid].copy(), q)

    def _com_now(self) -> np.ndarray:
        return self.state.data.subtree_com[self.robot.waist_body_id].copy()

    # -- targets ------------------------------------------------------------------------------

    def hand_rows(self, hand: Side) -> slice:
        """The rows of ``hand`` in the hands' level (error, Jacobian, feed-forward)."""
        return self.hands_feature.slices[HANDS.index(hand)]

    def set_hand(self, hand: Side, target: TaskPose, feedforward: np.ndarray) -> None:
        """The hand task's target pose and its feed-forward twist (6,) for ``hand``."""
        self.hands[hand].set_target(target)
        assert self.hands_task.feedforward is not None  # made with one
        self.hands_task.feedforward[self.hand_rows(hand)] = feedforward

    def set_com(self, target_m: np.ndarray, feedforward_m_s: np.ndarray) -> None:
        """The CoM task's target (3,) and feed-forward velocity (3,)."""
        self.com.set_target(target_m)
        self.com_task.feedforward = feedforward_m_s

    def follow_walk(self, ref: WalkingReference, was_walking: bool, dt_s: float) -> None:
        """The pattern generator's period in the stack: the feet on their references (with
        their twists as feed-forward), the waist and the chest upright and turned by the feet's
        mean turn ψ̄ = ψ_r + wrap(ψ_l − ψ_r)/2, and the hand heights held where the hands are
        when a walk starts, their activation a ← clip(a ± dt / T_switch, 0, 1) toward 1 while
        walking and toward 0 otherwise."""
        feet = ref.feet
        turns = [quat_yaw(feet[side].quat) - self._feet_yaw0[side] for side in ("right", "left")]
        heading = quat_from_yaw(turns[0] + wrap_angle(turns[1] - turns[0]) / 2.0)
        self.waist.set_target(quat_multiply(heading, self._upright0["waist"]))
        self.chest.set_target(quat_multiply(heading, self._upright0["chest"]))
        self.feet.set_target(
            *(TaskPose(feet[side].position, feet[side].quat) for side in ("right", "left"))
        )
        self.feet_task.feedforward = np.concatenate([feet["right"].twist, feet["left"].twist])
        if ref.walking and not was_walking:  # hold the hands at their height while walking
            for hand in HANDS:
                z = self.grasp_pose(hand).position[2]
                # the height tasks' features are the HandHeightFeatures they were made with
                height = cast(HandHeightFeature, self.height_tasks[hand].feature)
                height.set_target(float(z))
        rate = dt_s / self.config.hand_height_switch_s
        goal = 1.0 if ref.walking else 0.0
        for task in self.height_tasks.values():
            # a ← clip(a + sign(goal − a) · rate, 0, 1), on floats
            a = task.activation
            step = rate if goal > a else (-rate if goal < a else 0.0)
            task.activation = min(max(a + step, 0.0), 1.0)

    def upper_com_velocity(self) -> np.ndarray:
        """The CoM velocity the arms, grippers and head will give it this period if they keep
        last period's rates (the CoM task, which may not use them, compensates it as a
        feed-forward), by the CoM Jacobian at this period's configuration. (The Jacobian of
        last period's solve, one period older, leaves both hands pulled out of reach 3.9 cm
        apart in height instead of mirrored: tests/test_slave_site.py.)"""
        upper = self._upper_dofs
        mujoco.mj_jacSubtreeCom(
            self.robot.model, self.state.data, self._com_jacobian, self.robot.waist_body_id
        )
        return self._com_jacobian[:, upper] @ self.last_qdot[upper]

    # -- the solve ----------------------------------------------------------------------------

    def solve(self, inertia: np.ndarray) -> np.ndarray:
        """q̇ of the whole stack weighted by the joint-space inertia A (``inertia``), with the
        joint limits at the controller's positions; kept as :attr:`last_qdot`."""
        began = self.clock()
        position = self._position
        position[FREE_DOFS:] = self.state.q[FREE_DOFS + 1 :]
        qdot = self.stack.solve(self.state, weight=inertia, position=position)
        self.solve_ms = (self.clock() - began) * 1e3
        self.last_qdot = qdot
        return qdot

    @property
    def last_clamp(self) -> ClampResult | None:
        """The limits loop of the last solve (None before the first)."""
        return self.stack.last_clamp

    def task_errors(self) -> dict[str, float]:
        """|e| of each level of the stack in the controller's model, by task name, the hands'
        level as one entry per hand (``hand_right``, ``hand_left``)."""
        errors: dict[str, float] = {}
        for task in self.stack.levels:
            error = task.feature.compute_error(self.state)
            if task is self.hands_task:
                for hand in HANDS:
                    errors[f"hand_{hand}"] = float(np.linalg.norm(error[self.hand_rows(hand)]))
            else:
                errors[task.name] = float(np.linalg.norm(error))
        return errors
