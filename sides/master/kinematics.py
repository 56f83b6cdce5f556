"""Kinematics of the mobile haptic interface (MHI): handle poses, Jacobians, IK, r_opt.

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

Conventions: SI units; world and base frames right-handed with z up (DESIGN.md §2);
quaternions (w, x, y, z) as in MuJoCo; Jacobian rows are linear velocity, then
angular velocity, both in the world frame; an arm's columns are its joints j1..j7.

Every function that reads ``data`` expects its kinematics to be current: call
:func:`update_kinematics` (or ``mj_forward``/``mj_step``) after changing ``qpos``.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import mujoco
import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

from sides.geometry import FloatArray, quat_conjugate, quat_multiply, so3_log
from sides.master import native

__all__ = [
    "ARMS",
    "BASE_JOINTS",
    "DEFAULT_IK_SETTINGS",
    "HOME_KEYFRAME",
    "JOINTS_PER_ARM",
    "MHI_XML",
    "Arm",
    "ArmGeometry",
    "ArmIndices",
    "BaseIndices",
    "DlsStep",
    "IkResult",
    "IkSettings",
    "MhiModel",
    "default_mhi",
    "full_manipulability",
    "handle_jacobian",
    "handle_pose",
    "handle_wrench",
    "manipulability",
    "orientation_error_rad",
    "r_opt",
    "radial_manipulability",
    "shoulder_pose_world",
    "solve_ik",
    "translational_manipulability",
    "update_kinematics",
    "workspace_contains",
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
_TWIST_DIM: Final[int] = 6
_POSE_SIZE: Final[int] = 7  # position (3) and quaternion (4)
_RANK_TOL: Final[float] = 1e-9  # singular values below this span no task direction

# r_opt search: a coarse grid over the reach brackets the maximum, then Brent's
# bounded method refines it.
_R_OPT_GRID_POINTS: Final[int] = 41
_R_OPT_EDGE_MARGIN_M: Final[float] = 1e-3  # keep off the stretched singularity
_R_OPT_TOLERANCE_M: Final[float] = 1e-6


@dataclass(frozen=True)
class IkSettings:
    """Settings of :func:`solve_ik` and of its step, :class:`DlsStep`.

    Attributes:
        max_iterations: iteration cap.
        damping: λ of the damped least squares, in the task's units (m and rad mixed).
        tol_position_m: converged when the position error is below this...
        tol_orientation_rad: ...and the orientation error below this (if one is asked).
        max_step: largest change of one joint per iteration (rad or m).
        null_gain: gain k of the null-space pull k·(q_rest − q) per iteration.
        stall_step: stop (not converged) when no joint moves more than this for
            ``stall_iterations`` iterations in a row.
        stall_iterations: see ``stall_step``.
    """

    max_iterations: int = 300
    damping: float = 1e-2
    tol_position_m: float = 1e-6
    tol_orientation_rad: float = 1e-5
    max_step: float = 0.3
    null_gain: float = 0.1
    stall_step: float = 1e-10
    stall_iterations: int = 5


DEFAULT_IK_SETTINGS: Final[IkSettings] = IkSettings()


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


@dataclass(frozen=True, eq=False)
class IkResult:
    """What :func:`solve_ik` found.

    Attributes:
        q: the arm's seven joint values, always within the joint limits.
        converged: the errors are below the tolerances of :class:`IkSettings`.
        position_error_m: |p_target − p(q)|.
        orientation_error_rad: |log(q_target ⊗ q(q)⁻¹)|, 0 when no orientation was asked.
        iterations: iterations used.
    """

    q: FloatArray
    converged: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int

    @property
    def residual(self) -> float:
        """position_error_m + orientation_error_rad (1 m weighs as 1 rad)."""
        return self.position_error_m + self.orientation_error_rad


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

    Not thread safe: :func:`solve_ik` uses a scratch ``MjData`` held here.
    """

    def __init__(self, xml_path: Path | str = MHI_XML) -> None:
        self.xml_path = Path(xml_path)
        self.model = mujoco.MjModel.from_xml_path(str(self.xml_path))
        self._scratch = mujoco.MjData(self.model)
        self._r_opt_cache: dict[Arm, float] = {}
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
        index = mujoco.mj_name2id(self.model, kind, name)
        if index < 0:
            raise KeyError(f"{self.xml_path.name}: no {kind.name} named {name!r}")
        return int(index)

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
        m, d, idx = self.model, self._scratch, self.arms[arm]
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


