"""The HRP-2-class humanoid of the slave site: model indices, CoM, support polygon, ZMP, wrenches.

The robot is ``model/hrp2.xml`` (``model/README.md`` has every number and its source): 30
position-controlled joints on a free-floating waist, with six-axis force/torque sensors at
both wrists and both ankles, an IMU on the waist and two head cameras (paper Sec. III).

Conventions: SI units; the world frame is right-handed with z up and the floor is the plane
z = 0 (DESIGN.md §2); quaternions (w, x, y, z) as in MuJoCo; wrenches are (f [N], τ [N·m]) in
the world frame, with the point the torque is taken about stated per function.

MuJoCo's ``force``/``torque`` sensors on a site report the force f_s and the torque τ_s (about
the site) that the site's body receives from its parent body, in the site frame R. A body with
subtree mass m and subtree centre of mass c, at rest, that the environment pushes with the
wrench (f_e, τ_e,o about the site o) balances as

    R f_s + f_e + m g = 0,        R τ_s + τ_e,o + (c − o) × m g = 0,

so the sensor gives the environment's wrench with the body's own weight tared:

    f_e = −R f_s − m g,           τ_e,o = −R τ_s − (c − o) × m g.            (T)

:func:`hand_wrench` and :func:`zmp_from_ankle_sensors` both use (T); it neglects the body's
acceleration (the hand and the foot are light, and the foot in support is still).

Every function that reads ``data`` expects its kinematics and sensors to be current (after
``mj_forward`` or ``mj_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray

__all__ = [
    "ACTUATED_DOF",
    "CAMERAS",
    "FEET",
    "HALF_SITTING",
    "HANDS",
    "HOLD_HANDS",
    "HRP2_XML",
    "LIMB_JOINTS",
    "MIN_FOOT_LOAD_N",
    "FootIndices",
    "HandIndices",
    "HumanoidModel",
    "ImuIndices",
    "LimbIndices",
    "Side",
    "Wrench",
    "ankle_wrenches",
    "com",
    "cross3",
    "foot_cop",
    "foot_ground_wrench",
    "foot_tilt_rad",
    "hand_wrench",
    "sole_corners",
    "sole_in_contact",
    "support_margin_m",
    "support_polygon",
    "zmp_from_ankle_sensors",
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

MIN_FOOT_LOAD_N: Final[float] = 5.0
"""A foot whose normal ground force is below this carries no load: it gives no CoP."""

_SPATIAL_DIM: Final[int] = 3
_PLANE_DIM: Final[int] = 2
_Z: Final[int] = 2
_COLLINEAR_TOL_M: Final[float] = 1e-6  # a hull vertex this close to its neighbours' line is dropped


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
        index = mujoco.mj_name2id(self.model, kind, name)
        if index < 0:
            raise KeyError(f"{self.xml_path.name}: no {kind.name} named {name!r}")
        return int(index)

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


# ----------------------------------------------------------------------------- soles


def sole_corners(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> FloatArray:
    """The four corners of the sole's bottom face (world, m), shape (4, 3), counter-clockwise
    seen from above when the foot is flat: p_k = x_g + R_g (±a, ±b, −h) with the sole box's
    centre x_g, orientation R_g and half sizes (a, b, h)."""
    idx = model.feet[foot]
    a, b, h = idx.sole_half_size_m
    local = np.array([[a, b, -h], [-a, b, -h], [-a, -b, -h], [a, -b, -h]])
    rot = data.geom_xmat[idx.sole_geom_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    return data.geom_xpos[idx.sole_geom_id] + local @ rot.T


def sole_in_contact(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> bool:
    """True when MuJoCo holds at least one active contact of the sole box (with any geom)."""
    geom = model.feet[foot].sole_geom_id
    n = data.ncon
    if n == 0:
        return False
    pairs = data.contact.geom[:n]
    return bool(np.any((pairs[:, 0] == geom) | (pairs[:, 1] == geom)))


def _convex_hull(points: FloatArray) -> FloatArray:
    """The convex hull of 2D points, counter-clockwise from the lexicographically smallest
    vertex (:func:`sides.slave.walking.support.convex_hull`), vertices closer than
    :data:`_COLLINEAR_TOL_M` to the line through their two neighbours (the corners of two soles
    side by side, off by rounding) dropped. Points spanning no area give the smallest and the
    largest of them (one if all are equal, none if there are none): fewer than 3 vertices.
    """
    # Imported here: the walking package imports this module (its stabilizer uses cross3).
    from sides.slave.walking.support import DegenerateHullError, convex_hull

    try:
        return convex_hull(points, collinear_tol_m=_COLLINEAR_TOL_M)
    except DegenerateHullError:
        pts = np.unique(np.reshape(points, (-1, _PLANE_DIM)), axis=0)
        return pts[[0, -1]] if len(pts) > _PLANE_DIM else pts


def support_polygon(model: HumanoidModel, data: mujoco.MjData) -> FloatArray:
    """The support polygon (world x, y in m), shape (k, 2), counter-clockwise.

    It is the convex hull of the bottom-face corners (:func:`sole_corners`, projected on the
    floor) of every sole that is in contact (:func:`sole_in_contact`): one sole's rectangle in
    single support, the hull of both in double support, and an empty (0, 2) array in flight.
    """
    corners = [
        sole_corners(model, data, foot)[:, :_PLANE_DIM]
        for foot in FEET
        if sole_in_contact(model, data, foot)
    ]
    if not corners:
        return np.zeros((0, _PLANE_DIM))
    return _convex_hull(np.concatenate(corners))


def support_margin_m(vertices: FloatArray, point: npt.ArrayLike) -> float:
    """Signed distance (m) of a 2D point from the boundary of a convex CCW polygon.

    margin = min over edges (a → b) of ((b − a) × (p − a)) / |b − a|: positive inside (then it
    is the distance to the nearest edge), negative outside; −inf for a polygon with fewer than
    three vertices.
    """
    v = np.asarray(vertices, dtype=float)
    if len(v) < _SPATIAL_DIM:
        return -math.inf
    p = np.asarray(point, dtype=float)[:_PLANE_DIM]
    a = v
    b = np.roll(v, -1, axis=0)
    edge = b - a
    rel = p - a
    cross = edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]
    return float(np.min(cross / np.linalg.norm(edge, axis=1)))


def foot_tilt_rad(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> float:
    """The angle (rad) between the sole's normal (z axis of site r/lsole) and the world's z:
    θ = acos(n · e_z) = acos(R[2, 2])."""
    rot = data.site_xmat[model.feet[foot].sole_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    return float(math.acos(float(np.clip(rot[_Z, _Z], -1.0, 1.0))))


# ----------------------------------------------------------------------------- wrenches


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b of two 3-vectors: (a_y b_z − a_z b_y, a_z b_x − a_x b_z, a_x b_y − a_y b_x), the
    same operations as ``np.cross`` (so the same bits) without its axis handling, which
    costs ten times the product on 3-vectors."""
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


