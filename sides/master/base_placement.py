"""Where the mobile base should stand: the geometric solution of Fig. 4 (paper Sec. IV).

The base is placed so that the smaller manipulability of the two arms is as large
as it can be. For the arms' kinematics that is when both handles lie on circles of
radius r_opt around their shoulders (the first, vertical joints), with the first
joints at equal angles (the furthest from their limits). The configuration is then
symmetric, and in the horizontal plane (handles projected on it):

    d   = x_R − x_L                 the line between the handles, |d| its length,
    ê   = d / |d|                   the platform's lateral axis (parallel to d),
    n̂   ⊥ ê                         the platform's forward axis (toward the handles),
    m   = (x_L + x_R) / 2           the midpoint; the platform centre lies on the
                                    perpendicular bisector of the handles: c = m − s n̂.

The shoulders sit at ± d_P/2 along ê on the line that is n_P in front of the
centre (n_P: distance of the platform centre from the line between the first
joints; d_P: distance between the first joints). The right shoulder is then at
m + (d_P/2) ê − (s − n_P) n̂, and the right handle at m + (|d|/2) ê, so the handle
is on its circle when

    ((|d| − d_P)/2)² + (s − n_P)² = r_opt²,
    s = n_P + h,   h = √(r_opt² − ((|d| − d_P)/2)²),

and the left side follows by symmetry. The base pose is (c, yaw of n̂).

Special cases (each reported in :class:`BasePlacement.case`):

- ``coincident``: |d| below ``min_separation_m``: ê is undefined; the current
  lateral axis of the base is kept, and h is as in the nominal case (with |d| = 0 both
  handles are on their r_opt circles when d_P/2 ≤ r_opt; h = 0 otherwise).
- ``too_far``: (|d| − d_P)/2 > r_opt — the handles are further apart than both
  circles allow; h = 0 puts the shoulders on the handles' line, as near as they get.
- ``too_close``: (d_P − |d|)/2 > r_opt — handles closer than the shoulders allow
  (crossed in front of the operator); h = 0 as well.
- ``nominal`` otherwise (handles closer than d_P but within reach are nominal).

The normal is n̂ = ê rotated by +90° about z (z up): the right handle must be on the
base's right, so the handles alone fix the heading; the current heading only gives the
lateral axis when the handles coincide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from sides.geometry import wrap_angle
from sides.master.device import MhiModel
from sides.master.workspace import r_opt

PlacementCase = Literal["nominal", "coincident", "too_far", "too_close"]


@dataclass(frozen=True)
class PlacementGeometry:
    """The quantities of Fig. 4 for one device (from the device model).

    Attributes:
        d_p_m: distance d_P between the two first (shoulder) joints.
        n_p_m: distance n_P of the platform centre behind the line through the first
            joints (positive: the shoulders are in front of the centre).
        r_opt_m: radius r_opt of the circle of best manipulability around a shoulder.
        min_separation_m: below this handle distance the line between them has no
            direction.
    """

    d_p_m: float
    n_p_m: float
    r_opt_m: float
    min_separation_m: float = 1e-3


class BasePlacement(NamedTuple):
    """A base pose (x, y, yaw) in the world frame and which case of Fig. 4 produced it.

    Immutable; a named tuple rather than a frozen dataclass because the 1 kHz loop makes
    one per tick (a frozen dataclass's constructor sets each field through
    ``object.__setattr__``, several times the cost).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    case: PlacementCase

    def as_array(self) -> np.ndarray:
        """(x, y, yaw)."""
        return np.array([self.x_m, self.y_m, self.yaw_rad])


def optimal_base_pose(
    x_left: Sequence[float] | np.ndarray,
    x_right: Sequence[float] | np.ndarray,
    geometry: PlacementGeometry,
    current_yaw_rad: float,
) -> BasePlacement:
    """The geometric solution of Fig. 4 for handles at ``x_left`` and ``x_right`` (world).

    Closed form (module docstring), on plain floats: it is cheap enough to be evaluated
    every 1 ms tick for the handles' current targets.

    Args:
        x_left: left handle position (x, y[, z]); only x and y are used.
        x_right: right handle position.
        geometry: d_P, n_P, r_opt of the device.
        current_yaw_rad: the base's heading now (chooses the normal, and the lateral axis
            when the handles coincide).
    """
    xl_x, xl_y = float(x_left[0]), float(x_left[1])
    xr_x, xr_y = float(x_right[0]), float(x_right[1])
    d_x, d_y = xr_x - xl_x, xr_y - xl_y
    dist = math.hypot(d_x, d_y)
    case: PlacementCase
    if dist < geometry.min_separation_m:
        case = "coincident"
        e_x, e_y = math.sin(current_yaw_rad), -math.cos(current_yaw_rad)  # base's right
    else:
        e_x, e_y = d_x / dist, d_y / dist
        case = "nominal"
    # ê points from the left handle to the right one, i.e. to the base's right; the
    # forward axis is ê turned by +90° about z.
    n_x, n_y = -e_y, e_x
    half_gap = (dist - geometry.d_p_m) / 2.0
    if case == "nominal" and abs(half_gap) > geometry.r_opt_m:
        case = "too_far" if half_gap > 0 else "too_close"
    # h = 0 in the too_far / too_close cases (the radicand is negative there); a coincident
    # pair keeps the nominal h, so the target does not jump as |d| crosses min_separation.
    h = math.sqrt(max(geometry.r_opt_m**2 - half_gap**2, 0.0))
    behind = geometry.n_p_m + h
    return BasePlacement(
        x_m=(xl_x + xr_x) / 2.0 - behind * n_x,
        y_m=(xl_y + xr_y) / 2.0 - behind * n_y,
        yaw_rad=math.atan2(n_y, n_x),
        case=case,
    )


