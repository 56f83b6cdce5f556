"""Inverse kinematics of one MHI arm: the damped least-squares step and the solver.

:class:`DlsStep` is one step within the joint limits (the C kernel of
:mod:`sides.master.native`), which both the solver here and the 1 kHz loop's tracking
(:class:`sides.master.inner_loop.TrackingIk`) take; :func:`solve_ik` iterates it to
convergence where a posture must be found from scratch.

Conventions as in :mod:`sides.master.kinematics` (world frame, Jacobian rows linear
then angular, quaternions w, x, y, z).
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray
from sides.master import native
from sides.master.device import Arm, MhiModel
from sides.master.kinematics import (
    handle_jacobian,
    handle_pose,
    orientation_error_rad,
    update_kinematics,
)

__all__ = [
    "DEFAULT_IK_SETTINGS",
    "DlsStep",
    "IkResult",
    "IkSettings",
    "solve_ik",
]

_SPATIAL_DIM: Final[int] = 3
_TWIST_DIM: Final[int] = 6
_POSE_SIZE: Final[int] = 7  # position (3) and quaternion (4)
_RANK_TOL: Final[float] = 1e-9  # singular values below this span no task direction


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
    scratch = model.scratch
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
