"""What the master does with the hand poses it receives over the link before eq. (9).

The slave sends each hand's pose at 50 Hz over a link with ~140 ms one-way delay and
losses (paper Sec. V-A); the master displays them in its world frame through eq. (9),
``x_d = x_Δ ⊕ (T_B⁻¹·T_S)`` (paper Sec. IV; DESIGN.md §2, "Poses and eq. (9)"), and its arms
follow x_d. The decoder already drops NaN and non-unit quaternions (DESIGN.md §2, key
expressions), but a pose can be valid and still wrong — a robot-side glitch, a world-offset
bug, a replayed stale sample — and a haptic arm must never be commanded to leap. A
:class:`HandPoseGuard` per arm stands between the link and eq. (9):

(a) **Jump rejection.** A sample whose position lies more than ``max_jump_m`` from the last
    accepted one — or whose orientation more than ``max_rotation_jump_rad`` — per link
    period of sample time elapsed since it (``allowance = max_jump · clamp(Δt / T_link, 1,
    max_gap_periods)``, so a few lost samples widen the window a little, a long outage not
    without bound) is rejected and counted (``jump``); the last accepted pose is held.
    Samples that are not newer than the last one seen are rejected as ``stale``; samples with
    wrong shapes, non-finite numbers or a quaternion norm off 1 by more than
    :data:`sides.bus.messages.QUATERNION_NORM_TOLERANCE` as ``invalid`` (if any reach it).
(b) **Rate limit.** The reference actually used (:meth:`HandPoseGuard.reference`) moves
    toward the last accepted pose at most ``max_speed_m_per_s`` in translation (along the
    straight line) and ``max_angular_speed_rad_per_s`` in rotation (``q ← exp(clip(log(q_t ⊗
    q*), ω_max·Δt)) ⊗ q``, the shortest way), each independently, so even accepted steps never
    move the reference faster than the arm may follow.
(c) **Re-acceptance.** Rejected samples that are consistent with one another (each within
    the jump allowance of the previous rejected one) form a candidate run; when
    ``reaccept_after_samples`` consecutive ones have arrived, the latest is accepted
    (``relocated``) and the reference travels there at the limited rate of (b). A sample
    accepted in between (the old location is back) or an inconsistent one (which starts a
    new run) breaks the run; invalid and stale samples are dropped without touching it. So a
    single glitch is ignored, a real relocation (a re-homed world offset, a reset robot) is
    followed after ``reaccept_after_samples`` link periods, never locked out forever.

The first valid sample is accepted as is (there is nothing to compare it with), unless the
guard was given an initial pose (the site's own hand pose at t = 0, when the two worlds
coincide, DESIGN.md §2). The counters (:attr:`HandPoseGuard.counters`) feed the site's timing
``rejected`` (:func:`rejected_counts`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from sides.bus.messages import QUATERNION_NORM_TOLERANCE
from sides.geometry import (
    FloatArray,
    Pose,
    quat_angle_between,
    quat_error,
    quat_exp,
    quat_mul,
    vector_norm,
)
from sides.human.operator import ARMS, Arm

__all__ = [
    "COUNTER_NAMES",
    "REJECTION_NAMES",
    "HandPoseGuard",
    "HandPoseGuardConfig",
    "make_guards",
    "rejected_counts",
]

REJECTION_NAMES: tuple[str, ...] = ("invalid", "stale", "jump")
"""The reasons a sample is rejected (the ``rejected`` counters)."""

COUNTER_NAMES: tuple[str, ...] = ("accepted", "relocated", *REJECTION_NAMES)
"""Every counter of a guard: ``accepted`` (within the allowance), ``relocated`` (accepted
by (c)), and the rejections."""

_POSITION_SIZE = 3
_QUAT_SIZE = 4


class HandPoseGuardConfig(BaseModel):
    """Limits of :class:`HandPoseGuard` (module docstring for the policy)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    link_period_s: float = Field(
        0.02, gt=0, description="Sample period of the hand poses on the link, s (50 Hz, Sec. V-A)."
    )
    max_jump_m: float = Field(
        0.5,
        gt=0,
        description="Largest position change from the last accepted sample per link period, m.",
    )
    max_rotation_jump_rad: float = Field(
        1.0,
        gt=0,
        description="Largest orientation change from the last accepted sample per link period, "
        "rad.",
    )
    max_gap_periods: float = Field(
        5.0,
        ge=1,
        description="The jump allowance grows with the sample time since the last accepted "
        "sample, up to this many link periods.",
    )
    max_speed_m_per_s: float = Field(
        1.0, gt=0, description="Fastest translation of the reference used, m/s."
    )
    max_angular_speed_rad_per_s: float = Field(
        2.0, gt=0, description="Fastest rotation of the reference used, rad/s."
    )
    reaccept_after_samples: int = Field(
        10,
        ge=1,
        description="Consecutive mutually consistent rejected samples after which the latest "
        "is accepted as a relocation (10 = 0.2 s at 50 Hz; 1 turns jump rejection off).",
    )


