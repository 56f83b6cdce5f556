"""The HRP-2-class humanoid of the slave site: the model and its indices, and the CoM.

The robot is ``model/hrp2.xml`` (``model/README.md`` has every number and its source): 30
position-controlled joints on a free-floating waist, with six-axis force/torque sensors at
both wrists and both ankles, an IMU on the waist and two head cameras (paper Sec. III). What
the sensors measure is :mod:`sides.slave.sensors`'s; the soles and the support polygon are
:mod:`sides.slave.soles`'s.

Conventions: SI units; the world frame is right-handed with z up and the floor is the plane
z = 0 (DESIGN.md §2); quaternions (w, x, y, z) as in MuJoCo.

Every function that reads ``data`` expects its kinematics and sensors to be current (after
``mj_forward`` or ``mj_step``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray
from sides.mjnames import object_id

__all__ = [
    "ACTUATED_DOF",
    "CAMERAS",
    "FEET",
    "HALF_SITTING",
    "HANDS",
    "HOLD_HANDS",
    "HRP2_XML",
    "LIMB_JOINTS",
    "FootIndices",
    "HandIndices",
    "HumanoidModel",
    "ImuIndices",
    "LimbIndices",
    "Side",
    "com",
]

IntArray = npt.NDArray[np.int64]
Side = Literal["right", "left"]

HRP2_XML: Final[Path] = Path(__file__).resolve().parent / "model" / "hrp2.xml"
"""The MJCF of the humanoid, shipped in the tree."""

HALF_SITTING: Final[str] = "half_sitting"
"""The keyframe of HRP-2's half-sitting pose (knees bent, soles flat on the floor)."""

HOLD_HANDS: Final[str] = "hold_hands"
"""The keyframe of half-sitting with the arms holding a person's hands: the grasp points at
shoulder width, 0.68 m high, where the arm's reach fore and aft at a held hand height is the
widest (about ±0.30 m; ``model/hrp2.xml`` has the derivation)."""

FEET: Final[tuple[Side, Side]] = ("right", "left")
HANDS: Final[tuple[Side, Side]] = ("right", "left")
_PREFIX: Final[dict[Side, str]] = {"right": "R", "left": "L"}
_SITE_PREFIX: Final[dict[Side, str]] = {"right": "r", "left": "l"}

LIMB_JOINTS: Final[dict[str, tuple[str, ...]]] = {
    "RLEG": tuple(f"RLEG_JOINT{i}" for i in range(6)),
    "LLEG": tuple(f"LLEG_JOINT{i}" for i in range(6)),
    "CHEST": ("CHEST_JOINT0", "CHEST_JOINT1"),
    "HEAD": ("HEAD_JOINT0", "HEAD_JOINT1"),
    "RARM": tuple(f"RARM_JOINT{i}" for i in range(6)),
    "LARM": tuple(f"LARM_JOINT{i}" for i in range(6)),
    "RHAND": ("RHAND_JOINT0",),
    "LHAND": ("LHAND_JOINT0",),
}
"""HRP-2's joint names per limb, in HRP-2's order (legs: hip yaw, roll, pitch, knee, ankle
pitch, roll; arms: shoulder pitch, roll, yaw, elbow, wrist yaw, pitch; hands: the gripper).
Each actuator has its joint's name."""

ACTUATED_DOF: Final[int] = sum(len(names) for names in LIMB_JOINTS.values())
"""30: legs 2×6, chest 2, head 2, arms 2×6, grippers 2×1."""

CAMERAS: Final[tuple[str, str]] = ("cam_left", "cam_right")
FLOOR_GEOM: Final[str] = "floor"
WAIST_BODY: Final[str] = "WAIST"

_SPATIAL_DIM: Final[int] = 3
_PLANE_DIM: Final[int] = 2
_Z: Final[int] = 2


@dataclass(frozen=True, eq=False)
class LimbIndices:
    """One limb's joints in the MuJoCo model (ids from the names of :data:`LIMB_JOINTS`).

    Attributes:
        name: ``"RLEG"``, ``"LLEG"``, ``"CHEST"``, ``"HEAD"``, ``"RARM"``, ``"LARM"``,
            ``"RHAND"`` or ``"LHAND"``.
        joint_names: the joints, in HRP-2's order.
        joint_ids, qpos_adr, dof_adr: ids and addresses in ``qpos`` and ``qvel``.
        actuator_ids: the position servos with the joints' names (``ctrl`` indices: the
            target angle in rad).
        q_lower, q_upper: the joint limits (rad) = the servos' control ranges.
        effort_limit: the servos' force limits (N·m).
        q_half_sitting: the joints in keyframe ``half_sitting``.
    """

    name: str
    joint_names: tuple[str, ...]
    joint_ids: IntArray
    qpos_adr: IntArray
    dof_adr: IntArray
    actuator_ids: IntArray
    q_lower: FloatArray
    q_upper: FloatArray
    effort_limit: FloatArray
    q_half_sitting: FloatArray


