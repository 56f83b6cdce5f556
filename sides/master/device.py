"""The mobile haptic interface (MHI) as a MuJoCo model: its arms, base and geometry.

The device is ``model/mhi.xml``: two 7-DOF haptic arms after the ViSHaRD7 on an
omnidirectional base (paper Sec. IV, "Local control on master side"; Fig. 4). Each
arm is, joint by joint (``model/README.md`` has the numbers and their sources):

    j1, j2   hinges about z (shoulder, elbow): a horizontal SCARA pair, l1 and l2;
    j3       a vertical slide (the stage at the forearm end);
    j4..j7   a redundant spherical wrist whose four axes meet at the handle's grip centre.

So the handle's position depends on (q1, q2, q3) alone, and in the arm's horizontal
plane (shoulder frame: x = the arm's zero direction, z up), with θ2 = q2 + α2,

    ρ² = l1² + l2² + 2·l1·l2·cos θ2,        φ = q1 + α1 + atan2(l2 sin θ2, l1 + l2 cos θ2),
    z  = z0 + q3,

ρ the handle's distance from the j1 axis, φ its azimuth, and α1, α2 the angular
offsets of the links at q = 0 (0 in this model). The numbers l1, l2, α1, α2, z0 are
read from the model (:class:`ArmGeometry`), never typed in here.

:class:`MhiModel` loads the model once and holds, per arm and for the base, the
indices of its joints, actuators, sites and sensors in MuJoCo's arrays; what is
computed from them lives in :mod:`sides.master.kinematics` (poses, Jacobians,
manipulability, the handle wrench), :mod:`sides.master.ik` (the inverse kinematics)
and :mod:`sides.master.workspace` (the reach and r_opt).

Conventions: SI units; world and base frames right-handed with z up (DESIGN.md §2).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray
from sides.mjnames import object_id

__all__ = [
    "ARMS",
    "BASE_JOINTS",
    "HOME_KEYFRAME",
    "JOINTS_PER_ARM",
    "MHI_XML",
    "Arm",
    "ArmGeometry",
    "ArmIndices",
    "BaseIndices",
    "MhiModel",
    "default_mhi",
]

Arm = Literal["right", "left"]

MHI_XML: Final[Path] = Path(__file__).resolve().parent / "model" / "mhi.xml"
"""The MJCF of the device, shipped in the tree."""

ARMS: Final[tuple[Arm, Arm]] = ("right", "left")
JOINTS_PER_ARM: Final[int] = 7
BASE_JOINTS: Final[tuple[str, str, str]] = ("base_x", "base_y", "base_yaw")
HOME_KEYFRAME: Final[str] = "home"
"""Keyframe with both handles on their r_opt circle: the comfortable posture of the IK."""

# Indices, within an arm's seven joints, of the joints that place the handle.
_SHOULDER: Final[int] = 0  # j1, hinge about z
_ELBOW: Final[int] = 1  # j2, hinge about z
_STAGE: Final[int] = 2  # j3, vertical slide

_SPATIAL_DIM: Final[int] = 3


@dataclass(frozen=True, eq=False)
class ArmIndices:
    """Where one arm lives in the MuJoCo model (all ids from the names in ``mhi.xml``).

    Attributes:
        arm: ``"right"`` or ``"left"``.
        joint_ids: ids of ``<arm>_j1..<arm>_j7``.
        qpos_adr: their addresses in ``qpos``; ``dof_adr``: in ``qvel``/``qfrc_*``.
        actuator_ids: ids of the motors with the joints' names (``ctrl`` indices).
        handle_site_id: ``handle_<arm>``, the grip centre (the end effector).
        ft_site_id: ``ft_<arm>``, the handle mount where the F/T sensor sits.
        shoulder_site_id: ``shoulder_<arm>``, on the j1 axis at shoulder height.
        handle_body_id: the body the operator holds (the sensor's child body).
        force_adr, torque_adr: the sensors' first addresses in ``sensordata``.
        q_lower, q_upper: joint limits (rad, the slide in m).
        q_home: the comfortable posture (keyframe ``home``).
        effort_limit: the actuators' force limits (N·m, the slide in N).
    """

    arm: Arm
    joint_ids: npt.NDArray[np.int64]
    qpos_adr: npt.NDArray[np.int64]
    dof_adr: npt.NDArray[np.int64]
    actuator_ids: npt.NDArray[np.int64]
    handle_site_id: int
    ft_site_id: int
    shoulder_site_id: int
    handle_body_id: int
    force_adr: int
    torque_adr: int
    q_lower: FloatArray
    q_upper: FloatArray
    q_home: FloatArray
    effort_limit: FloatArray


@dataclass(frozen=True, eq=False)
class BaseIndices:
    """The mobile base in the MuJoCo model: joints ``base_x, base_y, base_yaw``.

    Attributes:
        body_id: the body ``base``; ``center_site_id``: the site ``base_center``.
        joint_ids, qpos_adr, dof_adr, actuator_ids: as in :class:`ArmIndices`
            (the actuators are velocity servos: ``ctrl`` is a velocity, m/s and rad/s).
        speed_limit: the actuators' control range upper ends (m/s, m/s, rad/s).
    """

    body_id: int
    center_site_id: int
    joint_ids: npt.NDArray[np.int64]
    qpos_adr: npt.NDArray[np.int64]
    dof_adr: npt.NDArray[np.int64]
    actuator_ids: npt.NDArray[np.int64]
    speed_limit: FloatArray


@dataclass(frozen=True)
class ArmGeometry:
    """The planar SCARA geometry of one arm, read from the model at q = 0.

    In the shoulder frame (``shoulder_<arm>`` site: x = the arm's zero direction, z up)
    the handle is at ``l1·e(q1 + α1) + l2·e(q1 + α1 + q2 + α2)`` horizontally, with
    ``e(a) = (cos a, sin a)``, and at ``z0 + q3`` vertically.

    Attributes:
        l1_m: horizontal distance j1 axis → j2 axis.
        l2_m: horizontal distance j2 axis → handle grip centre.
        alpha1_rad, alpha2_rad: the links' angular offsets at q = 0.
        z0_m: handle height above the shoulder site at q3 = 0.
        q1_range_rad, q2_range_rad, q3_range_m: the limits of j1, j2, j3.
        r_min_m, r_max_m: the reach: the handle's distance from the j1 axis over the
            j2 range (r_max is the stretched, singular posture).
        z_min_m, z_max_m: the handle's height range relative to the shoulder site.
        shoulder_pos_base_m: the shoulder site in the base frame.
        shoulder_yaw_base_rad: the yaw of the shoulder frame in the base frame.
    """

    l1_m: float
    l2_m: float
    alpha1_rad: float
    alpha2_rad: float
    z0_m: float
    q1_range_rad: tuple[float, float]
    q2_range_rad: tuple[float, float]
    q3_range_m: tuple[float, float]
    r_min_m: float
    r_max_m: float
    z_min_m: float
    z_max_m: float
    shoulder_pos_base_m: tuple[float, float, float]
    shoulder_yaw_base_rad: float

    def radius_at_elbow(self, q2_rad: float) -> float:
        """ρ(q2) = √(l1² + l2² + 2 l1 l2 cos(q2 + α2)), the handle's distance from j1."""
        return _planar_radius(self.l1_m, self.l2_m, q2_rad + self.alpha2_rad)


def _planar_radius(l1_m: float, l2_m: float, theta2_rad: float) -> float:
    """|l1·e(0) + l2·e(θ2)| = √(l1² + l2² + 2 l1 l2 cos θ2) (law of cosines)."""
    sq = l1_m**2 + l2_m**2 + 2.0 * l1_m * l2_m * math.cos(theta2_rad)
    return math.sqrt(max(sq, 0.0))


class MhiModel:
    """The MHI's MuJoCo model, loaded once, with the indices of both arms and the base.

    Attributes:
        xml_path: the MJCF it was loaded from (default :data:`MHI_XML`).
        model: the ``mujoco.MjModel``.
        arms: per arm, its :class:`ArmIndices`.
        base: the :class:`BaseIndices`.
        geometry: per arm, its :class:`ArmGeometry` (reach, link lengths).
        shoulder_spacing_m: d_P of Fig. 4, the distance between the two first joints.
        shoulder_offset_m: n_P of Fig. 4, the distance of the platform centre
            (``base_center``) behind the line through the first joints (positive when
            the shoulders are in front of it, along the base's +x).
        scratch: an ``MjData`` that :func:`sides.master.ik.solve_ik` computes its
            iterates in (and the geometry is read in, at qpos0).

    Not thread safe: :func:`~sides.master.ik.solve_ik` uses ``scratch``.
    """

    def __init__(self, xml_path: Path | str = MHI_XML) -> None:
        self.xml_path = Path(xml_path)
        self.model = mujoco.MjModel.from_xml_path(str(self.xml_path))
        self.scratch = mujoco.MjData(self.model)
        self.arms: dict[Arm, ArmIndices] = {arm: self._arm_indices(arm) for arm in ARMS}
        self.base = self._base_indices()
        self.geometry: dict[Arm, ArmGeometry] = {arm: self._arm_geometry(arm) for arm in ARMS}
        right = np.array(self.geometry["right"].shoulder_pos_base_m)
        left = np.array(self.geometry["left"].shoulder_pos_base_m)
        self.shoulder_spacing_m = float(np.hypot(*(left - right)[:2]))
        self.shoulder_offset_m = float((right[0] + left[0]) / 2.0)

    def make_data(self, keyframe: str | None = HOME_KEYFRAME) -> mujoco.MjData:
        """A fresh ``MjData`` at ``keyframe`` (``None``: qpos0), with ``mj_forward`` done."""
        data = mujoco.MjData(self.model)
        if keyframe is not None:
            mujoco.mj_resetDataKeyframe(self.model, data, self.model.keyframe(keyframe).id)
        mujoco.mj_forward(self.model, data)
        return data

    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        return object_id(self.model, kind, name, self.xml_path.name)

    def _arm_indices(self, arm: Arm) -> ArmIndices:
        m = self.model
        names = [f"{arm}_j{i + 1}" for i in range(JOINTS_PER_ARM)]
        joints = np.array([self._id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in names])
        actuators = np.array([self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names])
        home = m.keyframe(HOME_KEYFRAME).qpos[m.jnt_qposadr[joints]]
        ft_site = self._id(mujoco.mjtObj.mjOBJ_SITE, f"ft_{arm}")
        return ArmIndices(
            arm=arm,
            joint_ids=joints,
            qpos_adr=m.jnt_qposadr[joints].copy(),
            dof_adr=m.jnt_dofadr[joints].copy(),
            actuator_ids=actuators,
            handle_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"handle_{arm}"),
            ft_site_id=ft_site,
            shoulder_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"shoulder_{arm}"),
            handle_body_id=int(m.site_bodyid[ft_site]),
            force_adr=int(
                m.sensor_adr[self._id(mujoco.mjtObj.mjOBJ_SENSOR, f"handle_{arm}_force")]
            ),
            torque_adr=int(
                m.sensor_adr[self._id(mujoco.mjtObj.mjOBJ_SENSOR, f"handle_{arm}_torque")]
            ),
            q_lower=m.jnt_range[joints, 0].copy(),
            q_upper=m.jnt_range[joints, 1].copy(),
            q_home=np.array(home, dtype=float),
            effort_limit=m.actuator_forcerange[actuators, 1].copy(),
        )

    def _base_indices(self) -> BaseIndices:
        m = self.model
        joints = np.array([self._id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in BASE_JOINTS])
        actuators = np.array([self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in BASE_JOINTS])
        return BaseIndices(
            body_id=self._id(mujoco.mjtObj.mjOBJ_BODY, "base"),
            center_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, "base_center"),
            joint_ids=joints,
            qpos_adr=m.jnt_qposadr[joints].copy(),
            dof_adr=m.jnt_dofadr[joints].copy(),
            actuator_ids=actuators,
            speed_limit=m.actuator_ctrlrange[actuators, 1].copy(),
        )

    def _arm_geometry(self, arm: Arm) -> ArmGeometry:
        """Read l1, l2, α1, α2, z0 and the reach from the model at qpos0 (base at the origin).

        With the base joints at zero the world frame is the base frame, so the shoulder
        site's pose is its pose in the base frame. The link vectors are the horizontal
        parts of (j2 anchor − j1 anchor) and (grip centre − j2 anchor), in the shoulder
        frame; α1 is the first one's azimuth and α2 the second's relative to it.
        """
        m, d, idx = self.model, self.scratch, self.arms[arm]
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        r_sh = d.site_xmat[idx.shoulder_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
        p_sh = d.site_xpos[idx.shoulder_site_id].copy()
        j1, j2 = idx.joint_ids[_SHOULDER], idx.joint_ids[_ELBOW]
        a1 = r_sh.T @ (d.xanchor[j2] - d.xanchor[j1])
        a2 = r_sh.T @ (d.site_xpos[idx.handle_site_id] - d.xanchor[j2])
        grip = r_sh.T @ (d.site_xpos[idx.handle_site_id] - p_sh)
        alpha1 = math.atan2(a1[1], a1[0])
        alpha2 = math.atan2(a2[1], a2[0]) - alpha1
        q1 = (float(idx.q_lower[_SHOULDER]), float(idx.q_upper[_SHOULDER]))
        q2 = (float(idx.q_lower[_ELBOW]), float(idx.q_upper[_ELBOW]))
        q3 = (float(idx.q_lower[_STAGE]), float(idx.q_upper[_STAGE]))
        l1, l2 = float(np.hypot(a1[0], a1[1])), float(np.hypot(a2[0], a2[1]))
        # ρ(q2) is largest where cos(q2 + α2) is (θ2 = 0 if it is in range, else the
        # nearer end) and smallest at the end with the larger |θ2| (|θ2| ≤ π assumed).
        candidates = [q2[0], q2[1]]
        if q2[0] <= -alpha2 <= q2[1]:
            candidates.append(-alpha2)
        radii = [_planar_radius(l1, l2, q + alpha2) for q in candidates]
        return ArmGeometry(
            l1_m=l1,
            l2_m=l2,
            alpha1_rad=alpha1,
            alpha2_rad=alpha2,
            z0_m=float(grip[2]),
            q1_range_rad=q1,
            q2_range_rad=q2,
            q3_range_m=q3,
            r_min_m=min(radii),
            r_max_m=max(radii),
            z_min_m=float(grip[2]) + q3[0],
            z_max_m=float(grip[2]) + q3[1],
            shoulder_pos_base_m=(float(p_sh[0]), float(p_sh[1]), float(p_sh[2])),
            shoulder_yaw_base_rad=math.atan2(r_sh[1, 0], r_sh[0, 0]),
        )


@functools.cache
def default_mhi() -> MhiModel:
    """The device of :data:`MHI_XML`, loaded once per process and shared."""
    return MhiModel()