@dataclass(frozen=True)
class BaseLimits:
    """Limits of the omnidirectional base (from the device model / its config).

    Attributes:
        max_speed_m_s: translational speed limit.
        max_accel_m_s2: translational acceleration limit.
        max_yaw_rate_rad_s: rotational speed limit.
        max_yaw_accel_rad_s2: rotational acceleration limit.
    """

    max_speed_m_s: float
    max_accel_m_s2: float
    max_yaw_rate_rad_s: float
    max_yaw_accel_rad_s2: float


@dataclass(frozen=True)
class BaseGains:
    """PD gains of the base controller: v_cmd = kp·e − kd·v (per planar axis and yaw)."""

    kp_per_s: float
    kd: float
    kp_yaw_per_s: float
    kd_yaw: float


class BaseController:
    """PD control of the base toward the placement, within speed and acceleration limits.

    It outputs a velocity command (the base joints are velocity-servoed): with the
    pose error e = target − pose (yaw wrapped to (−π, π]) and the target's own
    velocity v_t (feed-forward: a walking operator moves the target at a steady
    speed, which a PD alone would follow with a lag of v_t/kp),

        v* = v_t + kp e − kd v,    then |v*| ≤ v_max (the translation as a vector),
        v_cmd = v + clip(v* − v, ±a_max h)   (the acceleration limit over the step h).
    """

    def __init__(self, gains: BaseGains, limits: BaseLimits) -> None:
        self.gains = gains
        self.limits = limits
        self._v: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the last command (x, y, yaw)

    def reset(self) -> None:
        """Forget the last command (standing still)."""
        self._v = (0.0, 0.0, 0.0)

    def command(
        self,
        pose: Sequence[float] | np.ndarray,
        velocity: Sequence[float] | np.ndarray,
        target: Sequence[float] | np.ndarray,
        h_s: float,
        target_velocity: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """Velocity command (vx, vy, yaw rate) for the next step of length ``h_s``."""

        def floats(v: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
            x, y, z = np.asarray(v, dtype=float).tolist()
            return x, y, z

        ff = None if target_velocity is None else floats(target_velocity)
        return np.array(self.command_tuple(floats(pose), floats(velocity), floats(target), h_s, ff))

    def command_tuple(
        self,
        pose: Sequence[float],
        velocity: Sequence[float],
        target: Sequence[float],
        h_s: float,
        target_velocity: Sequence[float] | None = None,
    ) -> tuple[float, float, float]:
        """:meth:`command` on floats (the 1 kHz loop: no arrays in or out)."""
        g, lim = self.gains, self.limits
        x, y, yaw = pose
        vx, vy, vyaw = velocity
        tx, ty, tyaw = target
        fx, fy, fyaw = (0.0, 0.0, 0.0) if target_velocity is None else target_velocity
        want_x = fx + g.kp_per_s * (tx - x) - g.kd * vx
        want_y = fy + g.kp_per_s * (ty - y) - g.kd * vy
        want_yaw = fyaw + g.kp_yaw_per_s * wrap_angle(tyaw - yaw) - g.kd_yaw * vyaw
        speed = math.hypot(want_x, want_y)
        if speed > lim.max_speed_m_s:
            want_x *= lim.max_speed_m_s / speed
            want_y *= lim.max_speed_m_s / speed
        want_yaw = min(max(want_yaw, -lim.max_yaw_rate_rad_s), lim.max_yaw_rate_rad_s)
        last_x, last_y, last_yaw = self._v
        dv_x, dv_y, dv_yaw = want_x - last_x, want_y - last_y, want_yaw - last_yaw
        step = math.hypot(dv_x, dv_y)
        max_dv = lim.max_accel_m_s2 * h_s
        if step > max_dv:
            dv_x *= max_dv / step
            dv_y *= max_dv / step
        max_dyaw = lim.max_yaw_accel_rad_s2 * h_s
        dv_yaw = min(max(dv_yaw, -max_dyaw), max_dyaw)
        self._v = (last_x + dv_x, last_y + dv_y, last_yaw + dv_yaw)
        return self._v


def geometry_of(model: MhiModel) -> PlacementGeometry:
    """d_P, n_P and r_opt of Fig. 4 read from the device model.

    d_P and n_P come from the shoulder sites in the base frame; r_opt is the radius of
    best translational manipulability of the arm (:func:`sides.master.workspace.r_opt`),
    the same for both arms (they mirror each other).
    """
    return PlacementGeometry(
        d_p_m=model.shoulder_spacing_m,
        n_p_m=model.shoulder_offset_m,
        r_opt_m=r_opt(model, "right"),
    )