def _finite_vector(value: Any, size: int) -> FloatArray | None:
    """``value`` as a finite float64 vector of ``size``, or None."""
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if v.shape != (size,) or not np.isfinite(v).all():
        return None
    return v


class HandPoseGuard:
    """Guard of one arm's received hand pose (module docstring for the policy).

    Args:
        config: the limits.
        initial: a pose to start from (accepted, and the reference), or None to accept the
            first valid sample as is.

    Use: :meth:`offer` each received sample (its sample time and pose), :meth:`reference`
    once per control tick for the pose that enters eq. (9).
    """

    def __init__(self, config: HandPoseGuardConfig, initial: Pose | None = None) -> None:
        self.config = config
        self._counters: dict[str, int] = dict.fromkeys(COUNTER_NAMES, 0)
        self._target: Pose | None = initial
        self._target_t_s: float | None = None
        self._output: Pose | None = initial
        self._output_t_s: float | None = None
        self._last_t_s: float | None = None
        self._candidate: Pose | None = None
        self._candidate_t_s = 0.0
        self._candidate_count = 0

    # -- state ---------------------------------------------------------------------------------

    @property
    def target(self) -> Pose | None:
        """The last accepted pose (what the reference moves toward), None before any."""
        return self._target

    @property
    def output(self) -> Pose | None:
        """The rate-limited reference as of the last :meth:`reference` call."""
        return self._output

    @property
    def counters(self) -> dict[str, int]:
        """Every counter (:data:`COUNTER_NAMES`), a copy."""
        return dict(self._counters)

    @property
    def rejected(self) -> dict[str, int]:
        """The rejection counters (:data:`REJECTION_NAMES`), a copy."""
        return {name: self._counters[name] for name in REJECTION_NAMES}

    @property
    def candidate_count(self) -> int:
        """Length of the current run of consistent rejected samples (policy (c))."""
        return self._candidate_count

    # -- samples -------------------------------------------------------------------------------

    def offer(self, t_s: float, position: npt.ArrayLike, quat: npt.ArrayLike) -> bool:
        """Offer a received sample: its sample time (s), position (m) and quaternion (w,x,y,z).

        Returns:
            Whether it became the target (accepted within the allowance, or a relocation).
        """
        p = _finite_vector(position, _POSITION_SIZE)
        q = _finite_vector(quat, _QUAT_SIZE)
        if (
            p is None
            or q is None
            or not math.isfinite(t_s)
            or abs(vector_norm(q) - 1.0) > QUATERNION_NORM_TOLERANCE
        ):
            self._counters["invalid"] += 1
            return False
        if self._last_t_s is not None and t_s <= self._last_t_s:
            self._counters["stale"] += 1
            return False
        self._last_t_s = t_s
        pose = Pose(p, q)

        if self._target is None or self._within(self._target, self._target_t_s, pose, t_s):
            self._accept(pose, t_s)
            self._counters["accepted"] += 1
            return True

        # (c): a run of mutually consistent rejected samples relocates the target
        if self._candidate is not None and self._within(
            self._candidate, self._candidate_t_s, pose, t_s
        ):
            self._candidate_count += 1
        else:
            self._candidate_count = 1
        self._candidate, self._candidate_t_s = pose, t_s
        if self._candidate_count >= self.config.reaccept_after_samples:
            self._accept(pose, t_s)
            self._counters["relocated"] += 1
            return True
        self._counters["jump"] += 1
        return False

    def offer_message(self, t_s: float, pose: Any) -> bool:
        """:meth:`offer` a :class:`sides.bus.messages.Pose` (``position``, ``orientation``)."""
        return self.offer(t_s, pose.position, pose.orientation)

    def _within(self, ref: Pose, ref_t_s: float | None, pose: Pose, t_s: float) -> bool:
        """Whether ``pose`` at ``t_s`` is within the jump allowance of ``ref`` at ``ref_t_s``."""
        c = self.config
        periods = 1.0 if ref_t_s is None else (t_s - ref_t_s) / c.link_period_s
        scale = min(max(periods, 1.0), c.max_gap_periods)
        return bool(
            vector_norm(pose.position - ref.position) <= c.max_jump_m * scale
            and quat_angle_between(ref.quat, pose.quat) <= c.max_rotation_jump_rad * scale
        )

    def _accept(self, pose: Pose, t_s: float) -> None:
        self._target, self._target_t_s = pose, t_s
        self._candidate, self._candidate_count = None, 0
        if self._output is None:
            self._output = pose  # the very first pose: nothing to limit the rate from

    # -- the reference -------------------------------------------------------------------------

    def reference(self, t_s: float) -> Pose | None:
        """The reference at control time ``t_s``: the previous one moved toward the target by
        at most ``max_speed·Δt`` and ``max_angular_speed·Δt`` (Δt since the last call; the
        first call only starts the clock). None before any pose was accepted.
        """
        if self._output is None or self._target is None:
            return None
        dt = 0.0 if self._output_t_s is None else max(t_s - self._output_t_s, 0.0)
        self._output_t_s = t_s if self._output_t_s is None else max(t_s, self._output_t_s)
        if dt > 0.0 and self._output is not self._target:  # (once there, it stays the target)
            self._output = self._limited_step(self._output, self._target, dt)
        return self._output

    def _limited_step(self, current: Pose, target: Pose, dt_s: float) -> Pose:
        """``current`` moved toward ``target`` within the rate limits (``target`` itself when
        both are within them), on plain floats."""
        c = self.config
        tx, ty, tz = target.position.tolist()
        cx, cy, cz = current.position.tolist()
        dx, dy, dz = tx - cx, ty - cy, tz - cz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        max_dist = c.max_speed_m_per_s * dt_s
        q_current = current.quat.tolist()
        rx, ry, rz = quat_error(target.quat.tolist(), q_current)
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        max_angle = c.max_angular_speed_rad_per_s * dt_s
        if dist <= max_dist and angle <= max_angle:
            return target
        position = target.position
        if dist > max_dist:
            k = max_dist / dist
            position = np.array([cx + dx * k, cy + dy * k, cz + dz * k])
        quat = target.quat
        if angle > max_angle:
            k = max_angle / angle
            quat = np.array(quat_mul(quat_exp((rx * k, ry * k, rz * k)), q_current))
        return Pose(position, quat)


def make_guards(
    config: HandPoseGuardConfig, initial: Mapping[Arm, Pose] | None = None
) -> dict[Arm, HandPoseGuard]:
    """One :class:`HandPoseGuard` per arm, optionally starting from the given poses."""
    return {arm: HandPoseGuard(config, (initial or {}).get(arm)) for arm in ARMS}


def rejected_counts(
    guards: Mapping[Arm, HandPoseGuard], prefix: str = "hand_pose"
) -> dict[str, int]:
    """The guards' rejections for the site's timing ``rejected``: ``{prefix.arm.reason: n}``
    (:data:`REJECTION_NAMES`), plus ``prefix.arm.relocated``."""
    out: dict[str, int] = {}
    for arm, guard in guards.items():
        counters = guard.counters
        for name in (*REJECTION_NAMES, "relocated"):
            out[f"{prefix}.{arm}.{name}"] = counters[name]
    return out
