"""The swing foot's trajectory between two footprints (paper Sec. III-C: the pattern
generator's feet trajectories, tracked by the top task e_walk).

Over the single-support phase of duration T_s, with s = (t − t₀)/T_s ∈ [0, 1], the foot goes
from its lift-off footprint (x₀, y₀, ψ₀) to its landing footprint (x₁, y₁, ψ₁) along

    σ(s) = 10 s³ − 15 s⁴ + 6 s⁵              (minimum jerk: σ, σ', σ'' zero at both ends)
    (x, y, ψ)(s) = (x₀, y₀, ψ₀) + σ(s) (Δx, Δy, Δψ)       (ψ wrapped the short way)
    z(s) = h · 64 s³ (1 − s)³                (height profile: peak h at s = ½; z, ż, z̈ zero
                                              at lift-off and touch-down)

so that it leaves and touches the floor flat and at rest, with no velocity or acceleration
jump for the stiff servos. h is ``step_height_m``. During double support the foot stays on
its footprint.
"""

from __future__ import annotations

import numpy as np

from sides.geometry import wrap_angle
from sides.slave.walking.footsteps import Footprint

HEIGHT_PEAK_FACTOR: float = 64.0
"""1 / (½³ · ½³): makes s³(1 − s)³ peak at 1 for s = ½."""


def min_jerk(s: float) -> tuple[float, float]:
    """σ(s) and dσ/ds of the minimum-jerk blend, s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


def height_profile(s: float) -> tuple[float, float]:
    """(z, dz/ds) of the unit height profile 64 s³(1 − s)³, s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    z = HEIGHT_PEAK_FACTOR * s**3 * (1.0 - s) ** 3
    dz = HEIGHT_PEAK_FACTOR * 3.0 * s * s * (1.0 - s) ** 2 * (1.0 - 2.0 * s)
    return z, dz


def swing_pose(
    start: Footprint,
    end: Footprint,
    t_s: float,
    t_lift_s: float,
    single_support_s: float,
    step_height_m: float,
    sole_height_m: float = 0.0,
) -> tuple[np.ndarray, float, np.ndarray, float]:
    """The swing foot at ``t_s``: (position (3,) m, yaw rad, linear velocity (3,) m/s,
    yaw rate rad/s), lifting off ``start`` at ``t_lift_s`` and landing on ``end`` after
    ``single_support_s``. ``sole_height_m`` is the sole site's height when the foot is flat
    on the floor."""
    if single_support_s <= 0.0:
        raise ValueError(f"swing_pose: single_support_s must be > 0, got {single_support_s}")
    s = (t_s - t_lift_s) / single_support_s
    sigma, dsigma = min_jerk(s)
    z, dz = height_profile(s)
    rate = 1.0 / single_support_s if 0.0 <= s <= 1.0 else 0.0
    dx, dy = end.x_m - start.x_m, end.y_m - start.y_m
    dyaw = wrap_angle(end.yaw_rad - start.yaw_rad)
    position = np.array(
        [start.x_m + sigma * dx, start.y_m + sigma * dy, sole_height_m + step_height_m * z]
    )
    velocity = rate * np.array([dsigma * dx, dsigma * dy, step_height_m * dz])
    yaw = wrap_angle(start.yaw_rad + sigma * dyaw)
    return position, yaw, velocity, rate * dsigma * dyaw
