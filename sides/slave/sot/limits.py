"""Joint limits: a velocity-damper box clamp applied to the solution of the stack.

Mechanism ("velocity-damper clamp", after Faverjon and Tournassoud's velocity dampers). With
q the joint position, [q_min, q_max] its range, q̇_max its speed limit, Δt the control period
and κ ∈ (0, 1] the fraction of the remaining range that one period may cover, the velocity of
every degree of freedom is clamped, after the hierarchy is solved, into::

    q̇_lo = max(−q̇_max, κ (q_min − q) / Δt),   q̇_hi = min(q̇_max, κ (q_max − q) / Δt),
    q̇ ← min(max(q̇, q̇_lo), q̇_hi).

A step q ← q + Δt q̇ then moves at most the fraction κ of the way to a limit, so an explicit
Euler integration never leaves [q_min, q_max]. Outside the range (only if started there) the
two bounds may cross; the result is then q̇_hi. Unlimited degrees of freedom (the free-flyer)
carry ±inf and are never clamped.

Effect on priorities: none while no bound is reached (then q̇ is the hierarchy's exactly). When
a joint is clamped, its velocity differs from what the hierarchy asked, and every task that
uses that joint, the top ones included, sees the difference: the clamp is a safety net that
ranks above the whole stack, not a task inside it. Keep κ small enough and the ranges wide
enough that the nominal motion (feet, CoM) does not reach it; a joint driven to its bound by a
low task (e.g. the posture) only costs that task's accuracy if the higher tasks do not use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray

DEFAULT_RANGE_FRACTION: float = 0.5
"""κ: the fraction of the distance to a position limit one control period may cover."""


@dataclass(frozen=True)
class JointLimits:
    """Position and velocity limits of the n degrees of freedom, and the clamp's Δt and κ.

    Attributes:
        q_min: lower position limits (n,) [rad or m], −inf where unlimited.
        q_max: upper position limits (n,) [rad or m], +inf where unlimited.
        qdot_max: speed limits (n,) [rad/s or m/s], > 0, +inf where unlimited.
        dt_s: the control period Δt [s].
        range_fraction: κ ∈ (0, 1].
    """

    q_min: FloatArray
    q_max: FloatArray
    qdot_max: FloatArray
    dt_s: float
    range_fraction: float = DEFAULT_RANGE_FRACTION
    n_dof: int = field(init=False)

    def __post_init__(self) -> None:
        """Convert to float arrays and check shapes and signs."""
        lo = np.array(self.q_min, dtype=np.float64).reshape(-1)
        hi = np.array(self.q_max, dtype=np.float64).reshape(-1)
        vmax = np.array(self.qdot_max, dtype=np.float64).reshape(-1)
        if not lo.shape == hi.shape == vmax.shape:
            raise DimensionError("JointLimits: q_min, q_max and qdot_max differ in length")
        if np.any(lo >= hi) or np.any(vmax <= 0.0) or np.any(np.isnan(vmax)):
            raise ValueError("JointLimits: need q_min < q_max and qdot_max > 0")
        if not (self.dt_s > 0.0 and 0.0 < self.range_fraction <= 1.0):
            raise ValueError("JointLimits: need dt_s > 0 and range_fraction in (0, 1]")
        object.__setattr__(self, "q_min", lo)
        object.__setattr__(self, "q_max", hi)
        object.__setattr__(self, "qdot_max", vmax)
        object.__setattr__(self, "n_dof", lo.size)

    @classmethod
    def unlimited(cls, n_dof: int, dt_s: float) -> JointLimits:
        """No bound on any of the ``n_dof`` degrees of freedom."""
        inf = np.full(n_dof, np.inf)
        return cls(-inf, inf, inf, dt_s)

    def velocity_bounds(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(q̇_lo, q̇_hi) at the position ``q`` (n,) [rad/s or m/s]."""
        pos = np.asarray(q, dtype=np.float64).reshape(-1)
        if pos.shape != (self.n_dof,):
            raise DimensionError(
                f"JointLimits: position of shape {pos.shape}, expected ({self.n_dof},)"
            )
        rate = self.range_fraction / self.dt_s
        with np.errstate(invalid="ignore"):
            lo = np.maximum(-self.qdot_max, rate * (self.q_min - pos))
            hi = np.minimum(self.qdot_max, rate * (self.q_max - pos))
        return lo, hi

    def clamp(self, qdot: ArrayLike, q: ArrayLike) -> FloatArray:
        """q̇ clamped into [q̇_lo, q̇_hi] at ``q`` (the upper bound wins if they cross)."""
        lo, hi = self.velocity_bounds(q)
        return np.minimum(np.maximum(np.asarray(qdot, dtype=np.float64), lo), hi)