Wrench = tuple[FloatArray, FloatArray]
"""(f [N], τ [N·m]), world frame; the point τ is taken about is stated where it is used."""


def _tared_wrench(
    model: HumanoidModel,
    data: mujoco.MjData,
    body_id: int,
    site_id: int,
    force_adr: int,
    torque_adr: int,
) -> Wrench:
    """Eq. (T) of the module docstring: (f_e, τ_e,o) about the sensor site o, world frame."""
    m = model.model
    rot = data.site_xmat[site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    f_s = data.sensordata[force_adr : force_adr + _SPATIAL_DIM]
    tau_s = data.sensordata[torque_adr : torque_adr + _SPATIAL_DIM]
    weight = m.body_subtreemass[body_id] * m.opt.gravity
    lever = data.subtree_com[body_id] - data.site_xpos[site_id]
    f_e = -rot @ f_s - weight
    tau_o = -rot @ tau_s - cross3(lever, weight)
    return f_e, tau_o


def hand_wrench(model: HumanoidModel, data: mujoco.MjData, hand: Side) -> Wrench:
    """The wrench the environment (a person, a held object) applies to the hand, world frame,
    about the grasp point h (site r/lhand): (f [N], τ [N·m]).

    From the wrist sensor (site o = r/lwrist_ft) with the hand's own weight tared by (T), using
    the subtree of the palm body (palm and gripper finger: mass m, centre c), then moved to h:

        f = −R f_s − m g,     τ_h = −R τ_s − (c − o) × m g − (h − o) × f.

    Like ``sides.master.kinematics.handle_wrench``; the hand's acceleration is neglected.
    """
    idx = model.hands[hand]
    f, tau_o = _tared_wrench(
        model, data, idx.body_id, idx.ft_site_id, idx.force_adr, idx.torque_adr
    )
    lever = data.site_xpos[idx.grasp_site_id] - data.site_xpos[idx.ft_site_id]
    return f, tau_o - cross3(lever, f)


def foot_ground_wrench(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> Wrench:
    """The ground's wrench on the foot from the ankle sensor, world frame, about the sensor
    site o (r/lankle_ft): (f [N], τ_o [N·m]) by (T), with the foot body's weight tared."""
    idx = model.feet[foot]
    return _tared_wrench(model, data, idx.body_id, idx.ft_site_id, idx.force_adr, idx.torque_adr)


def ankle_wrenches(model: HumanoidModel, data: mujoco.MjData) -> dict[Side, Wrench]:
    """Both feet's :func:`foot_ground_wrench`: read once per control period and handed to
    :func:`foot_cop`, :func:`zmp_from_ankle_sensors` and the loaded-foot test, which would
    otherwise each tare the same sensors again."""
    return {foot: foot_ground_wrench(model, data, foot) for foot in FEET}


def foot_cop(
    model: HumanoidModel, data: mujoco.MjData, foot: Side, wrench: Wrench | None = None
) -> tuple[FloatArray, float]:
    """The centre of pressure of one foot on the horizontal plane through its sole site.

    With the ground's wrench (f, τ about the sensor o) of :func:`foot_ground_wrench` (or
    ``wrench``, that function's result read already) and the sensor height d = o_z − s_z
    above the sole site s, the point p on that plane about which the ground's moment has no
    horizontal part is (Kajita et al., "Introduction to Humanoid Robotics", eq. 3.26–3.27)

        p_x = o_x + (−τ_y − d f_x) / f_z,     p_y = o_y + (τ_x − d f_y) / f_z.

    Returns (p (x, y) in m, f_z in N); p is NaN when f_z < :data:`MIN_FOOT_LOAD_N`.
    """
    idx = model.feet[foot]
    f, tau = foot_ground_wrench(model, data, foot) if wrench is None else wrench
    o = data.site_xpos[idx.ft_site_id]
    d = float(o[_Z] - data.site_xpos[idx.sole_site_id][_Z])
    fz = float(f[_Z])
    if fz < MIN_FOOT_LOAD_N:
        return np.full(_PLANE_DIM, np.nan), fz
    p = np.array([o[0] + (-tau[1] - d * f[0]) / fz, o[1] + (tau[0] - d * f[1]) / fz])
    return p, fz


def zmp_from_ankle_sensors(
    model: HumanoidModel, data: mujoco.MjData, wrenches: dict[Side, Wrench] | None = None
) -> tuple[float, float]:
    """The ZMP (world x, y in m) from both ankle F/T sensors (Kajita et al., eq. 3.28;
    ``wrenches``: :func:`ankle_wrenches`, if read already):

        p = (f_z,R p_R + f_z,L p_L) / (f_z,R + f_z,L),

    p_R, p_L the feet's centres of pressure (:func:`foot_cop`), summed over the feet that
    carry at least :data:`MIN_FOOT_LOAD_N`. Exact for soles on one horizontal plane (the flat
    floor). (NaN, NaN) when no foot is loaded.
    """
    total = 0.0
    moment = np.zeros(_PLANE_DIM)
    for foot in FEET:
        p, fz = foot_cop(model, data, foot, None if wrenches is None else wrenches[foot])
        if fz >= MIN_FOOT_LOAD_N:
            moment += fz * p
            total += fz
    if total <= 0.0:
        return (math.nan, math.nan)
    zmp = moment / total
    return (float(zmp[0]), float(zmp[1]))
