"""``telewalk site slave`` with ``slave.robot: hrp2``: the humanoid in MuJoCo and its controller.

The site composes the robot's controller (:mod:`sides.slave.controller`: the Stack of Tasks
with the hands' admittances, balance and walking, every 5 ms) with what a site has and a
controller does not: the physics (every 1 ms, DESIGN.md §2; the servo references ramped over
each control period), the collaborator, who pulls on the hands in the physics so that the
wrist sensors measure what the person does (:mod:`sides.slave.collaborator`), the link, the
head cameras and the telemetry.

At the link rate it publishes ``slave/out`` (both hand poses, the waist pose, the last
master message applied), head-camera JPEGs at ``slave.cameras.rate_hz`` (rendered
headless in a worker thread, off the control loop: :mod:`sides.slave.head_cameras`),
telemetry (CoM, ZMP from the ankle sensors and its margin in the support polygon, task
errors per level, the joints at a limit, the stabilizer's offset, ``fell``, and ``qpos``,
the whole configuration, to replay the robot) and timing (``sot_solve_ms``, the slowest
solve of the step, ``sot_solves``, the most solves a limits loop took, and, walking,
``pg_solve_ms``, the slowest pattern-generator period; with the cameras on, their
``camera_*`` values); walking, the telemetry adds ``steps_taken`` and ``step_wish``. A
fall (waist too low or tilted) is sticky: the servos hold, the report's ``fell`` turns true
and the run exits 1 (DESIGN.md §4).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless cameras; must precede MuJoCo's import

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Protocol, cast

import mujoco
import numpy as np
import numpy.typing as npt

from sides.bus import keys
from sides.bus.messages import MasterOut, Pose, SlaveOut
from sides.geometry import Pose as RigidPose
from sides.geometry import Quat, cross3
from sides.runtime import Inbound, Participant, SiteContext, Ticker
from sides.slave.collaborator import Collaborator
from sides.slave.config import CONFIG, SlaveSiteConfig
from sides.slave.controller import AdmittanceDamping, RobotController, StepRule
from sides.slave.controller.stack import HANDS
from sides.slave.head_cameras import HEAD_CAMERAS, HeadCameraConfig, HeadCameras
from sides.slave.robot import HumanoidModel
from sides.slave.sensors import zmp_from_ankle_sensors
from sides.slave.soles import support_margin_m, support_polygon
from sides.slave.walking import decide_step
from sides.slave.walking.footsteps import Side
from sides.units import NS_PER_S

#: The link key of what the robot sends (its rate: network.rates_hz or network.rate_hz).
OUT_KEY = "slave/out"


class HeldWrenches(Protocol):
    """What a person holding the robot's hands does this period: a wrench (6,: force N,
    torque N·m, world axes, at the grasp point) per hand."""

    @property
    def wrenches(self) -> Mapping[Side, npt.ArrayLike]: ...


class HandHolder(Protocol):
    """Whoever holds the robot's hands in the physics (:class:`Collaborator` by default)."""

    def step(
        self, t_s: float, h_s: float, hands: Mapping[Side, tuple[RigidPose, np.ndarray]]
    ) -> HeldWrenches:
        """The wrenches at ``t_s`` on the hands (grasp pose and twist per hand, world)."""
        ...

    def configure(self, scenario: Any) -> None:
        """New scenario parameters (an event changed ``slave.collaborator``)."""
        ...


