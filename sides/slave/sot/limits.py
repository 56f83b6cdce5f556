"""Joint limits: velocity dampers, kept as the top-priority level of the stack.

Position bounds ("velocity dampers", after Faverjon and Tournassoud). With q the joint
position, [q_min, q_max] its range, Δt the control period and κ ∈ (0, 1] the fraction of the
remaining range that one period may cover, every degree of freedom must keep its velocity
within::

    q̇_lo = κ (q_min − q) / Δt,   q̇_hi = κ (q_max − q) / Δt.

A step q ← q + Δt q̇ then moves at most the fraction κ of the way to a limit, so an explicit
Euler integration never leaves [q_min, q_max]. Outside the range (only if started there) the
two bounds may cross; q̇_hi then wins. Unlimited degrees of freedom (the free-flyer) carry
±inf and are never bound.

Speed limits q̇_max: by scaling each task, top down ("saturation in the null space", after
Flacco, De Luca and Khatib, IEEE T-RO 31(3), 2015). Each level's increment Δ_i of eq. (3)
carries a scale s_i ∈ [0, 1] (the solvers' ``scale``: q̇_i = q̇_{i−1} + s_i Δ_i, the projector
P_i unscaled, so that what a scaled task leaves undone no lower task does in its place).
Going down the levels, the first whose increment takes some |q̇_j| beyond q̇_max,j gets the
largest s_i that keeps q̇_{i−1} + s_i Δ_i within the speeds (a ratio test), and the stack is
solved again with it (the levels below see the new q̇_i). The higher tasks keep their full
velocity while a lower one that asks too much (a gripper opening at 9 rad/s, a hand near the
arm's singularity) is slowed, in its own direction, and cannot disturb the ones above.
Clamping a joint at its speed limit instead would impose that speed on it above every task;
scaling the whole q̇ would slow the feet and the balance with the hand.

Mechanism ("clamping loop", Baerlocher and Boulic, "An inverse kinematics architecture
enforcing an arbitrary number of strict priority levels", The Visual Computer 20, 2004). The
bounds are inequalities; the hierarchy of eq. (3) solves equalities. :func:`clamping_loop`
solves the hierarchy, finds the degrees of freedom whose velocity leaves its bounds, fixes
each of them at the bound it crossed as an equality *above every task* (the set C, the
solver's ``clamp_mask`` / ``clamp_qdot``: rows q̇_j = v_j, j ∈ C, solved exactly with the
weighted pseudo-inverse, their null-space projector starting the recursion; v_j is the bound
within the speed limit), and solves again (each solve scaled as above), until no bound is
crossed (at most ``max_iterations`` solves; a degree of freedom once
fixed stays fixed within the cycle). Every task is then solved with what the limits leave it,
in order: a task that can do without the clamped joints stays exact, the feet and the CoM
before the hands, and only the tasks that needed the lost motion degrade, lowest first. The
result is finally clipped into the bounds (a no-op when the loop converged), so the limits
hold in every case.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray

DEFAULT_RANGE_FRACTION: float = 0.5
"""κ: the fraction of the distance to a position limit one control period may cover."""

DEFAULT_MAX_ITERATIONS: int = 16
"""Most solves of one :func:`clamping_loop` (each may fix several degrees of freedom or
rescale one level)."""

BOUND_TOLERANCE: float = 1e-9
"""A velocity beyond its bound by more than this [rad/s or m/s] is clamped."""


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

    def position_bounds(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The dampers' (q̇_lo, q̇_hi) at the position ``q`` (n,) [rad/s or m/s]."""
        pos = np.asarray(q, dtype=np.float64).reshape(-1)
        if pos.shape != (self.n_dof,):
            raise DimensionError(
                f"JointLimits: position of shape {pos.shape}, expected ({self.n_dof},)"
            )
        rate = self.range_fraction / self.dt_s
        with np.errstate(invalid="ignore"):
            return rate * (self.q_min - pos), rate * (self.q_max - pos)

    def velocity_bounds(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(q̇_lo, q̇_hi) at the position ``q`` (n,) [rad/s or m/s]: the dampers and the
        speeds together (the box every velocity of the stack ends up in)."""
        lo, hi = self.position_bounds(q)
        return np.maximum(-self.qdot_max, lo), np.minimum(self.qdot_max, hi)


@dataclass
class ClampResult:
    """What one :func:`clamping_loop` did.

    Attributes:
        qdot: the velocity within the bounds (n,).
        clamped: the mask of the degrees of freedom fixed at a bound (n,) bool.
        solves: how many hierarchy solves it took (1 when no bound was reached).
        converged: False if ``max_iterations`` solves still crossed a bound (then ``qdot`` is
            the last solution clipped, and the priorities below the limits are approximate).
        level_scales: s_i ≤ 1 per level, what the speed limits left of each task's velocity.
    """

    qdot: FloatArray
    clamped: np.ndarray
    solves: int
    converged: bool
    level_scales: FloatArray


def first_too_fast(parts: FloatArray, qdot_max: FloatArray) -> tuple[int, float] | None:
    """(level i, factor r < 1) for the first level whose increment takes q̇ beyond the speeds,
    r the largest with q̇_{i−1} + r Δ_i within ±q̇_max (a ratio test); None if no level does.
    ``parts`` = [q̇_0, Δ_1, …, Δ_L] (n, L + 1).

    The partial sums q̇_i = q̇_0 + Δ_1 + … + Δ_i are one running sum over the columns
    (``np.cumsum`` adds them in that order: the same bits as the sum level by level), tested
    against the speeds all at once."""
    partial = np.cumsum(parts, axis=1)
    within = np.abs(partial[:, 1:]) <= (qdot_max + BOUND_TOLERANCE)[:, None]
    ok = within.all(axis=0)
    if ok.all():
        return None
    i = int(np.argmin(ok))  # the first level that leaves the speeds
    qdot = partial[:, i]
    step = parts[:, i + 1]
    moving = step != 0.0  # the ratio of a joint the level does not move is +∞: left out
    room = np.where(step > 0.0, qdot_max - qdot, -qdot_max - qdot)
    ratio = float((room[moving] / step[moving]).min()) if moving.any() else math.inf
    return i, min(max(ratio, 0.0), 1.0)


SolveClamped = Callable[[FloatArray, FloatArray, FloatArray, bool], FloatArray]
"""``solve(mask, target, scales, same_clamps) -> parts``: the hierarchy with the rows
q̇_j = target_j (mask_j = 1) above every task and the levels' increments scaled by ``scales``,
as its parts [q̇_0, Δ_1, …, Δ_L] (n, L + 1) (module docstring). ``same_clamps`` is True when
only the scales changed since the loop's previous solve: the clamped level, every projector
and every filter are then those of that solve, and a solver may reuse them (the generated
one re-applies its factorization: :meth:`.solvers.Solver.apply`)."""


def clamping_loop(
    solve: SolveClamped,
    limits: JointLimits,
    position: ArrayLike,
    n_levels: int,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
) -> ClampResult:
    """The hierarchy's q̇ with the position limits as its top-priority level, scaled into the
    speed limits (module docstring).

    Args:
        solve: the hierarchy with a clamped set (see :data:`SolveClamped`); the arrays it
            gets are the loop's own, valid during the call.
        limits: the bounds.
        position: the degrees of freedom's positions (n,).
        n_levels: L, the number of levels of the hierarchy.
        max_iterations: the most solves (clampings and rescalings together).

    Returns:
        The :class:`ClampResult`.
    """
    if max_iterations < 1:
        raise ValueError(f"clamping_loop: max_iterations must be ≥ 1, got {max_iterations}")
    lo, hi = limits.position_bounds(position)
    vmax = limits.qdot_max
    mask = np.zeros(limits.n_dof)
    target = np.zeros(limits.n_dof)
    scales = np.ones(n_levels)
    parts = np.zeros((limits.n_dof, n_levels + 1))
    converged = False
    solves = 0
    same_clamps = False
    while solves < max_iterations:
        parts = solve(mask, target, scales, same_clamps)
        solves += 1
        too_fast = first_too_fast(parts, vmax)
        if too_fast is not None:
            level, factor = too_fast
            scales[level] *= factor
            same_clamps = True
            continue
        qdot = parts.sum(axis=1)
        free = mask == 0.0
        above = free & (qdot > hi + BOUND_TOLERANCE)
        below = free & (qdot < lo - BOUND_TOLERANCE) & ~above
        if not (above.any() or below.any()):
            converged = True
            break
        target[above] = np.minimum(hi[above], vmax[above])
        target[below] = np.maximum(lo[below], -vmax[below])
        mask[above | below] = 1.0  # the scales only decrease: no ping-pong
        same_clamps = False
    qdot = parts.sum(axis=1)
    # A no-op when the loop converged (inside the range; outside it, the speed wins).
    qdot = np.clip(np.minimum(np.maximum(qdot, lo), hi), -vmax, vmax)
    return ClampResult(qdot, mask > 0.0, solves, converged, scales)