# ---------------------------------------------------------------------------------------
# Quaternions (w, x, y, z)


def orientation_error_rad(quat_target: npt.ArrayLike, quat: npt.ArrayLike) -> FloatArray:
    """The rotation vector e, in the world frame, that turns ``quat`` into ``quat_target``.

    e = log(q_target ⊗ q⁻¹), so q_target = exp(e) ⊗ q: a rotation about a world axis,
    matching the angular rows of :func:`handle_jacobian` (ω in world frame), which makes
    e the error a differential IK step drives to zero (ė = −J_ω q̇ to first order).
    """
    qt = np.asarray(quat_target, dtype=float)
    qc = np.asarray(quat, dtype=float)
    qt = qt / np.linalg.norm(qt)
    qc = qc / np.linalg.norm(qc)
    return so3_log(quat_multiply(qt, quat_conjugate(qc)))


# ---------------------------------------------------------------------------------------
# Forward kinematics, Jacobian, manipulability


def update_kinematics(model: MhiModel, data: mujoco.MjData) -> None:
    """Recompute what the functions here read after ``qpos`` changed.

    ``mj_kinematics`` (body, site and joint frames) and ``mj_comPos`` (the com-based
    quantities ``mj_jacSite`` uses). Cheaper than ``mj_forward``; no sensors.
    """
    mujoco.mj_kinematics(model.model, data)
    mujoco.mj_comPos(model.model, data)


def handle_pose(model: MhiModel, data: mujoco.MjData, arm: Arm) -> tuple[FloatArray, FloatArray]:
    """The grip centre (site ``handle_<arm>``) in the world frame: (p [m], quat wxyz).

    p = site_xpos, and the quaternion of site_xmat, with w ≥ 0 (q and −q are the same
    rotation; the canonical sign makes poses comparable). This is the end-effector
    pose that the arm's inner position loop drives to x_d of eq. (9) (paper Sec. IV).
    """
    site = model.arms[arm].handle_site_id
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    if quat[0] < 0.0:
        quat = -quat
    return data.site_xpos[site].copy(), quat


def handle_jacobian(model: MhiModel, data: mujoco.MjData, arm: Arm) -> FloatArray:
    """The 6×7 geometric Jacobian of the grip centre w.r.t. the arm's joints j1..j7.

    [ṗ; ω] = J(q)·q̇_arm, both in the world frame: rows 0–2 the linear velocity of the
    site ``handle_<arm>``, rows 3–5 the angular velocity of its frame (``mj_jacSite``,
    the columns of the arm's seven dofs). The base and the other arm are held fixed.
    For a hinge i with axis a_i through anchor o_i, the column is (a_i × (p − o_i); a_i);
    for the slide j3 it is (a_3; 0).
    """
    m = model.model
    jacp = np.zeros((_SPATIAL_DIM, m.nv))
    jacr = np.zeros((_SPATIAL_DIM, m.nv))
    mujoco.mj_jacSite(m, data, jacp, jacr, model.arms[arm].handle_site_id)
    dof = model.arms[arm].dof_adr
    return np.vstack([jacp[:, dof], jacr[:, dof]])


def manipulability(jacobian: npt.ArrayLike) -> float:
    """Yoshikawa's manipulability w = √det(J Jᵀ) of any m×n Jacobian (m ≤ n).

    Computed as the product of J's singular values (det(J Jᵀ) = Π σ_i²), which is the
    volume of the velocity ellipsoid and is 0 exactly when J loses rank (a singular
    posture). For m > n it is 0 (J Jᵀ is rank deficient).
    """
    j = np.atleast_2d(np.asarray(jacobian, dtype=float))
    rows, cols = j.shape
    if rows > cols:
        return 0.0
    return float(np.prod(np.linalg.svd(j, compute_uv=False)))


