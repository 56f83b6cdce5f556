"""``telewalk site master`` with ``master.device: mhi``: the mobile haptic interface (Sec. IV).

Every 1 ms physics step (the device model's time step; DESIGN.md §2), split around
MuJoCo's ``mj_step1``/``mj_step2`` so that the simulation computes the kinematics once
and the controller reads them (:mod:`sides.master.inner_loop` has the numerics):

1. received hand poses (``net/to_master``: ``slave/out``) pass the guard
   (:mod:`sides.master.link_guard`) and become T_S, the robot hand in the world
   (the two worlds are aligned once, at the first pose received: DESIGN.md §2);
   camera frames go to the head-mounted display, whose worker thread decodes them off
   this loop (:mod:`sides.master.display`);
2. each handle's force/torque sensor, as the last physics step left it, measures the
   operator's wrench: f_M of eq. (8) (:class:`~sides.master.inner_loop.HandleWrenches`);
3. ``mj_step1``: the kinematics, velocities and bias forces of the state now; the
   handles' poses, twists and Jacobians are read from them
   (:class:`~sides.master.inner_loop.HandleFrames`);
4. the simulated operator (:mod:`sides.human.operator`) applies its grip wrench
   at each handle, in the physics;
5. the ``MasterAdmittance`` FMU (:mod:`fmus`) steps eq. (8) from f_M to the offset xΔ;
6. eq. (9) as pose arithmetic: x_d = xΔ ⊕ (T_B⁻¹ · T_S), in the base frame, then in the
   world by T_B (:func:`sides.master.scalar.desired_handle_world`).

   The admittance integrates on *world* axes, and xΔ is rotated into the base frame
   only for this composition. The result is DESIGN.md §2's formula (T_B ∘ (R_B⁻¹xΔ ⊕
   T_B⁻¹T_S) = T_S ⊕ xΔ), which is how it is computed: the base pose cancels. An offset
   integrated on base axes would swing with the base whenever it turns (T_S + R_B xΔ
   with R_B changing and no force acting), which the operator would feel as a push from
   nowhere; the paper's eq. (9) has a base that only translates, where the two
   coincide. (M, B, K are the same on x, y, z in the scenario, so the axes of
   integration change nothing else.)
7. the inner loop: one warm-started IK step toward x_d within the joint limits
   (:class:`~sides.master.inner_loop.TrackingIk`), and a computed-gravity joint PD
   within the motors' limits (:class:`~sides.master.inner_loop.JointServo`);
8. the base goes toward the placement of Fig. 4 (:mod:`sides.master.base_placement`)
   under a PD within its speed and acceleration limits; its pose enters eq. (9), so
   what the robot's hands do is shown in world coordinates;
9. ``mj_step2``: the forces, the sensors and the integration to the next tick.

At the link rate it publishes ``master/out`` (the measured wrenches, the
grippers and the head reference); at the end of every communication step,
telemetry (handle poses, base pose, xΔ, manipulabilities, joint states) and timing
(with each tick's wall cost ``tick_ms`` and its physics part ``mj_step_ms``).
:meth:`MasterMhi.step` takes any whole number of ticks: the communication step in
lockstep mode, one tick (:attr:`MasterMhi.realtime_step_ns`) in realtime mode.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol

import mujoco
import numpy as np

from fmus.models.master_admittance import SPEC as MASTER_ADMITTANCE
from fmus.stepper import FmuStepper
from sides.admittances import master_admittance_parameters
from sides.bus import keys
from sides.bus.messages import ArmReference, CameraFrame, MasterOut, SlaveOut
from sides.cameras import worker_scheduling
from sides.geometry import FloatArray, Pose, Quat, Vec3, quat_canonical
from sides.human.operator import Grip, Operator
from sides.master.base_placement import (
    BaseController,
    BaseGains,
    BaseLimits,
    geometry_of,
    optimal_base_pose,
    wrap_angle,
)
from sides.master.config import CONFIG, MasterSiteConfig
from sides.master.device import ARMS, Arm, MhiModel
from sides.master.display import HeadMountedDisplay
from sides.master.ik import IkSettings, solve_ik
from sides.master.inner_loop import (
    ArmJoints,
    HandleFrames,
    HandleWrenches,
    JointServo,
    TrackingIk,
    consecutive_slice,
)
from sides.master.kinematics import handle_pose, translational_manipulability
from sides.master.link_guard import make_guards, rejected_counts
from sides.master.scalar import desired_handle_world
from sides.runtime import Inbound, Participant, SiteContext, Ticker
from sides.units import NS_PER_S

#: The link key of what the master sends (its rate: network.rates_hz or network.rate_hz).
OUT_KEY = "master/out"
MS_PER_S = 1e3
#: The admittance FMU's inputs x_s (the received position, for its x_d output): unused here,
#: eq. (9) is composed with poses in the site.
_NO_X_S = (0.0, 0.0, 0.0)
#: The rotational half of xΔ (the FMU's outputs 3..5) after the translational one.
_X_DELTA_SIZE = 6


class HandleHolder(Protocol):
    """Whoever holds the handles in the physics (:class:`Operator` by default): the grip
    it applies, and the grippers and the head that ``master/out`` carries."""

    @property
    def gripper(self) -> Mapping[Arm, float]:
        """Per arm, the gripper aperture reference (0 closed .. 1 open)."""
        ...

    def grip(
        self,
        t_s: float,
        h_s: float,
        positions: Sequence[Sequence[float]],
        quats: Sequence[Sequence[float]],
        twists: Sequence[Sequence[float]],
    ) -> Grip:
        """The grip at ``t_s`` on the handles (position m, quaternion, twist per arm in
        :data:`ARMS` order, world axes), acting until ``t_s + h_s``: its wrenches, where
        the hands want to be, the body."""
        ...

    def head_quat(self, body_yaw_rad: float) -> FloatArray:
        """The head's orientation (w, x, y, z) in the world for the body's yaw."""
        ...

    def configure(self, scenario_operator: Any) -> None:
        """New scenario parameters (an event changed ``master.operator``)."""
        ...


class MasterMhi(Participant):
    """The master site: operator, two haptic arms on a mobile base, eq. (8) and (9)."""

    role: ClassVar[str] = "master"
    #: The physics and haptic tick: the time step of ``mhi.xml`` (checked at construction).
    TICK_NS: ClassVar[int] = 1_000_000
    #: Realtime mode steps the site one tick at a time.
    realtime_step_ns: ClassVar[int | None] = TICK_NS

    def __init__(
        self,
        ctx: SiteContext,
        config: MasterSiteConfig = CONFIG,
        *,
        holder: HandleHolder | None = None,
    ) -> None:
        """The site of ``ctx``'s scenario; ``holder`` holds the handles (the scenario's
        operator by default): the seam through which tests prescribe the wrenches."""
        super().__init__(ctx)
        self.config = config
        self.mhi = MhiModel()
        self.model = self.mhi.model
        self.data = self.mhi.make_data()
        self.dt_s = float(self.model.opt.timestep)
        self.dt_ns = round(self.dt_s * NS_PER_S)
        if self.dt_ns != self.TICK_NS:
            raise ValueError(
                f"{self.mhi.xml_path.name}: time step {self.dt_ns} ns, the site ticks "
                f"every {self.TICK_NS} ns"
            )
        self.ticker = Ticker(self.dt_ns)
        self.geometry = geometry_of(self.mhi)
        b = config.base
        self.base_ctl = BaseController(
            BaseGains(b.kp_per_s, b.kd, b.kp_yaw_per_s, b.kd_yaw),
            BaseLimits(
                b.max_speed_m_s, b.max_accel_m_s2, b.max_yaw_rate_rad_s, b.max_yaw_accel_rad_s2
            ),
        )
        base = self.mhi.base
        self._base_qpos = consecutive_slice(base.qpos_adr, "base qpos addresses")
        self._base_dof = consecutive_slice(base.dof_adr, "base dof addresses")
        self._base_ctrl = consecutive_slice(base.actuator_ids, "base actuators")
        ik = config.ik
        self.ik_settings = IkSettings(
            damping=ik.damping, null_gain=ik.null_gain, max_step=ik.max_step_rad
        )
        self.joints = ArmJoints.of(self.mhi)
        self.sensors = HandleWrenches(self.mhi, self.data)
        self.frames = HandleFrames(self.mhi, self.joints, self.data)
        self.servo = JointServo(self.joints, config.servo.kp, config.servo.kd, self.data)
        self._arm_q = self.data.qpos[self.joints.qpos]
        self._base_q = self.data.qpos[self._base_qpos]
        self._base_qd = self.data.qvel[self._base_dof]
        self._base_u = self.data.ctrl[self._base_ctrl]
        bodies = [self.mhi.arms[arm].handle_body_id for arm in ARMS]
        #: Per arm: the handle body's rows of xfrc_applied and of xipos (its centre of mass).
        self._grip_bodies = [(self.data.xfrc_applied[b], self.data.xipos[b]) for b in bodies]
        self.operator: HandleHolder = (
            holder
            if holder is not None
            else Operator(config.operator, ctx.scenario.master.operator)
        )
        self.admittance = {
            arm: FmuStepper(
                MASTER_ADMITTANCE,
                step_s=self.dt_s,
                parameters=master_admittance_parameters(ctx.scenario.master.admittance),
                name=f"admittance_{arm}",
            )
            for arm in ARMS
        }
        self._place_device_at_start()
        self.guards = make_guards(config.guard, initial=None)
        #: Per arm: its name, its admittance FMU and its guard (the tick's loop).
        self._arm_loops = [(arm, self.admittance[arm], self.guards[arm]) for arm in ARMS]
        self.t_s_world: dict[Arm, Pose] = dict(self._start_handles)  # T_S before any arrival
        self._t_s_floats = [self._floats(self.t_s_world[arm]) for arm in ARMS]
        self._world_offset: np.ndarray | None = None  # robot world → master world, m
        self.x_delta: dict[Arm, np.ndarray] = {arm: np.zeros(_X_DELTA_SIZE) for arm in ARMS}
        #: x_d of eq. (9) per arm, world frame: (position m, quaternion).
        self.x_d_world: dict[Arm, tuple[Vec3, Quat]] = {
            arm: self._floats(self._start_handles[arm]) for arm in ARMS
        }
        self._last_place: tuple[float, float, float] | None = None
        self.display = HeadMountedDisplay(ctx.log, scheduling=worker_scheduling(ctx.scenario.mode))
        self.last_out: MasterOut | None = None
        self._out_seq = 0
        self._configure_rates()

    # -- set-up ---------------------------------------------------------------------------------

    def _configure_rates(self) -> None:
        net = self.ctx.scenario.network
        self.out_period_ns = round(NS_PER_S / net.rates_hz.get(OUT_KEY, net.rate_hz))

    def _place_device_at_start(self) -> None:
        """Put the base at the placement for the operator's hands, the handles in them.

        The arms' postures are solved to convergence (:func:`solve_ik`), then the device
        settles under the servo for ``settle_s`` with the base standing.
        """
        self.frames.update()
        self._last_grip: Grip = self.operator.grip(
            0.0, 0.0, self.frames.position, self.frames.quat, self.frames.twist
        )
        left, right = ARMS.index("left"), ARMS.index("right")
        grip = self._last_grip
        place = optimal_base_pose(
            grip.hand_positions[left], grip.hand_positions[right], self.geometry, 0.0
        )
        self.data.qpos[self._base_qpos] = (place.x_m, place.y_m, place.yaw_rad)
        mujoco.mj_forward(self.model, self.data)
        for i, arm in enumerate(ARMS):
            ik = solve_ik(self.mhi, self.data, arm, grip.hand_positions[i], grip.hand_quats[i])
            self.data.qpos[self.mhi.arms[arm].qpos_adr] = ik.q
        mujoco.mj_forward(self.model, self.data)
        self.ik = TrackingIk(
            self.joints,
            self.frames,
            self._arm_q,
            self.ik_settings,
            self.config.ik.track_orientation,
        )
        self.servo.follow(self.ik.q_desired)  # the servo reads the IK's q_d in place
        for _ in range(round(self.config.settle_s / self.dt_s)):
            mujoco.mj_step1(self.model, self.data)
            self.servo.apply()
            self.data.ctrl[self._base_ctrl] = 0.0
            mujoco.mj_step2(self.model, self.data)
        self._start_handles = {arm: self._handle_pose(arm) for arm in ARMS}

    # -- state ----------------------------------------------------------------------------------

    @property
    def frames_received(self) -> int:
        """Camera frames the head-mounted display decoded and showed (collected so far)."""
        return self.display.frames_received

    @property
    def frames_rejected(self) -> int:
        """Camera frames it could not show: not decodable, or not the size they say."""
        return self.display.frames_rejected

    @property
    def hmd_view(self) -> dict[str, np.ndarray]:
        """The head-mounted display's view: the last frame shown of each eye."""
        return self.display.view

    def _handle_pose(self, arm: Arm) -> Pose:
        p, q = handle_pose(self.mhi, self.data, arm)
        return Pose(p, q)

    @staticmethod
    def _floats(pose: Pose) -> tuple[Vec3, Quat]:
        return tuple(pose.position.tolist()), tuple(pose.quat.tolist())

    # -- inputs from the link -------------------------------------------------------------------

    def _receive(self, t_s: float, messages: Sequence[Any]) -> None:
        for msg in messages:
            if isinstance(msg, SlaveOut):
                if self._world_offset is None:  # align the worlds once (DESIGN.md §2)
                    robot_mid = (np.asarray(msg.right.position) + np.asarray(msg.left.position)) / 2
                    ours = (
                        self._start_handles["right"].position + self._start_handles["left"].position
                    ) / 2
                    self._world_offset = ours - robot_mid
                arm: Arm
                for arm, pose in (("right", msg.right), ("left", msg.left)):
                    p = np.asarray(pose.position) + self._world_offset
                    self.guards[arm].offer(msg.t_ns / NS_PER_S, p, pose.orientation)
            elif isinstance(msg, CameraFrame):
                self.display.show(msg)  # decoded in the display's worker

    # -- control --------------------------------------------------------------------------------

    def _control_tick(self, t_s: float) -> float:
        """One 1 ms tick at ``t_s`` (the module docstring's steps 2–9); returns the wall time
        spent in MuJoCo's step, s."""
        m, d, frames = self.model, self.data, self.frames
        measured = self.sensors.measure()  # f_M: sensors and frames of the last step
        began = time.perf_counter()
        mujoco.mj_step1(m, d)
        physics_s = time.perf_counter() - began
        frames.update()
        self._last_grip = grip = self.operator.grip(
            t_s, self.dt_s, frames.position, frames.quat, frames.twist
        )
        # The operator's grip acts at the grip centre, in the physics (per arm: force N,
        # torque N·m, world axes). xfrc_applied acts at the body's centre of mass (the
        # sensors see it, unlike a joint-space force): the torque gains the lever's
        # moment, (h − c) × f.
        for (xfrc, com), (hx, hy, hz), (fx, fy, fz, tx, ty, tz) in zip(
            self._grip_bodies, frames.position, grip.wrenches, strict=True
        ):
            cx, cy, cz = com.tolist()
            lx, ly, lz = hx - cx, hy - cy, hz - cz
            xfrc[:] = (
                fx,
                fy,
                fz,
                tx + ly * fz - lz * fy,
                ty + lz * fx - lx * fz,
                tz + lx * fy - ly * fx,
            )
        positions: list[Vec3] = []
        quats: list[Quat] = []
        for i, (arm, stepper, guard) in enumerate(self._arm_loops):
            # Eq. (8) on world axes (see the module docstring), then eq. (9).
            x_delta = stepper.step_vector(measured[i] + _NO_X_S)[:_X_DELTA_SIZE]
            self.x_delta[arm] = x_delta
            reference = guard.reference(t_s)
            if reference is not None and reference is not self.t_s_world[arm]:
                self.t_s_world[arm] = reference
                self._t_s_floats[i] = self._floats(reference)
            p_s, q_s = self._t_s_floats[i]
            x_d = desired_handle_world(x_delta.tolist(), p_s, q_s)
            self.x_d_world[arm] = x_d
            positions.append(x_d[0])
            quats.append(x_d[1])
        self.ik.step(positions, quats)
        self.servo.apply()
        self._drive_base()
        began = time.perf_counter()
        mujoco.mj_step2(m, d)
        return physics_s + time.perf_counter() - began

    def _drive_base(self) -> None:
        """The base's velocity command toward the placement of Fig. 4 for the targets x_d.

        Placed for where the handles are going (x_d), not where they lag behind: the base is
        the slow part of the device and must not keep the arms at their reach. The
        placement's own velocity (its change over the tick) is the PD's feed-forward.
        """
        pose = self._base_q.tolist()
        place = optimal_base_pose(
            self.x_d_world["left"][0], self.x_d_world["right"][0], self.geometry, pose[2]
        )
        target = (place.x_m, place.y_m, place.yaw_rad)
        last = self._last_place
        if last is None:
            target_velocity = (0.0, 0.0, 0.0)
        else:
            target_velocity = (
                (target[0] - last[0]) / self.dt_s,
                (target[1] - last[1]) / self.dt_s,
                wrap_angle(target[2] - last[2]) / self.dt_s,
            )
        self._last_place = target
        self._base_u[:] = self.base_ctl.command_tuple(
            pose, self._base_qd.tolist(), target, self.dt_s, target_velocity
        )

    # -- the participant ------------------------------------------------------------------------

    def on_set(self, changes: dict[str, object]) -> None:
        self.operator.configure(self.ctx.scenario.master.operator)
        for stepper in self.admittance.values():
            stepper.set_parameters(
                master_admittance_parameters(self.ctx.scenario.master.admittance)
            )
        self._configure_rates()

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        """Advance by ``h_ns``, a whole number of ticks (a communication step, or one tick).

        Each tick's wall cost (receiving, control, physics, ``master/out`` when due) is
        sampled as ``tick_ms`` and its physics part as ``mj_step_ms``; telemetry is
        published when a communication step ends. The camera frames decoded meanwhile are
        collected after the ticks; the step that reaches the scenario's duration waits for
        the last of them, so the run's final frame counts are exact.

        Raises:
            ValueError: ``h_ns`` is not a positive multiple of the tick.
        """
        if h_ns <= 0 or h_ns % self.dt_ns:
            raise ValueError(f"step of {h_ns} ns is not a whole number of {self.dt_ns} ns ticks")
        began = time.perf_counter()
        sample = self.ctx.sample
        for tick, arrived in self.ticker(t_ns, h_ns, inbox):
            tick_began = time.perf_counter()
            t_s = tick / NS_PER_S
            self._receive(t_s, arrived)
            physics_s = self._control_tick(t_s)
            t_end = tick + self.dt_ns
            if t_end // self.out_period_ns > tick // self.out_period_ns:
                self._publish_out(t_end)
            sample("tick_ms", (time.perf_counter() - tick_began) * MS_PER_S)
            sample("mj_step_ms", physics_s * MS_PER_S)
        if (t_ns + h_ns) % self.ctx.scenario.step_ns == 0:
            self._telemetry(t_ns + h_ns)
        self.ctx.timing["control_ms_per_tick"] = (
            (time.perf_counter() - began) * MS_PER_S / (h_ns / self.dt_ns)
        )
        self.display.collect(wait=t_ns + h_ns >= self.ctx.scenario.duration_ns)
        self.ctx.timing["frames_received"] = float(self.frames_received)
        self.ctx.timing["frames_rejected"] = float(self.frames_rejected)

    def _publish_out(self, t_ns: int) -> None:
        arms = {}
        for arm, wrench in zip(ARMS, self.sensors.measure(), strict=True):
            arms[arm] = ArmReference(wrench=wrench, gripper=self.operator.gripper[arm])
        head_quat = self.operator.head_quat(self._last_grip.body[2])
        head = tuple(float(v) for v in quat_canonical(head_quat))
        self.last_out = self.ctx.publish(
            keys.MASTER_OUT, MasterOut, t_ns=t_ns, right=arms["right"], left=arms["left"], head=head
        )

    def _telemetry(self, t_ns: int) -> None:
        """The communication step's telemetry, from the last tick's frames (``mj_step2``
        leaves the kinematics that ``mj_step1`` computed, the state the sample shows)."""
        values: dict[str, float | list[float]] = {}
        frames = self.frames
        for i, arm in enumerate(ARMS):
            values[f"hand_{arm}_position"] = list(frames.position[i])
            values[f"hand_{arm}_orientation"] = list(frames.quat[i])
            values[f"x_delta_{arm}"] = self.x_delta[arm].tolist()
            values[f"manipulability_{arm}"] = translational_manipulability(
                frames.jacobian[i][:, self.mhi.arms[arm].dof_adr]
            )
            values[f"q_{arm}"] = self.data.qpos[self.mhi.arms[arm].qpos_adr].tolist()
            values[f"remote_{arm}_position"] = list(self._t_s_floats[i][0])
        values["base_pose"] = self.data.qpos[self._base_qpos].tolist()
        if self._world_offset is not None:  # robot world → master world (DESIGN.md §2)
            values["world_offset"] = self._world_offset.tolist()
        x, y, yaw = self._last_grip.body
        # The operator's body, under the name the report plots as the body (Fig. 6/7).
        values["body_position"] = [x, y, yaw]
        self.ctx.telemetry(t_ns, values)
        rejected = rejected_counts(self.guards)
        self.ctx.timing.update({k: float(v) for k, v in rejected.items()})

    def safe_stop(self, reason: str) -> None:
        """Stop the base and hold the arms where they are (motors at the servo's hold)."""
        self.data.ctrl[self._base_ctrl] = 0.0
        self.ik.hold(self.data.qpos[self.joints.qpos])
        self.ctx.log.warning("master stopped: %s", reason)
        self.display.close()

    def close(self) -> None:
        self.display.close()
        for stepper in self.admittance.values():
            stepper.close()
