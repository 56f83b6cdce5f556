"""The master's 1 kHz inner loop, both arms at once, on arrays allocated once.

Each class does one job of the control tick of :class:`sides.master.site.MasterMhi`
(paper Sec. IV: the "inner position control loop" that the admittance's x_d feeds):

- :class:`ArmJoints`: where the fourteen arm joints (right j1..j7, left j1..j7) are in
  ``qpos``/``qvel``/``ctrl`` — one contiguous block, so every per-joint operation is one
  numpy call on a view — with their limits and the comfortable posture;
- :class:`HandleWrenches`: the force/torque sensors of both handles, tared
  (:func:`sides.master.kinematics.handle_wrench`'s formulas on floats);
- :class:`HandleFrames`: both handles' poses, twists and Jacobians, read once per tick
  from the simulation's own kinematics (after ``mj_step1``), instead of a scratch
  forward kinematics per IK iteration;
- :class:`TrackingIk`: one warm-started damped least-squares step per tick
  (:class:`sides.master.ik.DlsStep`), linearised at the simulated posture;
- :class:`JointServo`: the computed-gravity joint PD within the motors' limits.

The last two run as C kernels (:mod:`sides.master.native`): one call each per tick.

Conventions as in :mod:`sides.master.kinematics` (world frame, Jacobian rows linear then
angular velocity, quaternions w, x, y, z). Arrays returned are buffers reused by the
next call. The readers are bound to one ``MjData``: they take numpy views of the rows
they read once, at construction (MuJoCo never moves an ``MjData``'s arrays), since
creating a view costs as much as reading it.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray
from sides.master import native
from sides.master.device import ARMS, JOINTS_PER_ARM, MhiModel
from sides.master.ik import DlsStep, IkSettings

if TYPE_CHECKING:
    from sides.bus.messages import Wrench

__all__ = [
    "ArmJoints",
    "HandleFrames",
    "HandleWrenches",
    "JointServo",
    "TrackingIk",
    "consecutive_slice",
]

_SPATIAL_DIM = 3
_TWIST_DIM = 6
_POSE_SIZE = 7  # position (3) and quaternion (4)


def consecutive_slice(addresses: Sequence[int] | npt.NDArray[np.integer], what: str) -> slice:
    """The slice of consecutive ``addresses`` (ValueError if they are not consecutive)."""
    first = int(addresses[0])
    if [int(a) for a in addresses] != list(range(first, first + len(addresses))):
        raise ValueError(f"the arms' {what} are not one consecutive block: {list(addresses)}")
    return slice(first, first + len(addresses))


@dataclass(frozen=True, eq=False)
class ArmJoints:
    """The joints of both arms as one block, right arm first (the order of :data:`ARMS`).

    Attributes:
        qpos, dof, ctrl: their slices of ``qpos``, of ``qvel``/``qfrc_*`` and of ``ctrl``.
        lower, upper: joint limits (rad, the slides j3 in m).
        home: the comfortable posture (keyframe ``home``), the IK's null-space target.
        effort_limit: the motors' force limits (N·m, the slides in N).
    """

    qpos: slice
    dof: slice
    ctrl: slice
    lower: FloatArray
    upper: FloatArray
    home: FloatArray
    effort_limit: FloatArray

    @classmethod
    def of(cls, mhi: MhiModel) -> ArmJoints:
        """Read from the model (ValueError if a model interleaves the arms' joints)."""
        arms = [mhi.arms[arm] for arm in ARMS]

        def joined(name: str) -> FloatArray:
            return np.concatenate([getattr(a, name) for a in arms]).astype(float)

        return cls(
            qpos=consecutive_slice(np.concatenate([a.qpos_adr for a in arms]), "qpos addresses"),
            dof=consecutive_slice(np.concatenate([a.dof_adr for a in arms]), "dof addresses"),
            ctrl=consecutive_slice(np.concatenate([a.actuator_ids for a in arms]), "actuators"),
            lower=joined("q_lower"),
            upper=joined("q_upper"),
            home=joined("q_home"),
            effort_limit=joined("effort_limit"),
        )

    @property
    def size(self) -> int:
        """The number of joints (14)."""
        return self.qpos.stop - self.qpos.start


class HandleWrenches:
    """The wrench the operator applies at each grip centre, world frame, from the sensors.

    As :func:`sides.master.kinematics.handle_wrench`: with the sensor's force f_s and
    torque τ_s (site frame R, about the mount o), the handle's mass m, centre of mass c,
    gravity g and grip centre h,

        f = −R f_s − m g,    τ = −R τ_s − (c − o) × m g − (h − o) × f,

    the reading with the handle's own weight tared, for both arms in one call of the C
    kernel ``tw_wrenches``. Reads ``sensordata`` and the frames it was computed with: call it before
    ``mj_step1`` of the next tick (after ``mj_step``/``mj_step2`` the two belong to the
    same state).

    Args:
        mhi: the device.
        data: the simulation read.
    """

    def __init__(self, mhi: MhiModel, data: mujoco.MjData) -> None:
        m = mhi.model
        arms = [mhi.arms[arm] for arm in ARMS]
        sensors = data.sensordata
        rows = {
            "force": [sensors[a.force_adr : a.force_adr + _SPATIAL_DIM] for a in arms],
            "torque": [sensors[a.torque_adr : a.torque_adr + _SPATIAL_DIM] for a in arms],
            "mount_rot": [data.site_xmat[a.ft_site_id] for a in arms],
            "mount": [data.site_xpos[a.ft_site_id] for a in arms],
            "grip": [data.site_xpos[a.handle_site_id] for a in arms],
            "com": [data.xipos[a.handle_body_id] for a in arms],
        }
        self._out = np.zeros(len(ARMS) * _TWIST_DIM)
        self._arrays = native.WrenchArrays(
            blocks=len(ARMS),
            out=self._out.ctypes.data,
            **{name: native.pointers(views) for name, views in rows.items()},
        )
        for i, a in enumerate(arms):
            self._arrays.weight[i][:] = m.body_mass[a.handle_body_id] * m.opt.gravity
        self._kept = rows  # the views whose addresses the kernel reads
        self._kernel = functools.partial(native.library().tw_wrenches, ctypes.byref(self._arrays))

    def measure(self) -> list[Wrench]:
        """Per arm (:data:`ARMS` order), the wrench (f N, τ N·m; 6 floats, world axes)."""
        self._kernel()
        w = self._out.tolist()
        # 6-tuples: _TWIST_DIM floats each, a length the type checker cannot follow
        return cast(
            "list[Wrench]",
            [tuple(w[i * _TWIST_DIM : (i + 1) * _TWIST_DIM]) for i in range(len(ARMS))],
        )


class HandleFrames:
    """Both handles' poses, twists and Jacobians from the simulation's current kinematics.

    After :meth:`update` (call it when the kinematics of ``data`` are current: after
    ``mj_step1``, ``mj_forward`` or ``mj_kinematics`` + ``mj_comPos``):

    - ``jacobian[a]``: the 6×nv geometric Jacobian of handle a's grip centre over every
      dof (``mj_jacSite``; rows ṗ then ω, world frame); its columns of arm a's joints are
      the IK's J (:class:`TrackingIk` reads them in place);
    - ``twist[a]``: (ṗ, ω) = J q̇ (6 floats), the handle's velocity including the base's;
    - ``position[a]``, ``quat[a]``: the grip centre's position (m, 3 floats) and
      orientation (w ≥ 0), from ``site_xpos`` and ``site_xmat`` (Shepperd's method).

    Past the two ``mj_jacSite`` calls, one call of the C kernel ``tw_frames``.
    """

    def __init__(self, mhi: MhiModel, joints: ArmJoints, data: mujoco.MjData) -> None:
        self.model = mhi.model
        self.data = data
        nv = self.model.nv
        sites = [mhi.arms[arm].handle_site_id for arm in ARMS]
        self._sites = sites
        self.jacobian = np.zeros((len(ARMS), _TWIST_DIM, nv))
        self._jac_halves = [(self.jacobian[a, :3], self.jacobian[a, 3:]) for a in range(len(ARMS))]
        #: Both handles' Jacobian rows (12×nv, C-contiguous): right ṗ, ω, then left.
        self.jacobian_rows = self.jacobian.reshape(len(ARMS) * _TWIST_DIM, nv)
        #: Views of the handles' rows of ``site_xpos`` and ``site_xmat`` (read in place).
        self.position_rows = [data.site_xpos[s] for s in sites]
        self.rotation_rows = [data.site_xmat[s] for s in sites]
        self._out = np.zeros(len(ARMS) * native.FRAME_SIZE)
        self._arrays = native.FrameArrays(
            blocks=len(ARMS),
            nv=nv,
            jac=native.pointers(list(self.jacobian)),
            pos=native.pointers(self.position_rows),
            rot=native.pointers(self.rotation_rows),
            qvel=data.qvel.ctypes.data,
            out=self._out.ctypes.data,
        )
        self._qvel = data.qvel  # kept: the kernel reads it in place
        self._kernel = functools.partial(native.library().tw_frames, ctypes.byref(self._arrays))
        self.position: list[list[float]] = []
        self.quat: list[list[float]] = []
        self.twist: list[list[float]] = []

    def update(self) -> None:
        """Read the frames of the simulation's current kinematics (see the class)."""
        m, d = self.model, self.data
        for site, (jac_p, jac_r) in zip(self._sites, self._jac_halves, strict=True):
            mujoco.mj_jacSite(m, d, jac_p, jac_r, site)
        self._kernel()
        out = self._out.tolist()
        size = native.FRAME_SIZE
        self.position = [out[a * size : a * size + 3] for a in range(len(ARMS))]
        self.quat = [out[a * size + 3 : a * size + 7] for a in range(len(ARMS))]
        self.twist = [out[a * size + 7 : (a + 1) * size] for a in range(len(ARMS))]


class TrackingIk:
    """The arms' desired joint values q_d, one damped least-squares step per 1 ms tick.

    The servo tracks q_d and the targets x_t (x_d of eq. (9)) move little in a
    millisecond, so instead of iterating to convergence every tick, q_d takes one
    :class:`~sides.master.ik.DlsStep` per tick, warm-started from the last tick's
    q_d, toward the targets. The step needs the task error and the Jacobian at q_d; both
    come from the simulation's kinematics at the actual posture q (:class:`HandleFrames`),
    to first order in the servo's lag q_d − q (about a milliradian):

        x(q_d) ≈ x(q) + J(q) (q_d − q),
        e = (x_t ⊖ x(q)) − J(q) (q_d − q),          J(q_d) ≈ J(q),

    with ``x_t ⊖ x`` = (p_t − p, log(q_t ⊗ q*)), the rotation on world axes as the
    Jacobian's angular rows; then ``q_d ← clamp(q_d + Δq, q_lower, q_upper)``. At rest
    (q = q_d) this is the exact Newton step of :func:`~sides.master.ik.solve_ik`;
    a static target is reached in a few ticks (the test checks it). Each arm is one block
    of the step (its rows of :attr:`HandleFrames.jacobian`, its joints' columns).

    Args:
        joints: the arms' joint block (limits, the null-space posture ``home``).
        frames: the handles' frames, whose Jacobian the step reads in place.
        q: the actual arm joint values (14; a view of ``qpos``, read in place).
        settings: λ, the null-space gain, the largest step per tick.
        track_orientation: track the handles' orientations too (else positions only).
    """

    def __init__(
        self,
        joints: ArmJoints,
        frames: HandleFrames,
        q: FloatArray,
        settings: IkSettings,
        track_orientation: bool,
    ) -> None:
        self.joints = joints
        self.frames = frames
        self.track_orientation = track_orientation
        rows = _TWIST_DIM if track_orientation else _SPATIAL_DIM
        self.q_desired = np.clip(q, joints.lower, joints.upper)
        self._targets = np.zeros(len(ARMS) * _POSE_SIZE)  # per arm: p_t (3), q_t (4)
        jac = frames.jacobian_rows
        self._step = DlsStep(
            rows,
            joints.lower,
            joints.upper,
            joints.home,
            settings,
            blocks=len(ARMS),
            ld=jac.shape[1],
            col0=joints.dof.start,
            block_rows=_TWIST_DIM,
        )
        self._advance = self._step.tracker(
            jac, frames.position_rows, frames.rotation_rows, self._targets, q, self.q_desired
        )

    def arm(self, index: int) -> FloatArray:
        """A view of the q_d of arm ``index`` (:data:`ARMS` order), 7 values."""
        return self.q_desired[index * JOINTS_PER_ARM : (index + 1) * JOINTS_PER_ARM]

    def step(
        self, positions: Sequence[Sequence[float]], quats: Sequence[Sequence[float]]
    ) -> FloatArray:
        """Advance q_d one step toward the targets x_t (per arm, :data:`ARMS` order: the
        position m and the quaternion, world frame), from the frames updated this tick.

        Returns:
            q_d (14), within the joint limits.
        """
        (p_right, p_left), (q_right, q_left) = positions, quats
        self._targets[:] = (*p_right, *q_right, *p_left, *q_left)
        self._advance()
        return self.q_desired

    def hold(self, q: FloatArray) -> None:
        """q_d ← q (clamped): hold the arms where they are."""
        np.clip(q, self.joints.lower, self.joints.upper, out=self.q_desired)


class JointServo:
    """The arms' inner position loop: τ = Kp (q_d − q) − Kd q̇ + τ_bias, clipped to the motors.

    τ_bias is MuJoCo's ``qfrc_bias`` (gravity and velocity terms) of the current state,
    so the loop is a computed-gravity PD; ``ctrl`` of the arm motors is written in place
    (one call of the C kernel ``tw_servo``, :mod:`sides.master.native`).

    Args:
        joints: the arms' joint block.
        kp, kd: gains per joint j1..j7 (the same for both arms).
        data: the simulation driven.
    """

    def __init__(
        self,
        joints: ArmJoints,
        kp: Sequence[float],
        kd: Sequence[float],
        data: mujoco.MjData,
    ) -> None:
        self.joints = joints
        self._kp = np.tile(np.asarray(kp, dtype=float), len(ARMS))
        self._kd = np.tile(np.asarray(kd, dtype=float), len(ARMS))
        self._limit = joints.effort_limit.copy()
        self._q_desired = np.zeros(joints.size)  # the servo's copy of q_d
        views = (
            data.qpos[joints.qpos],
            data.qvel[joints.dof],
            data.qfrc_bias[joints.dof],
            data.ctrl[joints.ctrl],
        )
        q, qd, bias, ctrl = (v.ctypes.data for v in views)
        self._views = views  # kept with the addresses taken of them
        self._arrays = native.ServoArrays(
            n=joints.size,
            kp=self._kp.ctypes.data,
            kd=self._kd.ctypes.data,
            limit=self._limit.ctypes.data,
            q_des=self._q_desired.ctypes.data,
            q=q,
            qd=qd,
            bias=bias,
            ctrl=ctrl,
        )
        self._servo = functools.partial(native.library().tw_servo, ctypes.byref(self._arrays))

    def apply(self, q_desired: FloatArray | None = None) -> None:
        """Write the arm motors' ``ctrl`` for ``q_desired`` (14) at the current state;
        ``None``: for the q_d given last (or bound by :meth:`follow`)."""
        if q_desired is not None:
            self._q_desired[:] = q_desired
        self._servo()

    def follow(self, q_desired: FloatArray) -> None:
        """Read q_d from ``q_desired`` (14, C-contiguous float64) in place at every
        :meth:`apply` (the array must live as long as the servo)."""
        if q_desired.shape != (self.joints.size,) or not q_desired.flags.c_contiguous:
            raise ValueError(f"q_d of shape {q_desired.shape}, not {self.joints.size} contiguous")
        self._followed = q_desired
        self._arrays.q_des = q_desired.ctypes.data