def translational_manipulability(jacobian: npt.ArrayLike) -> float:
    """w_t = √det(J_p J_pᵀ) of the translational part J_p (first three rows) of a 6×7 J.

    This is the measure the base placement maximizes (paper Sec. IV, Fig. 4: "ideal
    manipulability ... if both end-effectors are located on circles with fixed radius
    r_opt around the shoulder joints"), because:

    - moving the base changes where the handle is relative to the shoulder, i.e. the
      positioning joints' posture; the wrist orientation does not depend on it;
    - the full 6×7 measure multiplies m and rad: its value, and even its maximizer,
      change with the choice of length unit, whereas w_t is a clean volume in m³/s;
    - for this arm (SCARA pair + vertical slide + a wrist whose axes meet at the grip)
      w_t = l1·l2·|sin q2| depends on the radius only, which is what makes the optimal
      set a circle around the shoulder.
    """
    return manipulability(np.asarray(jacobian, dtype=float)[:_SPATIAL_DIM])


def full_manipulability(jacobian: npt.ArrayLike) -> float:
    """w = √det(J Jᵀ) of the whole 6×7 Jacobian (position and orientation, mixed units).

    Reported for diagnostics (it also vanishes at wrist singularities); the base
    placement uses :func:`translational_manipulability` (see there why).
    """
    return manipulability(np.asarray(jacobian, dtype=float)[:_TWIST_DIM])


# ---------------------------------------------------------------------------------------
# Inverse kinematics


