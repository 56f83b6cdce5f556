"""The textbook 1-DOF force–position bilateral teleoperation, as two small site kinds.

It is the paper's coupling (Sec. II, Fig. 2) reduced to one axis, so the link
settings can be tried on something whose behaviour one can predict:

- **master** (:class:`MasterMass1Dof`): a handle of mass m held by the
  simulated operator, a spring–damper toward the intended path,
  f_h = k_op (x_h − x) + d_op (ẋ_h − ẋ). The position-based admittance of
  eq. (8), ẍ_Δ = M⁻¹ (f_h − B ẋ_Δ − K x_Δ), gives the offset x_Δ, and eq. (9)
  (no mobile base, x_B = 0) the desired handle position x_d = x_Δ + x_S, with
  x_S the slave position received over the link. A PD servo
  u = k_p (x_d − x) + k_d (ẋ_Δ − ẋ) drives the handle: m ẍ = u + f_h. The
  operator's force f_h is what is sent.
- **slave** (:class:`SlaveMass1Dof`): the admittance of eq. (4),
  M r̈ + B ṙ = f_M + f_env, with f_M the operator's force received and f_env
  the measured contact force of a wall (one-sided spring–damper) or a
  spring; the position-controlled device follows r exactly, and r is sent back.

Both admittances run in the FMUs of :mod:`fmus` (``MasterAdmittance``,
``SlaveAdmittance``), stepped every 1 ms by :class:`fmus.stepper.FmuStepper`: the
loop ``telewalk fmu export`` writes for other tools is the one that ran here.

Against the wall the slave stops; with K > 0 the operator then feels the wall
through the spring K between the handle and the slave position (x = x_S + f/K).
Both publish ``hand_right_position`` in their telemetry (world frame, the two
worlds coincide at t = 0), from which the report computes the tracking error.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from fmus.models.master_admittance import SPEC as MASTER_ADMITTANCE
from fmus.models.slave_admittance import SPEC as SLAVE_ADMITTANCE
from fmus.stepper import FmuStepper
from sides.admittances import master_admittance_parameters, slave_admittance_parameters
from sides.bus import keys
from sides.bus.messages import IDENTITY, ArmReference, MasterOut, Pose, SlaveOut
from sides.runtime import Inbound, Participant, SiteContext, Ticker
from sides.units import NS_PER_S

if TYPE_CHECKING:
    from sides.scenario import PathPoint


@dataclass(frozen=True)
class Example1DofConfig:
    """Integration settings of the example devices (the physics is in the scenario)."""

    #: Integration step of both devices (DESIGN.md §2: physics and haptic loop at 1 ms).
    dt_ns: int = 1_000_000


CONFIG = Example1DofConfig()
_ZERO_WRENCH = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class PathTarget:
    """Piecewise-linear target x_h(t) through the points of a scenario path, held after the last."""

    def __init__(self, points: Sequence[PathPoint]) -> None:
        self.t = [float(p.t) for p in points]
        self.x = [float(p.x) for p in points]

    def __call__(self, t_s: float) -> tuple[float, float]:
        """Position (m) and velocity (m/s) of the target at ``t_s``."""
        i = bisect_right(self.t, t_s)
        if i == 0:
            return self.x[0], 0.0
        if i == len(self.t):
            return self.x[-1], 0.0
        t0, t1, x0, x1 = self.t[i - 1], self.t[i], self.x[i - 1], self.x[i]
        v = (x1 - x0) / (t1 - t0)
        return x0 + v * (t_s - t0), v


def _publish_due(t_end_ns: int, dt_ns: int, period_ns: int) -> bool:
    """Whether the tick ending at ``t_end_ns`` crosses a publication instant n·period."""
    return t_end_ns // period_ns > (t_end_ns - dt_ns) // period_ns


def _period_ns(rate_hz: float) -> int:
    return round(NS_PER_S / rate_hz)


class MasterMass1Dof(Participant):
    """The 1-DOF master: operator, handle, admittance of eq. (8), eq. (9) with x_B = 0."""

    role: ClassVar[str] = "master"

    def __init__(self, ctx: SiteContext) -> None:
        super().__init__(ctx)
        self.ticker = Ticker(CONFIG.dt_ns)  # messages due after a step's last tick carry over
        self.x = 0.0  # handle position, m
        self.v = 0.0  # handle velocity, m/s
        self.x_delta = 0.0  # admittance offset x_Δ of eq. (8), m
        self.v_delta = 0.0
        # eq. (8) runs in the FMU that `telewalk fmu export` writes
        self.admittance = FmuStepper(
            MASTER_ADMITTANCE,
            step_s=CONFIG.dt_ns / NS_PER_S,
            parameters=master_admittance_parameters(ctx.scenario.master.admittance),
        )
        self.x_slave = 0.0  # last slave position received, x_S of eq. (9)
        self.f_h = 0.0  # the operator's force at the handle, N
        self.motor_on = True
        self._configure()

    def _configure(self) -> None:
        m = self.ctx.scenario.master
        self.device = m.mass_1dof
        self.adm = m.admittance
        self.op = m.operator
        self.target = PathTarget(self.op.path)
        self.publish_period_ns = _period_ns(self.device.publish_hz)

    def on_set(self, changes: dict[str, object]) -> None:
        self._configure()
        self.admittance.set_parameters(master_admittance_parameters(self.adm))

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        dt_ns = CONFIG.dt_ns
        dt = dt_ns / NS_PER_S
        for tick, arrived in self.ticker(t_ns, h_ns, inbox):
            for msg in arrived:
                if isinstance(msg, SlaveOut):
                    self.x_slave = msg.right.position[0]
            x_h, v_h = self.target(tick / NS_PER_S)
            self.f_h = self.op.stiffness_N_per_m * (x_h - self.x) + self.op.damping_Ns_per_m * (
                v_h - self.v
            )
            # eq. (8): the admittance offset, one exact zero-order-hold step of the FMU
            out = self.admittance.step({"f_x": self.f_h})
            self.x_delta, self.v_delta = out["x_delta_x"], out["v_delta_x"]
            # eq. (9) without a base: x_d = x_Δ + x_S; the inner position loop tracks it
            x_d = self.x_delta + self.x_slave
            u = 0.0
            if self.motor_on:
                u = self.device.position_kp_N_per_m * (x_d - self.x) + (
                    self.device.position_kd_Ns_per_m * (self.v_delta - self.v)
                )
            self.v += (u + self.f_h) / self.device.mass_kg * dt
            self.x += self.v * dt
            t_end = tick + dt_ns
            if _publish_due(t_end, dt_ns, self.publish_period_ns):
                self._publish(t_end, x_d)

    def _publish(self, t_ns: int, x_d: float) -> None:
        force = (self.f_h, 0.0, 0.0, 0.0, 0.0, 0.0)
        gripper = self.op.gripper
        self.ctx.publish(
            keys.MASTER_OUT,
            MasterOut,
            t_ns=t_ns,
            right=ArmReference(wrench=force, gripper=gripper.right),
            left=ArmReference(wrench=_ZERO_WRENCH, gripper=gripper.left),
            head=IDENTITY,
        )
        self.ctx.telemetry(
            t_ns,
            {
                "hand_right_position": [self.x, 0.0, 0.0],
                "operator_force_N": self.f_h,
                "x_delta_m": self.x_delta,
                "x_desired_m": x_d,
                "x_slave_received_m": self.x_slave,
            },
        )

    def safe_stop(self, reason: str) -> None:
        self.motor_on = False
        self.ctx.log.info("handle motor off (%s)", reason)


class SlaveMass1Dof(Participant):
    """The 1-DOF slave: admittance of eq. (4) driven by the operator's force, a wall or spring."""

    role: ClassVar[str] = "slave"

    def __init__(self, ctx: SiteContext) -> None:
        super().__init__(ctx)
        self.ticker = Ticker(CONFIG.dt_ns)  # messages due after a step's last tick carry over
        self.r = 0.0  # admittance reference = device position, m
        self.v = 0.0
        self.f_master = 0.0  # the operator's force received, N
        self.f_env = 0.0  # measured contact force, N
        self.last_master: tuple[int, int] = (-1, -1)
        self.holding = False
        self._configure()
        # eq. (4) runs in the FMU that `telewalk fmu export` writes
        self.admittance = FmuStepper(
            SLAVE_ADMITTANCE, step_s=CONFIG.dt_ns / NS_PER_S, parameters=self._parameters()
        )

    def _configure(self) -> None:
        self.p = self.ctx.scenario.slave.mass_1dof
        self.publish_period_ns = _period_ns(self.p.publish_hz)

    def _parameters(self) -> dict[str, float]:
        return slave_admittance_parameters(self.p.mass_kg, self.p.damping_Ns_per_m)

    def on_set(self, changes: dict[str, object]) -> None:
        self._configure()
        self.admittance.set_parameters(self._parameters())

    def environment_force(self, r: float, v: float) -> float:
        """Contact force on the device at position r (m) and velocity v (m/s), N."""
        env = self.p.environment
        penetration = r - env.position_m
        if env.kind == "wall" and penetration <= 0.0:
            return 0.0
        return -env.stiffness_N_per_m * penetration - env.damping_Ns_per_m * v

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        dt_ns = CONFIG.dt_ns
        for tick, arrived in self.ticker(t_ns, h_ns, inbox):
            for msg in arrived:
                if isinstance(msg, MasterOut):
                    self.f_master = msg.right.wrench[0]
                    self.last_master = (msg.seq, msg.t_ns)
            self.f_env = self.environment_force(self.r, self.v)
            if not self.holding:
                # eq. (4): M r̈ + B ṙ = f, f = received (f_ref) + measured (f_meas) force
                out = self.admittance.step({"f_ref_x": self.f_master, "f_meas_x": self.f_env})
                self.r, self.v = out["r_x"], out["rdot_x"]
            t_end = tick + dt_ns
            if _publish_due(t_end, dt_ns, self.publish_period_ns):
                self._publish(t_end)

    def _publish(self, t_ns: int) -> None:
        origin = Pose(position=(0.0, 0.0, 0.0))
        self.ctx.publish(
            keys.SLAVE_OUT,
            SlaveOut,
            t_ns=t_ns,
            right=Pose(position=(self.r, 0.0, 0.0)),
            left=origin,
            body=origin,
            master_seq=self.last_master[0],
            master_t_ns=self.last_master[1],
        )
        self.ctx.telemetry(
            t_ns,
            {
                "hand_right_position": [self.r, 0.0, 0.0],
                "master_force_received_N": self.f_master,
                "environment_force_N": self.f_env,
            },
        )

    def safe_stop(self, reason: str) -> None:
        self.holding = True
        self.v = 0.0
        self.ctx.log.info("holding position (%s)", reason)
