"""``telewalk site master`` with ``master.device: mhi``: the mobile haptic interface (Sec. IV).

Every 1 ms physics step (the device model's time step; DESIGN.md §2):

1. received hand poses (``net/to_master``: ``slave/out``) pass the guard
   (:mod:`sides.master.link_guard`) and become T_S, the robot hand in the world
   (the two worlds are aligned once, at the first pose received: DESIGN.md §2);
   camera frames are decoded and kept as the head-mounted display's view;
2. the simulated operator (:mod:`sides.master.operator`) applies its grip wrench
   at each handle, in the physics;
3. each handle's force/torque sensor measures it: f_M of eq. (8), stepped by the
   ``MasterAdmittance`` FMU (:mod:`fmus`) to the offset xΔ;
4. eq. (9) as pose arithmetic (:func:`sides.master.poses.desired_handle_pose`):
   x_d = xΔ ⊕ (T_B⁻¹ · T_S), in the base frame, then in the world by T_B.

   The admittance integrates on *world* axes, and xΔ is rotated into the base frame
   only for this composition. The result is DESIGN.md §2's formula (T_B ∘ (R_B⁻¹xΔ ⊕
   T_B⁻¹T_S) = T_S ⊕ xΔ), but an offset integrated on base axes would swing with the
   base whenever it turns (T_S + R_B xΔ with R_B changing and no force acting), which the
   operator would feel as a push from nowhere; the paper's eq. (9) has a base that only
   translates, where the two coincide. (M, B, K are the same on x, y, z in the scenario,
   so the axes of integration change nothing else.)
5. the inner loop: IK toward x_d within the joint limits, and a computed-gravity
   joint PD within the motors' limits;
6. the base goes toward the placement of Fig. 4 (:mod:`sides.master.base_placement`)
   under a PD within its speed and acceleration limits; its pose enters eq. (9), so
   what the robot's hands do is shown in world coordinates.

At the link rate it publishes ``master/out`` (the measured wrenches, the
grippers and the head reference); every communication step, telemetry (handle
poses, base pose, xΔ, manipulabilities, joint states) and timing.
"""

from __future__ import annotations

import base64
import io
import time
from collections.abc import Sequence
from typing import Any, ClassVar

import mujoco
import numpy as np

from fmus.models.master_admittance import SPEC as MASTER_ADMITTANCE
from fmus.stepper import FmuStepper
from sides.admittances import master_admittance_parameters
from sides.bus import keys
from sides.bus.messages import ArmReference, CameraFrame, MasterOut, SlaveOut
from sides.master.base_placement import (
    BaseController,
    BaseGains,
    BaseLimits,
    geometry_of,
    optimal_base_pose,
    wrap_angle,
)
from sides.master.config import CONFIG, MasterSiteConfig
from sides.master.kinematics import (
    ARMS,
    Arm,
    IkSettings,
    MhiModel,
    handle_jacobian,
    handle_pose,
    handle_wrench,
    solve_ik,
    translational_manipulability,
)
from sides.master.link_guard import make_guards, rejected_counts
from sides.master.operator import Operator
from sides.master.poses import (
    Pose,
    compose,
    desired_handle_pose,
    quat_canonical,
    wrench_in_frame,
)
from sides.runtime import Inbound, Participant, SiteContext, Ticker

NS_PER_S = 1_000_000_000
#: The link key of what the master sends (its rate: network.rates_hz or network.rate_hz).
OUT_KEY = "master/out"