@dataclass(frozen=True, eq=False)
class FootIndices:
    """One foot: the ankle-roll link (``<R|L>LEG_LINK5``), its sole and its ankle F/T sensor.

    Attributes:
        side: ``"right"`` or ``"left"``.
        body_id: the foot body; the F/T sensor measures what it receives from the shank.
        sole_geom_id: the sole box (``rsole``/``lsole``), the only foot geom with contact.
        sole_site_id: ``rsole``/``lsole``, the centre of the sole's bottom face; its z axis
            is the sole's normal.
        ft_site_id: ``rankle_ft``/``lankle_ft``, the sensor between the ankle and the sole.
        force_adr, torque_adr: the sensors' first addresses in ``sensordata``.
        sole_half_size_m: the sole box's half sizes (x, y, z) in the foot frame.
    """

    side: Side
    body_id: int
    sole_geom_id: int
    sole_site_id: int
    ft_site_id: int
    force_adr: int
    torque_adr: int
    sole_half_size_m: FloatArray


@dataclass(frozen=True, eq=False)
class HandIndices:
    """One hand: the wrist-pitch link (``<R|L>ARM_LINK5``, the palm) and its wrist F/T sensor.

    Attributes:
        side: ``"right"`` or ``"left"``.
        body_id: the palm body; its subtree (palm + gripper finger) is what the wrist sensor
            carries.
        grasp_site_id: ``rhand``/``lhand``, the grasp point between palm and finger.
        ft_site_id: ``rwrist_ft``/``lwrist_ft``, the sensor between forearm and hand.
        force_adr, torque_adr: the sensors' first addresses in ``sensordata``.
        gripper: the gripper's :class:`LimbIndices` (``RHAND``/``LHAND``).
    """

    side: Side
    body_id: int
    grasp_site_id: int
    ft_site_id: int
    force_adr: int
    torque_adr: int
    gripper: LimbIndices


@dataclass(frozen=True, eq=False)
class ImuIndices:
    """The waist IMU: site ``waist`` with ``waist_accel``, ``waist_gyro``, ``waist_quat``.

    Attributes:
        site_id: the site ``waist`` (the waist body's origin and frame).
        accel_adr: accelerometer (m/s², site frame, gravity included: +9.81 up at rest).
        gyro_adr: angular velocity (rad/s, site frame).
        quat_adr: the site's orientation in the world, (w, x, y, z).
    """

    site_id: int
    accel_adr: int
    gyro_adr: int
    quat_adr: int


