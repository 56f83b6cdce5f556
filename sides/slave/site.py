"""``telewalk site slave`` with ``slave.robot: hrp2``: the humanoid and its Stack of Tasks.

Every 5 ms control step (the robot's loop; physics at 1 ms, DESIGN.md §2):

1. the controller's own kinematic state (the joint references integrated so far, with
   the free-floating waist the feet tasks imply) is updated (:class:`RobotState`);
2. each hand's admittance, eq. (4) through the ``SlaveAdmittance`` FMU, is stepped with
   f = the wrench measured at the wrist (the hand's weight tared) + the master's
   reference (saturated), and M = Λ = (J A⁻¹ Jᵀ)⁻¹, the hand's apparent inertia of
   eq. (7) from MuJoCo's joint-space inertia A; its output r, ṙ moves the hand task's
   target (with ṙ as feed-forward), kept within reach of the hand by the anti-windup of
   :mod:`sides.slave.hand_reference`;
3. the balance stabilizer (:mod:`sides.slave.walking.stabilizer`) moves the CoM task's
   target by the offset that keeps the ZMP measured at the ankles at the feet's centre,
   against the hand wrenches measured (slowly: see ``STABILIZER_WRENCH_FILTER_S``);
4. the stack is solved with the weighted pseudo-inverse W = A of eq. (5)–(7), the joint
   limits above every task and the speed limits scaling the tasks top down
   (:mod:`sides.slave.sot.limits`), and q̇ integrated into the joint references of the
   position servos. The stack, highest first: feet, CoM (Sec. III-E tasks 1–2); the waist
   and chest orientations (upright; the paper's pattern generator gives the waist's
   attitude: without them the hands bent the chest into its 5° backward stop and drove
   the knees straight); right hand, left hand (tasks 5, damped least squares near the
   arm's singularity); head, grippers (tasks 6, 7); posture toward the start posture
   (``config.start_keyframe``: half-sitting, the arms holding the collaborator's hands). The hand
   heights z_r, z_l (tasks 3–4) join while the robot walks (switched on smoothly by activation);
5. the collaborator (:mod:`sides.slave.collaborator`) pulls on the hands in the physics,
   so the wrist sensors measure what the person does.

At the link rate it publishes ``slave/out`` (both hand poses, the waist pose, the last
master message applied), head-camera JPEGs at ``slave.cameras.rate_hz`` (rendered
headless), telemetry (CoM, ZMP from the ankle sensors and its margin in the support
polygon, task errors per level, the joints at a limit, the stabilizer's offset, ``fell``) and
timing (``sot_solve_ms``, the slowest solve of the step, ``sot_solves``, the most solves
a limits loop took, and, walking, ``pg_solve_ms``, the slowest pattern-generator period);
walking, the telemetry adds ``steps_taken`` and ``step_wish``. A fall (waist too low or
tilted) is sticky: the servos hold, the report's ``fell`` turns true and the run exits 1
(DESIGN.md §4).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless cameras; must precede MuJoCo's import

import base64
import io
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import mujoco
import numpy as np

from fmus.models.axes import AXES
from fmus.models.slave_admittance import SPEC as SLAVE_ADMITTANCE
from fmus.models.slave_admittance import lambda_inputs
from fmus.stepper import FmuStepper
from sides.bus import keys
from sides.bus.messages import CameraFrame, MasterOut, Pose, SlaveOut
from sides.geometry import Pose as RigidPose
from sides.geometry import Quat, quat_from_yaw, quat_multiply, quat_yaw, wrap_angle
from sides.human.operator import cap_norm
from sides.runtime import Inbound, Participant, SiteContext, Ticker
from sides.slave.collaborator import Collaborator
from sides.slave.config import CONFIG, SlaveSiteConfig
from sides.slave.hand_reference import HandReference
from sides.slave.robot import (
    FEET,
    HumanoidModel,
    Wrench,
    ankle_wrenches,
    cross3,
    hand_wrench,
    support_margin_m,
    support_polygon,
    zmp_from_ankle_sensors,
)
from sides.slave.sot import ConcatenatedFeature, JointLimits, Stack, Task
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
from sides.slave.walking import (
    BalanceStabilizer,
    Footprint,
    HandWrench,
    PlannerPatternGenerator,
    StepDecisionConfig,
    WalkingReference,
    decide_step,
)
from sides.slave.walking.estimator import ComEstimator, loaded_foot, sensed_to_controller
from sides.slave.walking.footsteps import Side, in_heading_frame
from sides.slave.walking.second_stage import leg_masses
from sides.slave.walking.step_decision import (
    hands_in_waist_frame,
    pace_step,
    worth_taking,
)
from sides.slave.walking.window import SlidingWindow
from sides.units import NS_PER_S

HANDS: tuple[Side, Side] = ("right", "left")
HAND_SITES = {"right": "rhand", "left": "lhand"}
FREE_DOFS = 6
JPEG_QUALITY = 80
#: The link key of what the robot sends (its rate: network.rates_hz or network.rate_hz).
OUT_KEY = "slave/out"


_UPPER = np.triu_indices(6)
"""The 21 upper-triangle entries of a symmetric 6×6, row-major (the FMU's Lambda_ij)."""


@dataclass(frozen=True)
class AdmittanceIO:
    """Where the ``SlaveAdmittance`` FMU's vector inputs and outputs are (by name, once):
    the measured force and torque, the master's reference wrench, Λ's upper triangle
    (row-major, :data:`_UPPER`) in the inputs; the offset r and its rate ṙ in the outputs."""

    force: np.ndarray
    torque: np.ndarray
    reference: np.ndarray
    inertia: np.ndarray
    offset: np.ndarray
    rate: np.ndarray

    @classmethod
    def of(cls, stepper: FmuStepper) -> AdmittanceIO:
        """The indices in ``stepper``'s :attr:`~FmuStepper.inputs` and ``outputs``."""
        inputs = {name: i for i, name in enumerate(stepper.inputs)}
        outputs = {name: i for i, name in enumerate(stepper.outputs)}
        lambdas = [v.name for v in lambda_inputs()]
        if set(inputs) != {f"f_meas_{a}" for a in AXES} | {f"f_ref_{a}" for a in AXES} | set(
            lambdas
        ):
            raise ValueError(f"{stepper.spec.identifier}: unexpected inputs {stepper.inputs}")

        def at(table: dict[str, int], names: list[str]) -> np.ndarray:
            return np.array([table[n] for n in names], dtype=np.intp)

        return cls(
            force=at(inputs, [f"f_meas_{a}" for a in AXES[:3]]),
            torque=at(inputs, [f"f_meas_{a}" for a in AXES[3:]]),
            reference=at(inputs, [f"f_ref_{a}" for a in AXES]),
            inertia=at(inputs, lambdas),
            offset=at(outputs, [f"r_{a}" for a in AXES]),
            rate=at(outputs, [f"rdot_{a}" for a in AXES]),
        )


class SlaveHrp2(Participant):
    """The robot site: the humanoid in MuJoCo, the Stack of Tasks, the collaborator."""

    role: ClassVar[str] = "slave"
    #: Realtime mode steps one control period at a time (the default config's; a site with
    #: another ``control_period_s`` is still stepped correctly, by any multiple of 1 ms).
    realtime_step_ns: ClassVar[int | None] = round(CONFIG.control_period_s * NS_PER_S)

    def __init__(self, ctx: SiteContext, config: SlaveSiteConfig = CONFIG) -> None:
        super().__init__(ctx)
        self.config = config
        self.robot = HumanoidModel()
        self.model = self.robot.model
        self.sim = self.robot.make_data(config.start_keyframe)  # the physics
        self.dt_s = float(self.model.opt.timestep)
        self.dt_ns = round(self.dt_s * NS_PER_S)
        self.ticker = Ticker(self.dt_ns)
        self.control_every = round(config.control_period_s / self.dt_s)
        self.control_dt_s = self.control_every * self.dt_s
        self.state = RobotState(self.model, q=self.sim.qpos.copy())  # the controller's model
        self.nv = self.model.nv
        self._ticks = 0
        self._cycle_began = 0.0  # perf_counter at the current control period's start
        self._build_stack()
        sc = ctx.scenario.slave
        b_trans, b_rot = sc.hand_admittance.damping_Ns_per_m, sc.hand_admittance.damping_Nms_per_rad
        damping = {f"B_{a}": b_trans for a in ("x", "y", "z")}
        damping |= {f"B_{a}": b_rot for a in ("rx", "ry", "rz")}
        self.admittance = {
            hand: FmuStepper(
                SLAVE_ADMITTANCE,
                step_s=self.control_dt_s,
                parameters={"inertia_from_input": True, **damping},
                name=f"hand_admittance_{hand}",
            )
            for hand in HANDS
        }
        self._admittance_io = AdmittanceIO.of(self.admittance[HANDS[0]])
        self._admittance_inputs = {h: np.zeros(len(self.admittance[h].inputs)) for h in HANDS}
        self.hand_reference = {
            h: HandReference(
                self._task_pose(h),
                config.hand_max_position_error_m,
                config.hand_max_rotation_error_rad,
            )
            for h in HANDS
        }
        self.stabilizer = BalanceStabilizer(
            float(self.model.body_subtreemass[self.robot.waist_body_id]),
            float(self.com.target[2]),
            self.control_dt_s,
            config.stabilizer,
            gravity_m_s2=float(-self.model.opt.gravity[2]),
            # With walking on, the pattern generator plans the lean against the hands.
            plan_feedforward=bool(ctx.scenario.slave.walking) and config.walking.plan_hand_lean,
        )
        self.com_start = self.com.target.copy()
        soles = [self._site_pose(s).position for s in ("rsole", "lsole")]
        self.zmp_ref = (soles[0][:2] + soles[1][:2]) / 2.0  # the feet's centre
        self.hand_wrenches: list[HandWrench] = []
        self.walker = self._walker(config) if ctx.scenario.slave.walking else None
        #: The sensed world → the controller's (its soles where it planted them), this period
        #: (sides.slave.walking.estimator.sensed_to_controller); the two agree at the start.
        self.sensed_to_controller = RigidPose.identity()
        self.stance_foot: Side = "right"  # the foot the ankle sensors find loaded, this period
        self._ankles: dict[Side, Wrench] = {}  # the ankle sensors' wrenches, this period
        self.com_estimator = ComEstimator(self.robot, self.control_dt_s, config.com_estimator)
        # The upright tasks turn with the walk (otherwise a turn twists the legs into their
        # hip-yaw limits): their standing targets, turned by the feet's mean turn.
        self._upright0 = {"waist": self.waist.target_quat, "chest": self.chest.target_quat}
        self._feet_yaw0 = {
            side: quat_yaw(self._site_pose(f"{side[0]}sole").quat) for side in ("right", "left")
        }
        self._step_samples = round(config.walking.step_period_s / self.control_dt_s)
        self._hands_history = SlidingWindow(self._step_samples, (len(HANDS), 3))
        self._intent_history = SlidingWindow(self._step_samples, (3,))
        #: Each hand's admittance velocity B⁻¹ f (m/s, world): where the forces move it.
        self._hand_intent = {h: np.zeros(3) for h in HANDS}
        self.step_decision = self._step_decision(config)
        self.walk_ref: WalkingReference | None = None
        self.step_wish = (0.0, 0.0, 0.0)  # the step decision's last (forward, left, turn)
        #: The planned feet's centre over the last two step periods (the walk's way: one
        #: footprint is appended per period, so one period may hold no change).
        self._frame_history: deque[np.ndarray] = deque(maxlen=2 * self._step_samples)
        self.f_ref = {h: np.zeros(6) for h in HANDS}
        self.saturated = dict.fromkeys(HANDS, 0)
        self.last_master = (-1, -1)
        self.collaborator = self._holding_person(config, sc.collaborator)
        self.person_wrench = {h: np.zeros(6) for h in HANDS}
        self.fell = False
        self.zmp_margin_m = float("nan")
        self.solve_ms: list[float] = []
        self.pg_ms: list[float] = []  # the pattern generator's periods of this step
        self.joints_at_limit = 0  # the joints the last solve held at a bound
        self.limit_solves = 0  # the most solves of a clamping loop in this step
        self.limit_loop_unconverged = 0  # clamping loops that ran out of solves (a count)
        self.errors: dict[str, float] = {}
        self._renderer: Any = None
        self._hand_jacobian = np.zeros((6, self.nv))  # reused every control cycle
        self._inv_inertia_jt = np.zeros((6, self.nv))  # (A⁻¹ Jᵀ)ᵀ of a hand, likewise
        self._inertia_matrix = np.zeros((self.nv, self.nv))  # A, likewise
        self._position = np.zeros(self.nv)  # the dofs' positions for the limits, likewise
        # The servo references' entries and the joints' qpos they take, limb by limb.
        order = [
            np.arange(self.robot.actuator_ids.size)[self.robot.reference_slices[name]]
            for name in self.robot.limbs
        ]
        self._reference_order = np.concatenate(order)
        self._reference_qpos = np.concatenate([limb.qpos_adr for limb in self.robot.limbs.values()])
        self._ref_from: np.ndarray | None = None
        self._ref_to: np.ndarray | None = None
        self._configure_rates()

    # -- set-up ---------------------------------------------------------------------------------

    def _configure_rates(self) -> None:
        net = self.ctx.scenario.network
        self.out_period_ns = round(NS_PER_S / net.rates_hz.get(OUT_KEY, net.rate_hz))
        cams = self.ctx.scenario.slave.cameras
        self.camera_period_ns = round(NS_PER_S / cams.rate_hz) if cams.rate_hz > 0 else 0

    def _build_stack(self) -> None:
        g, m, st = self.config.gains, self.model, self.state
        self.feet = FeetFeature.holding(st)
        self.feet_task = Task(self.feet, gain_per_s=g.feet_per_s, name="feet")
        # The legs and the waist keep the CoM; the arms, grippers and head may not
        # (sides.slave.tasks.com: otherwise one hand's motion drags the other arm).
        upper = [
            d
            for limb in ("RARM", "LARM", "RHAND", "LHAND", "HEAD")
            for d in self.robot.limbs[limb].dof_adr
        ]
        self.com = ComFeature(m, self._com_now(), excluded_dofs=upper)
        self._upper_dofs = np.asarray(upper, dtype=int)
        self._last_qdot = np.zeros(self.nv)
        self._com_jacobian = np.zeros((3, self.nv))
        self.hands = {h: FrameFeature(m, HAND_SITES[h]) for h in HANDS}
        for h in HANDS:
            self.hands[h].set_target(self._site_pose(HAND_SITES[h]))
        self.head = HeadOrientationFeature(m, self._site_pose("head").quat)
        self.waist = HeadOrientationFeature(m, self._site_pose("waist").quat, site="waist")
        self.chest = HeadOrientationFeature(m, self._site_pose("chest").quat, site="chest")
        self.gripper = GripperFeature(m, 1.0)
        # Toward the posture the robot starts in (config.start_keyframe); the gripper task
        # has the grippers.
        self.posture = PostureFeature(m, self.sim.qpos, joints=BODY_JOINTS)
        # The paper's z_r, z_l (tasks 3–4): in the stack from the start, switched off
        # (activation 0: exactly absent) until the walking turns them on, smoothly, with
        # no new solver structure (sides.slave.sot.task).
        self.height_tasks = {
            h: Task(
                HandHeightFeature(
                    m, HAND_SITES[h], float(self._site_pose(HAND_SITES[h]).position[2])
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
            damping=self.config.hand_damping,
            feedforward=np.zeros(self.hands_feature.dim),
        )
        self.com_task = Task(self.com, gain_per_s=g.com_per_s, name="com")
        low = self.config.low_task_damping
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

    def _limits(self) -> JointLimits:
        q_min = np.full(self.nv, -np.inf)
        q_max = np.full(self.nv, np.inf)
        qd_max = np.full(self.nv, np.inf)
        for limb in self.robot.limbs.values():
            q_min[limb.dof_adr] = limb.q_lower
            q_max[limb.dof_adr] = limb.q_upper
            qd_max[limb.dof_adr] = self.config.joint_speed_limit_rad_s
        for name, margin in self.config.joint_range_margins_rad.items():
            joint = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)  # set-up only
            if joint < 0:
                raise ValueError(f"slave.joint_range_margins_rad: no joint {name!r} in the model")
            dof = int(self.model.jnt_dofadr[joint])
            if not 0.0 <= margin < (q_max[dof] - q_min[dof]) / 2.0:
                raise ValueError(
                    f"slave.joint_range_margins_rad[{name!r}] = {margin} rad must be >= 0 and "
                    f"less than half the joint's range ({q_max[dof] - q_min[dof]:.3f} rad)"
                )
            q_min[dof] += margin
            q_max[dof] -= margin
        # The free-floating waist: no position bound, but a speed no standing robot reaches
        # (it keeps a near-singular step from throwing the controller's model away).
        qd_max[:3] = self.config.waist_speed_limit_m_s
        qd_max[3:FREE_DOFS] = self.config.waist_rate_limit_rad_s
        dt = self.config.control_period_s
        return JointLimits(q_min, q_max, qd_max, dt, self.config.limit_damper_rate_per_s * dt)

    def _site_pose(self, name: str) -> TaskPose:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)  # set-up only
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.state.data.site_xmat[sid])
        return TaskPose(self.state.data.site_xpos[sid].copy(), q)

    def _task_pose(self, hand: str) -> TaskPose:
        return self._site_pose(HAND_SITES[hand])

    def _com_now(self) -> np.ndarray:
        return self.state.data.subtree_com[self.robot.waist_body_id].copy()

    # -- inputs from the link -------------------------------------------------------------------

    def _receive(self, messages: Sequence[Any]) -> None:
        cfg = self.config
        for msg in messages:
            if not isinstance(msg, MasterOut):
                continue
            hand: Side
            for hand, arm in (("right", msg.right), ("left", msg.left)):
                w = np.asarray(arm.wrench, dtype=float)
                f = cap_norm(w[:3], cfg.max_reference_force_N)
                tau = cap_norm(w[3:], cfg.max_reference_torque_Nm)
                if not (np.allclose(f, w[:3]) and np.allclose(tau, w[3:])):
                    self.saturated[hand] += 1
                self.f_ref[hand] = np.concatenate([f, tau])
            self.head.set_target(np.asarray(msg.head))
            self.gripper.set_target([float(msg.right.gripper), float(msg.left.gripper)])
            self.last_master = (msg.seq, msg.t_ns)

    # -- control --------------------------------------------------------------------------------

    def _inertia(self) -> np.ndarray:
        """A (nv, nv), the joint-space inertia of the controller's model (``mj_crb``), and its
        sparse factorization A = Lᵀ D L (``mj_factorM``) for :meth:`_hand_inertia`."""
        data = self.state.data
        mujoco.mj_crb(self.model, data)
        mujoco.mj_factorM(self.model, data)
        mujoco.mj_fullM(self.model, data, self._inertia_matrix)
        return self._inertia_matrix

    def _hand_inertia(self, hand: Side) -> np.ndarray:
        """Λ = (J A⁻¹ Jᵀ)⁻¹ of eq. (7), the hand's apparent inertia (6×6, world axes).

        A⁻¹ Jᵀ by back-substitution in the factorization of :meth:`_inertia`
        (``mj_solveM``, on the 6 rows of J: O(6 nv) on the tree's sparsity) instead of the
        dense inverse of A (O(nv³)); the 6×6 J A⁻¹ Jᵀ is then inverted and symmetrized."""
        j = self._hand_jacobian
        sid = self.robot.hands[hand].grasp_site_id
        mujoco.mj_jacSite(self.model, self.state.data, j[:3], j[3:], sid)
        mujoco.mj_solveM(self.model, self.state.data, self._inv_inertia_jt, j)
        lam = np.linalg.inv(j @ self._inv_inertia_jt.T)
        return (lam + lam.T) / 2.0

    def _admittances(self) -> None:
        """Step 2 of the module docstring for both hands: the wrist wrench (and, for the
        stabilizer, the same wrench in the controller's world), Λ, one step of the hand's
        admittance FMU (its inputs and outputs as vectors, in the FMU's order), and the hand
        task's target and feed-forward from its (r, ṙ)."""
        self.hand_wrenches = []
        turn = self.sensed_to_controller.rotation
        io = self._admittance_io
        for hand in HANDS:
            f_meas, tau_meas = hand_wrench(self.robot, self.sim, hand)
            grasp = self.sim.site_xpos[self.robot.hands[hand].grasp_site_id]
            # For the stabilizer, in the controller's world (as its ZMP reference)
            self.hand_wrenches.append(
                HandWrench(
                    self.sensed_to_controller.transform_point(grasp), turn @ f_meas, turn @ tau_meas
                )
            )
            inputs = self._admittance_inputs[hand]
            inputs[io.force] = f_meas
            inputs[io.torque] = tau_meas
            inputs[io.reference] = self.f_ref[hand]
            inputs[io.inertia] = self._hand_inertia(hand)[_UPPER]
            out = self.admittance[hand].step_vector(inputs)
            r, rdot = out[io.offset], out[io.rate]
            self._hand_intent[hand] = rdot[:3]
            target, feedforward, _ = self.hand_reference[hand].target(
                r, rdot, self._controller_hand_pose(hand)
            )
            self.hands[hand].set_target(target)
            assert self.hands_task.feedforward is not None
            self.hands_task.feedforward[self._hand_rows(hand)] = feedforward

    def _control(self) -> None:
        """One 5 ms control period (the module docstring's steps 1–4): :meth:`_sense`,
        :meth:`_admittances`, :meth:`_stabilize` (with the pattern generator's period when
        walking), :meth:`_solve` and :meth:`_servo_references`."""
        a = self._sense()
        self._admittances()
        self._stabilize()
        self._solve(a)
        self._servo_references()

    def _sense(self) -> np.ndarray:
        """The period's measurements and model: the controller's kinematics (once), the
        ankle sensors (tared once), the loaded foot, the sensed → controller map, and A;
        returns A."""
        self.state.update()
        self._ankles = ankle_wrenches(self.robot, self.sim)
        self.stance_foot = loaded_foot(self.robot, self.sim, self._ankles)
        self.sensed_to_controller = sensed_to_controller(
            self.robot, self.sim, self.state.data, self.stance_foot
        )
        return self._inertia()

    def _solve(self, a: np.ndarray) -> None:
        """Step 4: q̇ of the stack weighted by A, with the joint limits, integrated into the
        controller's model."""
        began = time.perf_counter()
        position = self._position
        position[FREE_DOFS:] = self.state.q[FREE_DOFS + 1 :]
        qdot = self.stack.solve(self.state, weight=a, position=position)
        self.solve_ms.append((time.perf_counter() - began) * 1e3)
        clamp = self.stack.last_clamp
        if clamp is not None:
            self.joints_at_limit = int(clamp.clamped.sum())
            self.limit_solves = max(self.limit_solves, clamp.solves)
            if not clamp.converged:
                self.limit_loop_unconverged += 1
        self._last_qdot = qdot
        self.state.integrate(qdot, self.control_dt_s)

    def _servo_references(self) -> None:
        """The servos get the new references as a ramp over the control period (as a
        robot's servo layer interpolates): a 200 Hz staircase would shake the stiff servos,
        and the wrist sensors would measure the shaking."""
        self._ref_from = self.sim.ctrl[self.robot.actuator_ids].copy()
        target = np.empty_like(self._ref_from)
        target[self._reference_order] = self.state.q[self._reference_qpos]
        self._ref_to = target

    def _hand_rows(self, hand: Side) -> slice:
        """The rows of ``hand`` in the hands' level (error, Jacobian, feed-forward)."""
        return self.hands_feature.slices[HANDS.index(hand)]

    def task_errors(self) -> dict[str, float]:
        """|e| of each level of the stack in the controller's model, by task name, the hands'
        level as one entry per hand (``hand_right``, ``hand_left``)."""
        errors: dict[str, float] = {}
        for task in self.stack.levels:
            error = task.feature.compute_error(self.state)
            if task is self.hands_task:
                for hand in HANDS:
                    errors[f"hand_{hand}"] = float(np.linalg.norm(error[self._hand_rows(hand)]))
            else:
                errors[task.name] = float(np.linalg.norm(error))
        return errors

    def _controller_hand_pose(self, hand: Side) -> TaskPose:
        """The hand's grasp pose in the controller's model (where the hand task has it)."""
        sid = self.robot.hands[hand].grasp_site_id
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.state.data.site_xmat[sid])
        return TaskPose(self.state.data.site_xpos[sid].copy(), q)

    def _walker(self, config: SlaveSiteConfig) -> PlannerPatternGenerator:
        """The planner mode's pattern generator, standing where the robot stands now."""
        soles: dict[Side, TaskPose] = {
            "right": self._site_pose("rsole"),
            "left": self._site_pose("lsole"),
        }
        prints = {
            side: Footprint(float(p.position[0]), float(p.position[1]), quat_yaw(p.quat), side, 0.0)
            for side, p in soles.items()
        }
        return PlannerPatternGenerator(
            prints["right"],
            prints["left"],
            self.com_start,
            {side: p.quat for side, p in soles.items()},
            float(soles["right"].position[2]),
            self.control_dt_s,
            float(-self.model.opt.gravity[2]),
            config.walking.model_copy(
                update={"generator": self.ctx.scenario.slave.pattern_generator}
            ),
            # The preview's second stage needs the three-mass model.
            leg_masses=leg_masses(self.robot) if config.walking.second_stage else None,
        )

    def _grasp_positions(self) -> list[np.ndarray]:
        """The right and left grasp points in the physics (views, world).

        The step decision reads them here, not mapped into the controller's world as the
        stabilizer's ZMP is: it follows the hands where the operator and the person have
        moved them, so the next steps make up the feet's slip behind the plan. (Mapped, the
        slip stays, and walk-together's hand tracking went from 4.0 to 5.8 cm RMS.)"""
        return [self.sim.site_xpos[self.robot.hands[h].grasp_site_id] for h in HANDS]

    def _step_decision(self, config: SlaveSiteConfig) -> StepDecisionConfig:
        """The step decision's settings, its hands' reference where the hands are now."""
        if config.step_decision.hands_reference_m is not None or self.walker is None:
            return config.step_decision
        centre, yaw = self.walker.feet_frame()
        hands = self._grasp_positions()
        mid, _ = hands_in_waist_frame(hands[0], hands[1], centre, yaw)
        reference = (float(mid[0]), float(mid[1]))
        return config.step_decision.model_copy(update={"hands_reference_m": reference})

    def _walk(self) -> tuple[np.ndarray, np.ndarray]:
        """The pattern generator's period (when walking is on): the step decision from the
        hands (Sec. III-D), the feet targets, the hand heights' activation; returns the CoM
        reference and its velocity."""
        assert self.walker is not None
        # The hands are taken in the frame of the feet's centre (the last two footprints),
        # not of the waist, which sways by ±5 cm each step and would turn that into lateral
        # steps; standing, the two frames are the same up to the waist's offset.
        centre, yaw = self.walker.feet_frame()
        hands = self._grasp_positions()
        # Averaged over the last step period: the body's sway carries the hands ±5 cm
        # sideways at the step frequency, which must not read as a wish to step sideways.
        # The pace to keep is the hands' admittance velocity B⁻¹ f (where the operator's and
        # the person's forces move them), averaged likewise: unlike the hands' own motion it
        # holds while a hand is at the end of its reach, and is gone one period after a pull
        # ends (sides.slave.walking.step_decision: the feed-forward).
        self._hands_history.append(hands)
        self._intent_history.append((self._hand_intent["right"] + self._hand_intent["left"]) / 2)
        right, left = self._hands_history.mean()
        velocity = self._intent_history.mean()
        pace = pace_step(velocity, yaw, self.config.walking.step_period_s, self.step_decision)
        # Hands moved against the walk's way (the person springing them back when a pull
        # ends) set no pace: a reversal is asked for by where the hands are, beyond the dead
        # band, not by a brief motion.
        way = self._walk_way(centre, yaw)
        if float(pace @ way) < 0.0:
            pace = np.zeros(2)
        lead = self.step_decision.blocked_lead_m if self._hands_blocked(pace) else 0.0
        wish = decide_step(right, left, centre, yaw, self.step_decision, pace, lead)
        if not worth_taking(wish, way, self.walker.idle, self.step_decision):
            wish = (0.0, 0.0, 0.0)
        was_walking = self.walker.walking
        decided = len(self.walker.decisions)
        began = time.perf_counter()
        # While the hands are moved on the walk's way, a wish that the planned steps have
        # already covered marks time rather than ending the walk.
        mark_time = float(pace @ way) > 0.0
        self.walker.request(*wish, mark_time=mark_time)
        ref = self.walker.step(*self._measured_com(), lean_xy_m=self.stabilizer.plan_lean_m)
        self.pg_ms.append((time.perf_counter() - began) * 1e3)
        self.step_wish = wish
        for t_s, foot in self.walker.decisions[decided:]:
            self.ctx.log.info(
                "step decided at %.2f s: %s foot to (%.3f, %.3f) m, yaw %.3f rad, down at %.2f s",
                t_s,
                foot.side,
                foot.x_m,
                foot.y_m,
                foot.yaw_rad,
                foot.t_s,
            )
        self.walk_ref = ref
        feet = ref.feet
        turns = [quat_yaw(feet[side].quat) - self._feet_yaw0[side] for side in ("right", "left")]
        heading = quat_from_yaw(turns[0] + wrap_angle(turns[1] - turns[0]) / 2.0)
        self.waist.set_target(quat_multiply(heading, self._upright0["waist"]))
        self.chest.set_target(quat_multiply(heading, self._upright0["chest"]))
        self.feet.set_target(
            *(TaskPose(feet[side].position, feet[side].quat) for side in ("right", "left"))
        )
        self.feet_task.feedforward = np.concatenate([feet["right"].twist, feet["left"].twist])
        self.zmp_ref = ref.zmp_m.copy()
        if ref.walking and not was_walking:  # hold the hands at their height while walking
            for hand in HANDS:
                z = self._controller_hand_pose(hand).position[2]
                # the height tasks' features are the HandHeightFeatures they were made with
                height = cast(HandHeightFeature, self.height_tasks[hand].feature)
                height.set_target(float(z))
        rate = self.control_dt_s / self.config.hand_height_switch_s
        goal = 1.0 if ref.walking else 0.0
        for task in self.height_tasks.values():
            # a ← clip(a + sign(goal − a) · rate, 0, 1), on floats
            a = task.activation
            step = rate if goal > a else (-rate if goal < a else 0.0)
            task.activation = min(max(a + step, 0.0), 1.0)
        return ref.com_m, ref.com_velocity_m_s

    def _walk_way(self, centre_xy_m: np.ndarray, yaw_rad: float) -> np.ndarray:
        """The walk's way (forward, left) m in the feet's frame: how far the planned feet's
        centre moved over the last two step periods (one footprint is appended per period,
        so one period may hold no change); zeros while standing or below a step."""
        assert self.walker is not None
        self._frame_history.append(centre_xy_m)
        way = centre_xy_m - self._frame_history[0]
        if self.walker.idle or float(np.hypot(*way)) < self.step_decision.min_step_m:
            return np.zeros(2)
        return in_heading_frame(way, yaw_rad)

    def _hands_blocked(self, pace_m: np.ndarray) -> bool:
        """True if a hand is held back at the end of its reach in the direction of the pace
        (its reference ran ahead of it: sides.slave.hand_reference)."""
        pace = np.array([pace_m[0], pace_m[1], 0.0])
        return any(
            (d := self.hand_reference[h].blocked_direction) is not None and float(d @ pace) > 0.0
            for h in HANDS
        )

    def _measured_com(self) -> tuple[np.ndarray, np.ndarray]:
        """The CoM and its velocity (x, y) as the robot's sensors give them (encoders, IMU,
        the loaded foot on its footprint: sides.slave.walking.estimator), less the
        stabilizer's offset (its deliberate shift, not the pattern generator's to undo)."""
        planted = {
            side: self.state.data.site_xpos[self.robot.feet[side].sole_site_id] for side in FEET
        }
        com, velocity = self.com_estimator.update(self.sim, planted, self.stance_foot)
        return com[:2] - self.stabilizer.offset_m, velocity[:2]

    def _upper_com_velocity(self) -> np.ndarray:
        """The CoM velocity the arms, grippers and head will give it this period if they keep
        last period's rates (the CoM task, which may not use them, compensates it as a
        feed-forward), by the CoM Jacobian at this period's configuration. (The Jacobian of
        last period's solve, one period older, leaves both hands pulled out of reach 3.9 cm
        apart in height instead of mirrored: tests/test_slave_site.py.)"""
        upper = self._upper_dofs
        mujoco.mj_jacSubtreeCom(
            self.model, self.state.data, self._com_jacobian, self.robot.waist_body_id
        )
        return self._com_jacobian[:, upper] @ self._last_qdot[upper]

    def _stabilize(self) -> None:
        """The CoM reference: the standing CoM (or the pattern generator's, when walking is
        on) plus the stabilizer's offset (x, y), with the offset's rate (and the generator's
        CoM velocity) as feed-forward (:mod:`sides.slave.walking.stabilizer`)."""
        base, velocity = (self.com_start, np.zeros(3)) if self.walker is None else self._walk()
        zmp = np.asarray(zmp_from_ankle_sensors(self.robot, self.sim, self._ankles))
        if np.isfinite(zmp).all():  # in the controller's world, as the reference
            zmp = self.sensed_to_controller.transform_point([zmp[0], zmp[1], 0.0])[:2]
        offset, rate = self.stabilizer.update(self.zmp_ref, zmp, self.hand_wrenches)
        target = np.array(base, dtype=float)
        target[:2] += offset
        self.com.set_target(target)
        self.com_task.feedforward = (
            velocity + np.array([rate[0], rate[1], 0.0]) - self._upper_com_velocity()
        )

    def _holding_person(self, config: SlaveSiteConfig, scenario: Any) -> Collaborator:
        """The collaborator, holding the robot's hands where they are at t = 0.

        The person's body is where ``slave.collaborator.path`` puts it at t = 0; the hand
        poses it wants are the robot's hands then (position and orientation), expressed in
        that body frame, so the grip starts relaxed and moves with the body afterwards (the
        two worlds are aligned once, at the start, as DESIGN.md §2 does between the sites).
        """
        probe = Collaborator(config.collaborator, scenario)
        body = probe.step(0.0, 0.0, self._hand_states()).body
        inv = body.inverse()
        held = {h: inv @ pose for h, (pose, _) in self._hand_states().items()}
        person = config.collaborator.model_copy(
            update={
                f"robot_{h}_hand_{part}": tuple(float(v) for v in value)
                for h in HANDS
                for part, value in (("m", held[h].position), ("quat", held[h].quat))
            }
        )
        return Collaborator(person, scenario)

    def _hand_states(self) -> dict[Side, tuple[RigidPose, np.ndarray]]:
        """The robot's hands (grasp poses and twists, world) as the person holds them."""
        hands: dict[Side, tuple[RigidPose, np.ndarray]] = {}
        vel = np.zeros(6)
        for hand in HANDS:
            idx = self.robot.hands[hand]
            q = np.empty(4)
            mujoco.mju_mat2Quat(q, self.sim.site_xmat[idx.grasp_site_id])
            mujoco.mj_objectVelocity(
                self.model, self.sim, mujoco.mjtObj.mjOBJ_SITE, idx.grasp_site_id, vel, 0
            )
            pose = RigidPose(self.sim.site_xpos[idx.grasp_site_id].copy(), q)
            hands[hand] = (pose, np.concatenate([vel[3:], vel[:3]]))
        return hands

    def _person(self) -> None:
        """The collaborator's grip at the robot's hands, in the physics."""
        hands = self._hand_states()
        out = self.collaborator.step(self._ticks * self.dt_s, self.control_dt_s, hands)
        for hand in HANDS:
            idx = self.robot.hands[hand]
            w = out.wrenches[hand]
            lever = self.sim.site_xpos[idx.grasp_site_id] - self.sim.xipos[idx.body_id]
            self.sim.xfrc_applied[idx.body_id, :3] = w[:3]
            self.sim.xfrc_applied[idx.body_id, 3:] = w[3:] + cross3(lever, w[:3])
            self.person_wrench[hand] = np.asarray(w)

    def _check_fall(self) -> None:
        if self.fell:
            return
        waist = self.sim.site_xpos[self.robot.waist_site_id]
        up = self.sim.site_xmat[self.robot.waist_site_id].reshape(3, 3)[:, 2]
        tilt = float(np.arccos(np.clip(up[2], -1.0, 1.0)))
        if waist[2] < self.config.fall_waist_height_m or tilt > self.config.fall_tilt_rad:
            self.fell = True
            self.ctx.log.error("the robot fell (waist at %.2f m, tilted %.2f rad)", waist[2], tilt)

    # -- the participant ------------------------------------------------------------------------

    def on_set(self, changes: dict[str, object]) -> None:
        self.collaborator.configure(self.ctx.scenario.slave.collaborator)
        self._configure_rates()

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        """Advance from ``t_ns`` by ``h_ns``, any multiple of the 1 ms physics step: one
        communication step (lockstep) or one control period (realtime,
        :attr:`realtime_step_ns`). The controller runs every ``control_period_s``, the
        collaborator after it, then the physics ticks; telemetry and the step's timing values
        go out when a communication step ends, ``slave/out`` and the cameras at their rates.

        Per-tick samples (``ctx.sample``, wall time in ms): ``control_ms`` each controller
        cycle (:meth:`_control`, no physics), ``mj_step_ms`` each physics step,
        ``cycle_ms`` each whole control period (the controller, the collaborator and its
        physics steps)."""
        step_ns = self.ctx.scenario.step_ns
        if t_ns % step_ns == 0:  # a communication step begins: its timing values restart
            self.solve_ms = []
            self.pg_ms = []
            self.limit_solves = 0
        sample = self.ctx.sample
        clock = time.perf_counter
        for tick, arrived in self.ticker(t_ns, h_ns, inbox):
            self._receive(arrived)
            phase_ticks = self._ticks % self.control_every
            if phase_ticks == 0:
                self._cycle_began = clock()
                if not self.fell:
                    self._control()
                    sample("control_ms", (clock() - self._cycle_began) * 1e3)
                    self._person()
            phase = (phase_ticks + 1) / self.control_every
            if self._ref_to is not None:
                self.sim.ctrl[self.robot.actuator_ids] = self._ref_from + phase * (
                    self._ref_to - self._ref_from
                )
            began = clock()
            mujoco.mj_step(self.model, self.sim)
            ended = clock()
            sample("mj_step_ms", (ended - began) * 1e3)
            self._ticks += 1
            if self._ticks % self.control_every == 0:
                sample("cycle_ms", (ended - self._cycle_began) * 1e3)
            t_end = tick + self.dt_ns
            if t_end // self.out_period_ns > tick // self.out_period_ns:
                self._publish_out(t_end)
            if (
                self.camera_period_ns
                and t_end // self.camera_period_ns > tick // self.camera_period_ns
            ):
                self._camera(t_end)
        if (t_ns + h_ns) % step_ns == 0:  # a communication step ends
            self._end_of_step(t_ns + h_ns)

    def _end_of_step(self, t_ns: int) -> None:
        """The fall check, the telemetry and the timing values of the communication step
        that ends at ``t_ns``."""
        self._check_fall()
        self._telemetry(t_ns)
        if self.solve_ms:
            self.ctx.timing["sot_solve_ms"] = max(self.solve_ms)
            self.ctx.timing["sot_solves"] = float(self.limit_solves)
        if self.pg_ms:
            self.ctx.timing["pg_solve_ms"] = max(self.pg_ms)
        for hand in HANDS:
            self.ctx.timing[f"reference_saturated.{hand}"] = float(self.saturated[hand])

    def _pose_msg(self, site_id: int) -> Pose:
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.sim.site_xmat[site_id])
        q /= np.linalg.norm(q)
        return Pose(
            position=tuple(self.sim.site_xpos[site_id].tolist()),
            orientation=cast(Quat, tuple(q.tolist())),  # 4 floats
        )

    def _publish_out(self, t_ns: int) -> None:
        hands = {h: self._pose_msg(self.robot.hands[h].grasp_site_id) for h in HANDS}
        self.ctx.publish(
            keys.SLAVE_OUT,
            SlaveOut,
            t_ns=t_ns,
            right=hands["right"],
            left=hands["left"],
            body=self._pose_msg(self.robot.waist_site_id),
            master_seq=self.last_master[0],
            master_t_ns=self.last_master[1],
        )

    def _camera(self, t_ns: int) -> None:
        cams = self.ctx.scenario.slave.cameras
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, cams.height, cams.width)
            except Exception as exc:  # noqa: BLE001 - no GL here: the cameras go off, said once
                self.ctx.log.warning("head cameras off: no OpenGL for rendering (%s)", exc)
                self.camera_period_ns = 0
                return
        from PIL import Image

        for eye, cam in (("left", "cam_left"), ("right", "cam_right")):
            self._renderer.update_scene(self.sim, camera=cam)
            pixels = self._renderer.render()
            buf = io.BytesIO()
            Image.fromarray(pixels).save(buf, format="JPEG", quality=JPEG_QUALITY)
            self.ctx.publish(
                f"slave/camera/{eye}",
                CameraFrame,
                t_ns=t_ns,
                side=eye,
                width=cams.width,
                height=cams.height,
                data=base64.b64encode(buf.getvalue()).decode(),
            )

    def _telemetry(self, t_ns: int) -> None:
        values: dict[str, float | list[float]] = {}
        rh = self.sim.site_xpos[self.robot.hands["right"].grasp_site_id]
        values["hand_right_position"] = rh.tolist()
        waist = self.sim.site_xpos[self.robot.waist_site_id]
        values["body_position"] = [float(waist[0]), float(waist[1]), 0.0]
        values["com"] = self.sim.subtree_com[self.robot.waist_body_id].tolist()
        zmp = np.asarray(zmp_from_ankle_sensors(self.robot, self.sim))
        if np.isfinite(zmp).all():
            values["zmp"] = zmp.tolist()
            polygon = support_polygon(self.robot, self.sim)
            margin = support_margin_m(polygon, zmp) if len(polygon) >= 3 else float("nan")
            if np.isfinite(margin):  # no support polygon (a foot lifted off): no margin
                self.zmp_margin_m = margin
                values["zmp_margin_m"] = float(margin)
        values["fell"] = 1.0 if self.fell else 0.0
        if self.walker is not None:
            values["steps_taken"] = float(self.walker.steps_taken)
            values["step_wish"] = [float(v) for v in self.step_wish]
        values["joints_at_limit"] = float(self.joints_at_limit)
        values["stabilizer_offset"] = self.stabilizer.offset_m.tolist()
        values["stabilizer_plan_lean"] = self.stabilizer.plan_lean_m.tolist()
        values["limit_loop_unconverged"] = float(self.limit_loop_unconverged)
        for name, error in self.task_errors().items():
            values[f"error_{name}"] = error
        for hand in HANDS:
            values[f"person_force_{hand}"] = self.person_wrench[hand][:3].tolist()
        self.ctx.telemetry(t_ns, values)

    def safe_stop(self, reason: str) -> None:
        """Hold the current posture (the servos keep their references)."""
        self.ctx.log.warning("robot holding its posture: %s", reason)

    def close(self) -> None:
        for stepper in self.admittance.values():
            stepper.close()