class DlsStep:
    """One damped least-squares step within the joint limits (the C kernel of
    :mod:`sides.master.native`, on arrays allocated once).

    For a task Jacobian J (m×n), a task error e (m), joint values q within [q_lower,
    q_upper] and the comfortable posture q_rest, with λ the damping and k the null-space
    gain of :class:`IkSettings`:

        Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e  +  (I − J⁺ J) · k (q_rest − q),     J⁺ = Jᵀ (J Jᵀ)⁻¹

    The first term is the damped least-squares solution (the same as the SVD form
    V diag(σ/(σ² + λ²)) Uᵀ e); the second pulls toward q_rest in the null space of the
    task, so it does not disturb the task to first order (an exact projection: a damped
    one would leave a task error λ² (J Jᵀ)⁻¹ J k (q_rest − q) at the fixed point). Both
    inverses are Cholesky factorizations of the m×m matrices; in the projection, pivots
    below (:data:`_RANK_TOL`)² are clamped there, so directions with a singular value
    below :data:`_RANK_TOL` count as null space (as a rank cut-off of the SVD would).

    Joints at a limit (within ``stall_step``) that Δq pushes beyond it are blocked: their
    columns of J and their pull are zeroed and the step is solved again, until no free
    joint pushes outward. Then each block (one arm) is scaled down so that none of its
    joints moves more than ``max_step``.

    The Jacobian is passed whole, C-contiguous, row-major: block b's m rows start at row
    ``b · block_rows`` and its n columns at column ``col0 + b · n`` (so the 12×nv rows of
    both handles serve without a copy, :class:`sides.master.inner_loop.HandleFrames`).

    Args:
        rows: m, the task rows of one block (3 position, 6 pose).
        lower, upper: the joint limits (blocks · n).
        rest: q_rest (blocks · n).
        settings: λ, k, ``max_step``, ``stall_step``.
        blocks: independent blocks (arms) whose tasks do not couple.
        ld: doubles per row of the Jacobian (default: blocks · n).
        col0: the column of block 0's first joint.
        block_rows: rows from one block's first row to the next one's (default: m).
    """

    def __init__(
        self,
        rows: int,
        lower: npt.ArrayLike,
        upper: npt.ArrayLike,
        rest: npt.ArrayLike,
        settings: IkSettings,
        blocks: int = 1,
        *,
        ld: int | None = None,
        col0: int = 0,
        block_rows: int | None = None,
    ) -> None:
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        self.rest = np.array(rest, dtype=float)
        total = self.lower.size
        cols = total // blocks
        if (
            cols * blocks != total
            or not (0 < rows <= native.MAX_ROWS and cols <= native.MAX_COLS)
            or blocks > native.MAX_BLOCKS
        ):
            raise ValueError(
                f"a block of {rows} rows and {total}/{blocks} joints: at most "
                f"{native.MAX_ROWS} rows and {native.MAX_COLS} joints per block"
            )
        self.settings = settings
        self.rows, self.cols, self.blocks = rows, cols, blocks
        self.ld = total if ld is None else ld
        self.block_rows = rows if block_rows is None else block_rows
        self.params = native.DlsParams(
            rows=rows,
            cols=cols,
            blocks=blocks,
            ld=self.ld,
            col0=col0,
            block_rows=self.block_rows,
            damping2=settings.damping**2,
            null_gain=settings.null_gain,
            max_step=settings.max_step,
            stall=settings.stall_step,
            rank_tol2=_RANK_TOL**2,
            lower=self.lower.ctypes.data,
            upper=self.upper.ctypes.data,
            rest=self.rest.ctypes.data,
        )
        self._params = ctypes.addressof(self.params)
        self._dq = np.zeros(total)
        self._dq_adr = self._dq.ctypes.data
        lib = native.library()
        self._c_step = lib.tw_dls_step
        self._c_track = lib.tw_track_step
        #: Whether the last step ended within ``stall_step`` of a limit.
        self.near_limit = False

    def _check(self, jac: FloatArray, e: FloatArray, q: FloatArray) -> None:
        rows_needed = (self.blocks - 1) * self.block_rows + self.rows
        if not (jac.flags.c_contiguous and jac.dtype == np.float64 and jac.ndim == 2):
            raise ValueError("the Jacobian must be a C-contiguous float64 matrix")
        if jac.shape[1] != self.ld or jac.shape[0] < rows_needed:
            raise ValueError(f"Jacobian of shape {jac.shape}, expected ≥ {rows_needed}×{self.ld}")
        if e.shape != (self.blocks * self.rows,) or q.shape != (self.blocks * self.cols,):
            raise ValueError(f"e of shape {e.shape} or q of shape {q.shape} do not fit")
        for a in (e, q):
            if not (a.flags.c_contiguous and a.dtype == np.float64):
                raise ValueError("e and q must be C-contiguous float64 vectors")

    def __call__(self, jac: FloatArray, e: FloatArray, q: FloatArray) -> FloatArray:
        """Δq for the task (J, e) at q (the array is reused by the next call)."""
        self._check(jac, e, q)
        self.near_limit = bool(
            self._c_step(self._params, jac.ctypes.data, e.ctypes.data, q.ctypes.data, self._dq_adr)
        )
        return self._dq

    def tracker(
        self,
        jac: FloatArray,
        positions: Sequence[FloatArray],
        rotations: Sequence[FloatArray],
        targets: FloatArray,
        q: FloatArray,
        q_desired: FloatArray,
    ) -> Callable[[], int]:
        """A call without arguments that does one tracking step on these arrays (checked
        now, read in place at every call): per block b, with p_b, R_b its end effector's
        position and rotation matrix now and ``targets[7b : 7b + 7]`` = (p_t, q_t),

            e_b = (p_t − p_b, log(q_t ⊗ q(R_b)*)) − J_b (q_d − q)    (3 rows: position only),

        then ``q_d ← clamp(q_d + Δq(J, e, q_d), q_lower, q_upper)``: the 1 kHz loop's step
        (:class:`sides.master.inner_loop.TrackingIk`)."""
        e = np.zeros(self.blocks * self.rows)
        self._check(jac, e, q)
        self._check(jac, e, q_desired)
        if len(positions) != self.blocks or len(rotations) != self.blocks:
            raise ValueError(f"{self.blocks} end-effector positions and rotations expected")
        if targets.shape != (self.blocks * _POSE_SIZE,) or not targets.flags.c_contiguous:
            raise ValueError(f"targets of shape {targets.shape}, not ({self.blocks * _POSE_SIZE},)")
        for p, r in zip(positions, rotations, strict=True):
            if p.size != _SPATIAL_DIM or r.size != _SPATIAL_DIM**2 or not r.flags.c_contiguous:
                raise ValueError("positions (3) and row-major rotation matrices (9) expected")
        arrays = native.TrackArrays(
            dls=self._params,
            jac=jac.ctypes.data,
            pos=(ctypes.c_void_p * native.MAX_BLOCKS)(*(p.ctypes.data for p in positions)),
            rot=(ctypes.c_void_p * native.MAX_BLOCKS)(*(r.ctypes.data for r in rotations)),
            target=targets.ctypes.data,
            e=e.ctypes.data,
            q=q.ctypes.data,
            q_des=q_desired.ctypes.data,
            dq=self._dq_adr,
        )
        self._kept = (arrays, jac, positions, rotations, targets, e, q, q_desired)
        return functools.partial(self._c_track, ctypes.byref(arrays))


