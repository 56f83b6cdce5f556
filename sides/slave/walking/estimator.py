"""The robot's CoM from its own sensors: joint encoders, the waist IMU and the loaded foot.

What the online generator starts its QP from (:mod:`.mpc`) must be what the robot can know,
not the simulator's ground truth. A real HRP-2 knows its joint angles (encoders), the waist's
attitude (the IMU's orientation estimate) and which foot carries it (the ankle force
sensors); the waist's position follows by leg odometry — the foot that carries the most
weight stands where the controller has planted it (its sole in the controller's model, on
the footprint the pattern generator gave):

1. the configuration q̂ = (p̂, R̂_IMU, q_encoders), with p̂ = 0 at first;
2. forward kinematics gives the supporting sole s(q̂) and the CoM c(q̂);
3. the shift that puts that sole on its planted position s*: ĉ = c(q̂) + s* − s(q̂)
   (a translation moves the CoM by as much);
4. the velocity by differences of ĉ, through a first-order filter of ``velocity_filter_s``
   (the differences of a 5 ms period amplify the servos' vibration).

Exact when the stance sole is flat on its footprint and the IMU's attitude is right; a sole
that slips or tilts shows as CoM error, as it would on the robot.

The same anchoring maps every other measurement into the controller's world
(:func:`sensed_to_controller`). The controller integrates its own model (a position-controlled
robot's): its soles are on the footprints, while the robot's feet slip a few millimetres per
step (measured: 3 cm behind the plan after ten 0.2 m steps). The ankle sensors give the ZMP,
and the kinematics the points where the hands' wrenches act, *relative to the loaded sole*;
placed on that sole where the controller has it, they are where the pattern generator's
references are expressed. Compared in the simulator's world instead, the drift reads as a
ZMP error that the stabilizer integrates into a CoM offset (the margins with and without the
mapping: docs/walking-experiments.md#the-com-estimators-anchoring).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import Pose
from sides.slave.robot import FEET, HumanoidModel
from sides.slave.sensors import Wrench, foot_ground_wrench
from sides.slave.walking.footsteps import Side

FREE_POSITION = slice(0, 3)
FREE_QUAT = slice(3, 7)
QUAT_DIM = 4
Z = 2


def loaded_foot(
    robot: HumanoidModel, sensed: mujoco.MjData, wrenches: dict[Side, Wrench] | None = None
) -> Side:
    """The foot whose ankle sensor carries the larger vertical force (``wrenches``: the
    ankles' :func:`~sides.slave.sensors.ankle_wrenches`, if read already)."""
    if wrenches is None:
        wrenches = {foot: foot_ground_wrench(robot, sensed, foot) for foot in FEET}
    loads = {foot: float(wrenches[foot][0][Z]) for foot in FEET}
    return max(loads, key=loads.__getitem__)


def _planar(data: mujoco.MjData, site_id: int) -> tuple[float, float, float]:
    """The site's pose on the floor: its (x, y) m and the heading ψ rad of its x axis."""
    rotation = data.site_xmat[site_id]  # row-major 3×3: R₀₀ = [0], R₁₀ = [3]
    x, y = data.site_xpos[site_id][:2].tolist()
    return x, y, math.atan2(float(rotation[3]), float(rotation[0]))


def sensed_to_controller(
    robot: HumanoidModel, sensed: mujoco.MjData, controller: mujoco.MjData, foot: Side
) -> Pose:
    """The planar rigid map A from the sensed world to the controller's (module docstring):
    A = X_c · X_s⁻¹, X_c and X_s the ``foot``'s sole on the floor (x, y, heading) in the
    ``controller``'s model and in ``sensed``; A · x puts a point x, measured relative to the
    sole, relative to the sole where the controller has it.

    In closed form, with X = (p, ψ) (p = (x, y, 0)): A turns by Δψ = ψ_c − ψ_s about z and
    translates by t = p_c − R(Δψ) p_s, so that A p_s = p_c (one pose instead of two, an
    inverse and a product: the same map to round-off, tested)."""
    site = robot.feet[foot].sole_site_id
    xc, yc, yaw_c = _planar(controller, site)
    xs, ys, yaw_s = _planar(sensed, site)
    turn = yaw_c - yaw_s
    c, s = math.cos(turn), math.sin(turn)
    return Pose.from_planar(xc - (c * xs - s * ys), yc - (s * xs + c * ys), turn)


class ComEstimatorConfig(BaseModel):
    """The CoM estimator's one parameter."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    velocity_filter_s: float = Field(
        0.02,
        gt=0,
        description="Time constant of the CoM velocity's first-order filter, s (the 5 ms "
        "differences of the estimate carry the servos' vibration).",
    )


class ComEstimator:
    """ĉ and its velocity from the encoders, the IMU and the loaded foot (module)."""

    def __init__(
        self, robot: HumanoidModel, dt_s: float, config: ComEstimatorConfig | None = None
    ) -> None:
        """For ``robot``, updated every ``dt_s`` (the control period)."""
        if not dt_s > 0.0:
            raise ValueError(f"ComEstimator: dt_s must be > 0, got {dt_s!r}")
        self.robot = robot
        self.dt_s = float(dt_s)
        self.config = config or ComEstimatorConfig()
        self._data = mujoco.MjData(robot.model)
        self._previous: np.ndarray | None = None
        self.com_m = np.zeros(3)
        self.velocity_m_s = np.zeros(3)
        self.stance: Side = "right"

    def update(
        self,
        sensed: mujoco.MjData,
        planted_soles_m: dict[Side, ArrayLike],
        stance: Side | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One period: ``sensed`` is read only for its sensors and joint encoders (the IMU's
        ``waist_quat``, the ankle F/T, ``qpos`` of the joints); ``planted_soles_m`` the soles'
        positions (3,) the controller has them at; ``stance`` the loaded foot if the caller
        has it already (:func:`loaded_foot`). Returns (ĉ (3,), ĉ̇ (3,)), world, m, m/s."""
        m, d, robot = self.robot.model, self._data, self.robot
        d.qpos[:] = sensed.qpos  # the joints' encoders (the free joint is overwritten below)
        adr = robot.imu.quat_adr
        d.qpos[FREE_QUAT] = sensed.sensordata[adr : adr + QUAT_DIM]
        d.qpos[FREE_POSITION] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self.stance = loaded_foot(robot, sensed) if stance is None else stance
        sole = d.site_xpos[robot.feet[self.stance].sole_site_id]
        shift = np.asarray(planted_soles_m[self.stance], dtype=np.float64) - sole
        com = d.subtree_com[robot.waist_body_id] + shift
        if self._previous is not None:
            raw = (com - self._previous) / self.dt_s
            alpha = self.dt_s / (self.config.velocity_filter_s + self.dt_s)
            self.velocity_m_s = self.velocity_m_s + alpha * (raw - self.velocity_m_s)
        self._previous = com.copy()
        self.com_m = com
        return com.copy(), self.velocity_m_s.copy()