class MasterMhi(Participant):
    """The master site: operator, two haptic arms on a mobile base, eq. (8) and (9)."""

    role: ClassVar[str] = "master"

    def __init__(self, ctx: SiteContext, config: MasterSiteConfig = CONFIG) -> None:
        super().__init__(ctx)
        self.config = config
        self.mhi = MhiModel()
        self.model = self.mhi.model
        self.data = self.mhi.make_data()
        self.dt_s = float(self.model.opt.timestep)
        self.dt_ns = round(self.dt_s * NS_PER_S)
        self.ticker = Ticker(self.dt_ns)
        self.geometry = geometry_of(self.mhi)
        b = config.base
        self.base_ctl = BaseController(
            BaseGains(b.kp_per_s, b.kd, b.kp_yaw_per_s, b.kd_yaw),
            BaseLimits(
                b.max_speed_m_s, b.max_accel_m_s2, b.max_yaw_rate_rad_s, b.max_yaw_accel_rad_s2
            ),
        )
        self.ik_settings = IkSettings(max_iterations=config.ik.iterations_per_step)
        self.kp = np.asarray(config.servo.kp)
        self.kd = np.asarray(config.servo.kd)
        self.operator = Operator(config.operator, ctx.scenario.master.operator)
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
        self.t_s_world: dict[Arm, Pose] = dict(self._start_handles)  # T_S before any arrival
        self._world_offset: np.ndarray | None = None  # robot world → master world, m
        self.x_delta: dict[Arm, np.ndarray] = {arm: np.zeros(6) for arm in ARMS}
        self.x_d_world: dict[Arm, Pose] = dict(self._start_handles)
        self._last_place: np.ndarray | None = None
        self.q_desired = {arm: self.data.qpos[self.mhi.arms[arm].qpos_adr].copy() for arm in ARMS}
        self.frames_received = 0
        self.frames_rejected = 0  # not decodable, or not the size they say
        self.hmd_view: dict[str, np.ndarray] = {}
        self.last_out: MasterOut | None = None
        self._out_seq = 0
        self._configure_rates()

    # -- set-up ---------------------------------------------------------------------------------

    def _configure_rates(self) -> None:
        net = self.ctx.scenario.network
        self.out_period_ns = round(NS_PER_S / net.rates_hz.get(OUT_KEY, net.rate_hz))

    def _place_device_at_start(self) -> None:
        """Put the base at the placement for the operator's hands, the handles in them."""
        out = self.operator.step(0.0, 0.0, self._handles())  # where the hands want to be
        targets = out.hand_targets
        place = optimal_base_pose(
            targets["left"].position, targets["right"].position, self.geometry, 0.0
        )
        base = self.mhi.base
        self.data.qpos[base.qpos_adr] = place.as_array()
        mujoco.mj_forward(self.model, self.data)
        for arm in ARMS:
            ik = solve_ik(self.mhi, self.data, arm, targets[arm].position, targets[arm].quat)
            self.data.qpos[self.mhi.arms[arm].qpos_adr] = ik.q
        mujoco.mj_forward(self.model, self.data)
        self.q_desired = {arm: self.data.qpos[self.mhi.arms[arm].qpos_adr].copy() for arm in ARMS}
        for _ in range(round(self.config.settle_s / self.dt_s)):
            self._servo()
            self.data.ctrl[base.actuator_ids] = 0.0
            mujoco.mj_step(self.model, self.data)
        self._start_handles = {arm: self._handle_pose(arm) for arm in ARMS}

    # -- state ----------------------------------------------------------------------------------

    def _handle_pose(self, arm: Arm) -> Pose:
        p, q = handle_pose(self.mhi, self.data, arm)
        return Pose(p, q)

    def _handles(self) -> dict[Arm, tuple[Pose, np.ndarray]]:
        out: dict[Arm, tuple[Pose, np.ndarray]] = {}
        vel = np.zeros(6)
        for arm in ARMS:
            site = self.mhi.arms[arm].handle_site_id
            mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
            out[arm] = (self._handle_pose(arm), np.concatenate([vel[3:], vel[:3]]))
        return out

    def _base_pose(self) -> Pose:
        site = self.mhi.base.center_site_id
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.data.site_xmat[site])
        return Pose(self.data.site_xpos[site].copy(), q)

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
                for arm, pose in (("right", msg.right), ("left", msg.left)):
                    p = np.asarray(pose.position) + self._world_offset
                    self.guards[arm].offer(msg.t_ns / NS_PER_S, p, pose.orientation)  # type: ignore[index]
            elif isinstance(msg, CameraFrame):
                self._show(msg)

    def _show(self, frame: CameraFrame) -> None:
        """Decode a camera frame into the head-mounted display's view of that eye."""
        from PIL import Image  # only needed when frames arrive

        try:
            image = Image.open(io.BytesIO(base64.b64decode(frame.data, validate=True)))
            view = np.asarray(image.convert("RGB"))
        except (ValueError, OSError) as exc:
            self.ctx.log.warning("camera frame %d (%s) not decoded: %s", frame.seq, frame.side, exc)
            self.frames_rejected += 1
            return
        if view.shape[:2] != (frame.height, frame.width):
            self.ctx.log.warning("camera frame %d has the wrong size %s", frame.seq, view.shape)
            self.frames_rejected += 1
            return
        self.hmd_view[frame.side] = view
        self.frames_received += 1

    # -- control --------------------------------------------------------------------------------

    def _servo(self) -> None:
        """Computed-gravity joint PD toward ``q_desired``, within the motors' limits."""
        for arm in ARMS:
            idx = self.mhi.arms[arm]
            q = self.data.qpos[idx.qpos_adr]
            qd = self.data.qvel[idx.dof_adr]
            tau = (
                self.kp * (self.q_desired[arm] - q)
                - self.kd * qd
                + self.data.qfrc_bias[idx.dof_adr]
            )
            self.data.ctrl[idx.actuator_ids] = np.clip(tau, -idx.effort_limit, idx.effort_limit)

    def _operator_step(self, t_s: float, handles: dict[Arm, tuple[Pose, np.ndarray]]) -> Any:
        """What the operator does this tick (tests replace it by a prescribed wrench)."""
        return self.operator.step(t_s, self.dt_s, handles)

    def _control_tick(self, t_s: float) -> None:
        handles = self._handles()
        op = self._operator_step(t_s, handles)
        for arm in ARMS:  # the operator's grip acts at the grip centre, in the physics
            # xfrc_applied acts at the body's centre of mass (the sensors see it, unlike a
            # joint-space force): move the grip wrench there.
            body = self.mhi.arms[arm].handle_body_id
            w = op.wrenches[arm]
            lever = handles[arm][0].position - self.data.xipos[body]
            self.data.xfrc_applied[body, :3] = w[:3]
            self.data.xfrc_applied[body, 3:] = w[3:] + np.cross(lever, w[:3])
        base = self._base_pose()
        for arm in ARMS:
            # Eq. (8) is integrated on world axes, and its offset expressed in the base frame
            # only where eq. (9) composes it (see the module docstring).
            f, tau = handle_wrench(self.mhi, self.data, arm)
            self.x_delta[arm] = self.admittance[arm].step_vector(
                np.concatenate([f, tau, np.zeros(3)])
            )[:6]
            reference = self.guards[arm].reference(t_s)
            if reference is not None:
                self.t_s_world[arm] = reference
            x_delta_base = wrench_in_frame(self.x_delta[arm], base)  # rotates both halves
            x_d = compose(base, desired_handle_pose(x_delta_base, base, self.t_s_world[arm]))
            self.x_d_world[arm] = x_d
            ik = solve_ik(
                self.mhi,
                self.data,
                arm,
                x_d.position,
                x_d.quat if self.config.ik.track_orientation else None,
                q0=self.q_desired[arm],
                settings=self.ik_settings,
            )
            self.q_desired[arm] = ik.q
        self._servo()
        b = self.mhi.base
        # Placed for where the handles are going (x_d), not where they lag behind: the base
        # is the slow part of the device and must not keep the arms at their reach.
        place = optimal_base_pose(
            self.x_d_world["left"].position,
            self.x_d_world["right"].position,
            self.geometry,
            float(self.data.qpos[b.qpos_adr[2]]),
        )
        target = place.as_array()
        if self._last_place is None:
            target_velocity = np.zeros(3)
        else:
            step = target - self._last_place
            step[2] = wrap_angle(float(step[2]))
            target_velocity = step / self.dt_s
        self._last_place = target
        self.data.ctrl[b.actuator_ids] = self.base_ctl.command(
            self.data.qpos[b.qpos_adr],
            self.data.qvel[b.dof_adr],
            target,
            self.dt_s,
            target_velocity,
        )
        self._last_operator = op
        mujoco.mj_step(self.model, self.data)

    # -- the participant ------------------------------------------------------------------------

    def on_set(self, changes: dict[str, object]) -> None:
        self.operator.configure(self.ctx.scenario.master.operator)
        for stepper in self.admittance.values():
            stepper.set_parameters(
                master_admittance_parameters(self.ctx.scenario.master.admittance)
            )
        self._configure_rates()

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        began = time.perf_counter()
        for tick, arrived in self.ticker(t_ns, h_ns, inbox):
            self._receive(tick / NS_PER_S, arrived)
            self._control_tick(tick / NS_PER_S)
            t_end = tick + self.dt_ns
            if t_end // self.out_period_ns > tick // self.out_period_ns:
                self._publish_out(t_end)
        self._telemetry(t_ns + h_ns)
        self.ctx.timing["control_ms_per_tick"] = (
            (time.perf_counter() - began) * 1e3 / (h_ns / self.dt_ns)
        )
        self.ctx.timing["frames_received"] = float(self.frames_received)
        self.ctx.timing["frames_rejected"] = float(self.frames_rejected)

    def _publish_out(self, t_ns: int) -> None:
        op = self._last_operator
        arms = {}
        for arm in ARMS:
            f, tau = handle_wrench(self.mhi, self.data, arm)
            wrench = tuple(float(v) for v in np.concatenate([f, tau]))
            arms[arm] = ArmReference(wrench=wrench, gripper=op.gripper[arm])  # type: ignore[arg-type]
        head = tuple(float(v) for v in quat_canonical(op.head_quat))
        self.last_out = self.ctx.publish(
            keys.MASTER_OUT, MasterOut, t_ns=t_ns, right=arms["right"], left=arms["left"], head=head
        )  # type: ignore[assignment]

    def _telemetry(self, t_ns: int) -> None:
        values: dict[str, float | list[float]] = {}
        for arm in ARMS:
            pose = self._handle_pose(arm)
            values[f"hand_{arm}_position"] = pose.position.tolist()
            values[f"hand_{arm}_orientation"] = pose.quat.tolist()
            values[f"x_delta_{arm}"] = self.x_delta[arm].tolist()
            values[f"manipulability_{arm}"] = translational_manipulability(
                handle_jacobian(self.mhi, self.data, arm)
            )
            values[f"q_{arm}"] = self.data.qpos[self.mhi.arms[arm].qpos_adr].tolist()
            values[f"remote_{arm}_position"] = self.t_s_world[arm].position.tolist()
        values["base_pose"] = self.data.qpos[self.mhi.base.qpos_adr].tolist()
        if self._world_offset is not None:  # robot world → master world (DESIGN.md §2)
            values["world_offset"] = self._world_offset.tolist()
        body = self._last_operator.body
        # The operator's body, under the name the report plots as the body (Fig. 6/7).
        values["body_position"] = [float(body.position[0]), float(body.position[1]), body.yaw_rad]
        self.ctx.telemetry(t_ns, values)
        rejected = rejected_counts(self.guards)
        self.ctx.timing.update({k: float(v) for k, v in rejected.items()})

    def safe_stop(self, reason: str) -> None:
        """Stop the base and hold the arms where they are (motors at the servo's hold)."""
        self.data.ctrl[self.mhi.base.actuator_ids] = 0.0
        for arm in ARMS:
            self.q_desired[arm] = self.data.qpos[self.mhi.arms[arm].qpos_adr].copy()
        self.ctx.log.warning("master stopped: %s", reason)

    def close(self) -> None:
        for stepper in self.admittance.values():
            stepper.close()