def solve_ik(
    model: MhiModel,
    data: mujoco.MjData,
    arm: Arm,
    p_target_m: npt.ArrayLike,
    quat_target: npt.ArrayLike | None,
    q0: npt.ArrayLike | None = None,
    *,
    q_rest: npt.ArrayLike | None = None,
    settings: IkSettings = DEFAULT_IK_SETTINGS,
) -> IkResult:
    """Damped least-squares IK of one arm iterated to convergence, within its joint limits.

    Task error e (world frame): e_p = p_target − p(q), and, if ``quat_target`` is given,
    e_r = log(q_target ⊗ q(q)⁻¹) (:func:`orientation_error_rad`); J is the matching
    3×7 or 6×7 block of :func:`handle_jacobian`, both evaluated at q by forward
    kinematics on a scratch ``MjData``. Each iteration is one :class:`DlsStep`
    (damped least squares, the null-space pull toward the comfortable posture q_rest —
    default: keyframe ``home`` — and the joints at a limit that it pushes outward
    frozen), then ``q ← clamp(q + Δq, q_lower, q_upper)``. The pull goes toward ``home``
    and not toward mid-range: the mid-range of j2 is 0, the stretched singular arm.

    Used where a posture must be found from scratch: the device's start-up placement
    and the r_opt search. The 1 kHz loop does one step per tick instead
    (:class:`sides.master.inner_loop.TrackingIk`).

    The returned joint values never leave the limits (also ``q0`` is clamped first).
    The best iterate is returned; ``converged`` tells whether the tolerances were met.
    A target out of reach yields the closest posture found, not converged.

    Args:
        model: the device; ``data``: supplies the base pose and the other arm (it is
            not modified: the IK works on a scratch copy).
        arm: which arm.
        p_target_m: target grip-centre position, world frame.
        quat_target: target orientation (w, x, y, z), or ``None`` for position only.
        q0: initial joint values (default: the arm's values in ``data``).
        q_rest: posture of the null-space pull (default: ``home``).
        settings: iteration settings.
    """
    idx = model.arms[arm]
    scratch = model._scratch
    scratch.qpos[:] = data.qpos
    lower, upper = idx.q_lower, idx.q_upper
    start = data.qpos[idx.qpos_adr] if q0 is None else np.asarray(q0, dtype=float)
    q = np.clip(np.array(start, dtype=float), lower, upper)
    rest = idx.q_home if q_rest is None else np.asarray(q_rest, dtype=float)
    p_target = np.asarray(p_target_m, dtype=float)
    quat_t = None if quat_target is None else np.asarray(quat_target, dtype=float)
    rows = _SPATIAL_DIM if quat_t is None else _TWIST_DIM
    step = DlsStep(rows, lower, upper, rest, settings)

    best_q, best_ep, best_er = q.copy(), math.inf, math.inf
    stalled = 0
    iterations = 0
    converged = False
    for _ in range(settings.max_iterations):
        iterations += 1
        scratch.qpos[idx.qpos_adr] = q
        update_kinematics(model, scratch)
        p, quat = handle_pose(model, scratch, arm)
        e_p = p_target - p
        e_r = np.zeros(_SPATIAL_DIM) if quat_t is None else orientation_error_rad(quat_t, quat)
        err_p, err_r = float(np.linalg.norm(e_p)), float(np.linalg.norm(e_r))
        if err_p + err_r < best_ep + best_er:
            best_q, best_ep, best_er = q.copy(), err_p, err_r
        if err_p < settings.tol_position_m and err_r < settings.tol_orientation_rad:
            converged = True
            break
        jac = np.ascontiguousarray(handle_jacobian(model, scratch, arm)[:rows])
        e = e_p if quat_t is None else np.concatenate([e_p, e_r])
        dq = step(jac, e, q)
        q_new = np.clip(q + dq, lower, upper)
        moved = float(np.max(np.abs(q_new - q)))
        q = q_new
        stalled = stalled + 1 if moved < settings.stall_step else 0
        if stalled >= settings.stall_iterations:
            break
    return IkResult(
        q=best_q,
        converged=converged,
        position_error_m=best_ep,
        orientation_error_rad=best_er if quat_t is not None else 0.0,
        iterations=iterations,
    )