class HumanoidModel:
    """The humanoid's MuJoCo model, loaded once, with the indices of every limb and sensor.

    Attributes:
        xml_path: the MJCF it was loaded from (default :data:`HRP2_XML`).
        model: the ``mujoco.MjModel``.
        limbs: per limb name (:data:`LIMB_JOINTS`), its :class:`LimbIndices`.
        feet, hands: per side, :class:`FootIndices` and :class:`HandIndices`.
        imu: the waist :class:`ImuIndices`.
        waist_body_id: the free-floating root body ``WAIST``.
        waist_site_id, head_site_id: the sites ``waist`` and ``head``.
        floor_geom_id: the plane ``floor``.
        camera_ids: ``cam_left`` and ``cam_right``.
        keyframe_id: the keyframe ``half_sitting``.
        qpos_half_sitting, ctrl_half_sitting: its ``qpos`` (37) and servo targets (30).
        actuator_ids: all 30 servos in limb order; ``actuated_dof_adr``: their joints'
            ``qvel`` addresses, in the same order; ``reference_slices``: per limb name, its
            servos' slice of that order (of a vector of servo references).
        total_mass_kg: the robot's mass (the subtree of ``WAIST``).
    """

    def __init__(self, xml_path: Path | str = HRP2_XML) -> None:
        self.xml_path = Path(xml_path)
        self.model = mujoco.MjModel.from_xml_path(str(self.xml_path))
        m = self.model
        self.keyframe_id = self._id(mujoco.mjtObj.mjOBJ_KEY, HALF_SITTING)
        self.qpos_half_sitting = m.key_qpos[self.keyframe_id].copy()
        self.ctrl_half_sitting = m.key_ctrl[self.keyframe_id].copy()
        self.limbs: dict[str, LimbIndices] = {
            name: self._limb(name, joints) for name, joints in LIMB_JOINTS.items()
        }
        self.feet: dict[Side, FootIndices] = {side: self._foot(side) for side in FEET}
        self.hands: dict[Side, HandIndices] = {side: self._hand(side) for side in HANDS}
        self.imu = ImuIndices(
            site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, "waist"),
            accel_adr=self._sensor_adr("waist_accel"),
            gyro_adr=self._sensor_adr("waist_gyro"),
            quat_adr=self._sensor_adr("waist_quat"),
        )
        self.waist_body_id = self._id(mujoco.mjtObj.mjOBJ_BODY, WAIST_BODY)
        self.waist_site_id = self.imu.site_id
        self.head_site_id = self._id(mujoco.mjtObj.mjOBJ_SITE, "head")
        self.floor_geom_id = self._id(mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM)
        self.camera_ids: dict[str, int] = {
            name: self._id(mujoco.mjtObj.mjOBJ_CAMERA, name) for name in CAMERAS
        }
        self.actuator_ids = np.concatenate([limb.actuator_ids for limb in self.limbs.values()])
        self.actuated_dof_adr = np.concatenate([limb.dof_adr for limb in self.limbs.values()])
        self.reference_slices: dict[str, slice] = {}
        start = 0
        for name, limb in self.limbs.items():
            self.reference_slices[name] = slice(start, start + len(limb.actuator_ids))
            start += len(limb.actuator_ids)
        self.total_mass_kg = float(m.body_subtreemass[self.waist_body_id])

    def make_data(self, keyframe: str | None = HALF_SITTING) -> mujoco.MjData:
        """A fresh ``MjData`` at ``keyframe`` (qpos and servo targets; ``None``: qpos0).

        ``mj_forward`` is done, so kinematics and sensors are current.
        """
        data = mujoco.MjData(self.model)
        if keyframe is not None:
            mujoco.mj_resetDataKeyframe(
                self.model, data, self._id(mujoco.mjtObj.mjOBJ_KEY, keyframe)
            )
        mujoco.mj_forward(self.model, data)
        return data

    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        return object_id(self.model, kind, name, self.xml_path.name)

    def _sensor_adr(self, name: str) -> int:
        return int(self.model.sensor_adr[self._id(mujoco.mjtObj.mjOBJ_SENSOR, name)])

    def _limb(self, name: str, joint_names: tuple[str, ...]) -> LimbIndices:
        m = self.model
        joints = np.array([self._id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in joint_names])
        actuators = np.array([self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in joint_names])
        qpos_adr = m.jnt_qposadr[joints].copy()
        return LimbIndices(
            name=name,
            joint_names=joint_names,
            joint_ids=joints,
            qpos_adr=qpos_adr,
            dof_adr=m.jnt_dofadr[joints].copy(),
            actuator_ids=actuators,
            q_lower=m.jnt_range[joints, 0].copy(),
            q_upper=m.jnt_range[joints, 1].copy(),
            effort_limit=m.actuator_forcerange[actuators, 1].copy(),
            q_half_sitting=self.qpos_half_sitting[qpos_adr].copy(),
        )

    def _foot(self, side: Side) -> FootIndices:
        p = _SITE_PREFIX[side]
        sole_geom = self._id(mujoco.mjtObj.mjOBJ_GEOM, f"{p}sole")
        return FootIndices(
            side=side,
            body_id=self._id(mujoco.mjtObj.mjOBJ_BODY, f"{_PREFIX[side]}LEG_LINK5"),
            sole_geom_id=sole_geom,
            sole_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"{p}sole"),
            ft_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"{p}ankle_ft"),
            force_adr=self._sensor_adr(f"{p}ankle_force"),
            torque_adr=self._sensor_adr(f"{p}ankle_torque"),
            sole_half_size_m=self.model.geom_size[sole_geom].copy(),
        )

    def _hand(self, side: Side) -> HandIndices:
        p = _SITE_PREFIX[side]
        return HandIndices(
            side=side,
            body_id=self._id(mujoco.mjtObj.mjOBJ_BODY, f"{_PREFIX[side]}ARM_LINK5"),
            grasp_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"{p}hand"),
            ft_site_id=self._id(mujoco.mjtObj.mjOBJ_SITE, f"{p}wrist_ft"),
            force_adr=self._sensor_adr(f"{p}wrist_force"),
            torque_adr=self._sensor_adr(f"{p}wrist_torque"),
            gripper=self.limbs[f"{_PREFIX[side]}HAND"],
        )


# ----------------------------------------------------------------------------- CoM


def com(model: HumanoidModel, data: mujoco.MjData) -> FloatArray:
    """The robot's centre of mass (world, m): c = Σ m_i c_i / Σ m_i over the bodies under WAIST.

    MuJoCo computes it (``subtree_com``) in ``mj_forward``/``mj_step``; objects added to the
    scene outside the robot's tree are not counted.
    """
    return data.subtree_com[model.waist_body_id].copy()