class SlaveHrp2(Participant):
    """The robot site: the humanoid in MuJoCo, its controller, the collaborator."""

    role: ClassVar[str] = "slave"
    #: Realtime mode steps one control period at a time (the default config's; a site with
    #: another ``control_period_s`` is still stepped correctly, by any multiple of 1 ms).
    realtime_step_ns: ClassVar[int | None] = round(CONFIG.control_period_s * NS_PER_S)

    def __init__(
        self,
        ctx: SiteContext,
        config: SlaveSiteConfig = CONFIG,
        *,
        step_rule: StepRule = decide_step,
        holder: HandHolder | None = None,
        clock: Callable[[], float] = time.perf_counter,
        cameras: HeadCameraConfig = HEAD_CAMERAS,
    ) -> None:
        """The site of ``ctx``'s scenario; ``step_rule`` decides the steps when walking (the
        paper's by default) and ``holder`` holds the hands (the scenario's collaborator by
        default): the seams through which tests and benchmarks script a walk or a push.
        ``clock`` (s) times the per-tick samples and the controller's parts (a benchmark
        may give the thread's CPU time). ``cameras`` is the head cameras' pipeline (their
        latency, their renderer; the scenario has their rate and size)."""
        super().__init__(ctx)
        self.config = config
        self.clock = clock
        self.robot = HumanoidModel()
        self.model = self.robot.model
        self.sim = self.robot.make_data(config.start_keyframe)  # the physics
        self.dt_s = float(self.model.opt.timestep)
        self.dt_ns = round(self.dt_s * NS_PER_S)
        self.ticker = Ticker(self.dt_ns)
        self._ticks = 0
        self._cycle_began = 0.0  # perf_counter at the current control period's start
        sc = ctx.scenario.slave
        self.controller = RobotController(
            self.robot,
            self.sim,
            config,
            AdmittanceDamping(
                sc.hand_admittance.damping_Ns_per_m, sc.hand_admittance.damping_Nms_per_rad
            ),
            walking=bool(sc.walking),
            pattern_generator=sc.pattern_generator,
            step_rule=step_rule,
            log=ctx.log,
            clock=clock,
        )
        self.control_every = self.controller.control_every
        self.control_dt_s = self.controller.control_dt_s
        self.last_master = (-1, -1)
        self.collaborator: HandHolder = (
            holder if holder is not None else self._holding_person(config, sc.collaborator)
        )
        self.person_wrench = {h: np.zeros(6) for h in HANDS}
        self.fell = False
        self.zmp_margin_m = float("nan")
        self.solve_ms: list[float] = []
        self.pg_ms: list[float] = []  # the pattern generator's periods of this step
        self.limit_solves = 0  # the most solves of a clamping loop in this step
        self.cameras = HeadCameras(ctx, self.model, self.dt_ns, cameras)
        self._ref_from: np.ndarray | None = None
        self._ref_to: np.ndarray | None = None
        self._configure_rates()

    def _configure_rates(self) -> None:
        net = self.ctx.scenario.network
        self.out_period_ns = round(NS_PER_S / net.rates_hz.get(OUT_KEY, net.rate_hz))
        self.cameras.configure()

    # -- the link and the controller ------------------------------------------------------------

    def _receive(self, messages: Sequence[Any]) -> None:
        """The master's messages of this tick, in order, as the controller's commands."""
        for msg in messages:
            if not isinstance(msg, MasterOut):
                continue
            self.controller.command(
                {
                    "right": np.asarray(msg.right.wrench, dtype=float),
                    "left": np.asarray(msg.left.wrench, dtype=float),
                },
                np.asarray(msg.head),
                (float(msg.right.gripper), float(msg.left.gripper)),
            )
            self.last_master = (msg.seq, msg.t_ns)

    def _control(self) -> None:
        """One control period of the controller, its timing kept for this step, and the
        servos' references ramped over the next period (as a robot's servo layer
        interpolates: a 200 Hz staircase would shake the stiff servos, and the wrist sensors
        would measure the shaking)."""
        controller = self.controller
        controller.step(self.sim)
        self.solve_ms.append(controller.stack.solve_ms)
        clamp = controller.stack.last_clamp
        if clamp is not None:
            self.limit_solves = max(self.limit_solves, clamp.solves)
        if controller.walking is not None:
            self.pg_ms.append(controller.walking.pg_ms)
        self._ref_from = self.sim.ctrl[self.robot.actuator_ids].copy()
        self._ref_to = controller.servo_references()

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
            w = np.asarray(out.wrenches[hand])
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
        go out when a communication step ends, ``slave/out`` and the cameras at their rates
        (a camera tick only captures the configuration: the frames are rendered in the
        cameras' worker and published one latency later, :mod:`sides.slave.head_cameras`).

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
        clock = self.clock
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
            self.cameras.tick(t_end, self.sim.qpos)
        if (t_ns + h_ns) % step_ns == 0:  # a communication step ends
            self._end_of_step(t_ns + h_ns)

    def _end_of_step(self, t_ns: int) -> None:
        """The fall check, the telemetry and the timing values of the communication step
        that ends at ``t_ns``."""
        self._check_fall()
        self._telemetry(t_ns)
        self.ctx.timing.update(self.cameras.take_timing())
        if self.solve_ms:
            self.ctx.timing["sot_solve_ms"] = max(self.solve_ms)
            self.ctx.timing["sot_solves"] = float(self.limit_solves)
        if self.pg_ms:
            self.ctx.timing["pg_solve_ms"] = max(self.pg_ms)
        saturated = self.controller.hands.saturated
        for hand in HANDS:
            self.ctx.timing[f"reference_saturated.{hand}"] = float(saturated[hand])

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
        controller = self.controller
        if controller.walking is not None:
            values["steps_taken"] = float(controller.walking.walker.steps_taken)
            values["step_wish"] = [float(v) for v in controller.walking.step_wish]
        values["joints_at_limit"] = float(controller.joints_at_limit)
        stabilizer = controller.balance.stabilizer
        values["stabilizer_offset"] = stabilizer.offset_m.tolist()
        values["stabilizer_plan_lean"] = stabilizer.plan_lean_m.tolist()
        values["limit_loop_unconverged"] = float(controller.limit_loop_unconverged)
        for name, error in controller.task_errors().items():
            values[f"error_{name}"] = error
        for hand in HANDS:
            values[f"person_force_{hand}"] = self.person_wrench[hand][:3].tolist()
        # The right wrist's measured force (world, the environment's on the hand, weight
        # tared) of the last control period: the robot side of docs/measures.md's force error.
        values["hand_force_right"] = controller.hands.measured["right"][:3].tolist()
        # The whole configuration (the free waist's position and quaternion, then the joints
        # in the model's order), so that a recording can replay the robot afterwards.
        values["qpos"] = self.sim.qpos.tolist()
        self.ctx.telemetry(t_ns, values)

    def safe_stop(self, reason: str) -> None:
        """Hold the current posture (the servos keep their references)."""
        self.ctx.log.warning("robot holding its posture: %s", reason)
        self.cameras.close()

    def close(self) -> None:
        self.cameras.close()
        self.controller.close()