# ---------------------------------------------------------------------------------------
# Workspace, r_opt


def shoulder_pose_world(
    model: MhiModel, arm: Arm, base_pose: npt.ArrayLike
) -> tuple[FloatArray, float]:
    """The shoulder site in the world for a base pose (x_m, y_m, yaw_rad): (p [m], yaw [rad]).

    p = (x, y, 0) + R_z(yaw)·p_shoulder^base and yaw_shoulder = yaw + yaw_shoulder^base,
    with p_shoulder^base from the model (:class:`ArmGeometry`). The base pose is the
    values of the joints ``base_x, base_y, base_yaw``, i.e. the pose of ``base_center``
    in the world frame (the body ``base`` sits at the world origin when they are 0).
    """
    x, y, yaw = (float(v) for v in np.asarray(base_pose, dtype=float))
    geo = model.geometry[arm]
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by, bz = geo.shoulder_pos_base_m
    p = np.array([x + c * bx - s * by, y + s * bx + c * by, bz])
    return p, yaw + geo.shoulder_yaw_base_rad


def workspace_contains(
    model: MhiModel,
    arm: Arm,
    p_world_m: npt.ArrayLike,
    base_pose: npt.ArrayLike,
    *,
    margin_m: float = 0.0,
) -> bool:
    """Whether the grip centre of ``arm`` can reach ``p_world_m`` with the base at ``base_pose``.

    In the shoulder frame (see :func:`shoulder_pose_world`) the point is at horizontal
    distance ρ and azimuth φ from the j1 axis and at height Δz above the shoulder. It is
    reachable iff

    - z_min + margin ≤ Δz ≤ z_max − margin (the j3 stage range),
    - r_min + margin ≤ ρ ≤ r_max − margin (the j2 range; r_max: stretched arm), and
    - one elbow branch θ2 = ±acos((ρ² − l1² − l2²)/(2 l1 l2)) has q2 = θ2 − α2 within the
      j2 limits and q1 = φ − α1 − atan2(l2 sin θ2, l1 + l2 cos θ2) within the j1 limits.

    All numbers come from the model (:class:`ArmGeometry`). Orientations are not
    checked: the redundant wrist turns the handle about the grip centre.
    """
    geo = model.geometry[arm]
    p_sh, yaw_sh = shoulder_pose_world(model, arm, base_pose)
    delta = np.asarray(p_world_m, dtype=float) - p_sh
    c, s = math.cos(yaw_sh), math.sin(yaw_sh)
    u, v = c * delta[0] + s * delta[1], -s * delta[0] + c * delta[1]
    if not geo.z_min_m + margin_m <= float(delta[2]) <= geo.z_max_m - margin_m:
        return False
    rho = math.hypot(u, v)
    if not geo.r_min_m + margin_m <= rho <= geo.r_max_m - margin_m:
        return False
    l1, l2 = geo.l1_m, geo.l2_m
    cos_t = float(np.clip((rho**2 - l1**2 - l2**2) / (2.0 * l1 * l2), -1.0, 1.0))
    phi = math.atan2(v, u)
    for branch in (1.0, -1.0):
        theta2 = branch * math.acos(cos_t)
        q2 = theta2 - geo.alpha2_rad
        if not geo.q2_range_rad[0] <= q2 <= geo.q2_range_rad[1]:
            continue
        q1 = phi - geo.alpha1_rad - math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2))
        q1 = math.remainder(q1, 2.0 * math.pi)
        if geo.q1_range_rad[0] <= q1 <= geo.q1_range_rad[1]:
            return True
    return False


def radial_manipulability(
    model: MhiModel, arm: Arm, radius_m: float, height_m: float = 0.0
) -> float:
    """w_t of the arm with its grip centre at ``radius_m`` straight ahead of the shoulder.

    The target is p = p_shoulder + radius·x_shoulder + height·z (base at the origin,
    x_shoulder the arm's natural forward direction, the base's +x). The redundancy is
    resolved by :func:`solve_ik` (position only) from the comfortable posture ``home``,
    with the null-space pull toward it; w_t is :func:`translational_manipulability` of
    the handle Jacobian there. Raises ``ValueError`` if the point is out of reach.
    """
    geo = model.geometry[arm]
    if not geo.r_min_m <= radius_m <= geo.r_max_m:
        raise ValueError(
            f"radius {radius_m:.4f} m outside the reach [{geo.r_min_m:.4f}, {geo.r_max_m:.4f}] m"
        )
    data = model.make_data(HOME_KEYFRAME)
    p_sh = data.site_xpos[model.arms[arm].shoulder_site_id].copy()
    r_sh = data.site_xmat[model.arms[arm].shoulder_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    target = p_sh + radius_m * r_sh[:, 0] + height_m * r_sh[:, 2]
    result = solve_ik(model, data, arm, target, None, model.arms[arm].q_home)
    data.qpos[model.arms[arm].qpos_adr] = result.q
    update_kinematics(model, data)
    return translational_manipulability(handle_jacobian(model, data, arm))


def r_opt(model: MhiModel, arm: Arm) -> float:
    """The radius r_opt of the circle of best manipulability around the shoulder (Fig. 4).

    Procedure (numerical, from this arm's kinematics; cached per model and arm):
    w_t(r) = :func:`radial_manipulability` (grip centre at shoulder height, straight
    ahead at horizontal distance r from the j1 axis, redundancy resolved by IK from the
    comfortable posture) is evaluated on a grid of radii spanning the reach
    [r_min, r_max] (1 mm inside the ends); the best grid point and its two neighbours
    bracket the maximum, which Brent's bounded method refines to 1 µm.

    Because j1 turns the whole arm about a vertical axis, w_t does not depend on the
    azimuth; and because j3 is a vertical slide it does not depend on the height: the
    optimum is the same circle of radius r_opt around every point of the j1 axis, as
    the paper states. For this model w_t = l1·l2·|sin q2|, so r_opt should come out as
    √(l1² + l2²) (the elbow at 90°), which the tests check.
    """
    if arm in model._r_opt_cache:
        return model._r_opt_cache[arm]
    geo = model.geometry[arm]
    radii = np.linspace(
        geo.r_min_m + _R_OPT_EDGE_MARGIN_M, geo.r_max_m - _R_OPT_EDGE_MARGIN_M, _R_OPT_GRID_POINTS
    )
    values = np.array([radial_manipulability(model, arm, float(r)) for r in radii])
    best = int(np.argmax(values))
    lo, hi = float(radii[max(best - 1, 0)]), float(radii[min(best + 1, radii.size - 1)])
    found = minimize_scalar(
        lambda r: -radial_manipulability(model, arm, float(r)),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": _R_OPT_TOLERANCE_M},
    )
    value = float(found.x)
    model._r_opt_cache[arm] = value
    return value


# ---------------------------------------------------------------------------------------
# Force/torque sensor


def handle_wrench(model: MhiModel, data: mujoco.MjData, arm: Arm) -> tuple[FloatArray, FloatArray]:
    """The wrench the operator applies at the grip centre, world frame: (f [N], τ [N·m]).

    MuJoCo's force/torque sensors on site ``ft_<arm>`` (the handle mount) give the
    force f_s and the torque τ_s (about the site) that the wrist exerts on the handle
    body, in the site frame R. With the handle's mass m, its centre of mass c, gravity g
    and the handle static (its acceleration neglected: it is light and slow), the
    balance of the handle body gives

        f_op   = −R f_s − m g
        τ_op,o = −R τ_s − (c − o) × m g                (about the mount o)
        τ_op,h = τ_op,o − (h − o) × f_op                (about the grip centre h)

    i.e. the sensor reading with the handle's own weight tared. ``data.sensordata`` must
    be current (after ``mj_forward`` or ``mj_step``).
    """
    m, idx = model.model, model.arms[arm]
    rot = data.site_xmat[idx.ft_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    f_s = data.sensordata[idx.force_adr : idx.force_adr + _SPATIAL_DIM]
    tau_s = data.sensordata[idx.torque_adr : idx.torque_adr + _SPATIAL_DIM]
    body = idx.handle_body_id
    weight = m.body_mass[body] * m.opt.gravity
    mount = data.site_xpos[idx.ft_site_id]
    com = data.xipos[body]
    grip = data.site_xpos[idx.handle_site_id]
    f_op = -rot @ f_s - weight
    tau_mount = -rot @ tau_s - np.cross(com - mount, weight)
    tau_grip = tau_mount - np.cross(grip - mount, f_op)
    return f_op, tau_grip
