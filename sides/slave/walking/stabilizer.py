"""Balance stabilizer: an (x, y) offset of the CoM reference that keeps the ZMP at its reference.

The robot is stiff and position controlled, so its CoM c follows the commanded CoM
c_ref + Δc closely. A person pushes and pulls its hands, and those wrenches move the ZMP.
This module gives the offset Δc (and its rate, for velocity feed-forward in the CoM task)
that keeps the ZMP measured by the ankle force sensors at the reference p_ref. The reference
is the support polygon's centre while standing, and the pattern generator's ZMP later.

Model: the cart-table with external wrenches
============================================
This is the cart-table of Kajita et al., *Introduction to Humanoid Robotics* (Springer 2014,
Sec. 3.4), with the hand forces of Harada et al., "ZMP analysis for arm/leg coordination"
(IROS 2003). Take mass m, gravity g, CoM c at the constant height z_c and ground z = 0.
Wrenches (f_i, τ_i) act at the world points r_i, with τ_i taken about r_i. Angular momentum
about the CoM is neglected. The ZMP p is the ground point where the moment of the ground
reaction has no horizontal part, so the moment balance about p reads

    (c − p) × (−m g ẑ) + Σ_i [(r_i − p) × f_i + τ_i] = (c − p) × m c̈ .

Its y and x rows are

    p_x (m g − F_z) = m g c_x − m z_c c̈_x + Σ_i (r_iz f_ix − r_ix f_iz + τ_iy)
    p_y (m g − F_z) = m g c_y − m z_c c̈_y + Σ_i (r_iz f_iy − r_iy f_iz − τ_ix)

with F_z = Σ_i f_iz. Call M = Σ_i [(r_i − p_ref) × f_i + τ_i] the hands' moment about
p_ref = (p_ref,x, p_ref,y, 0). The static CoM that puts the ZMP at p_ref is then
c = p_ref + Δc_ff, with

    Δc_ff,x = −M_y / (m g) = −Σ_i [r_iz f_ix − (r_ix − p_ref,x) f_iz + τ_iy] / (m g)
    Δc_ff,y = +M_x / (m g) = −Σ_i [r_iz f_iy − (r_iy − p_ref,y) f_iz − τ_ix] / (m g)

(:func:`wrench_com_offset`). Check: pulling the hands forward (f_x > 0 at r_z > 0) tips the
robot forward and moves the ZMP forward, so the CoM must move back: Δc_ff,x < 0. Without
compensation the ZMP moves by s = −Δc_ff (when F_z = 0).

The two terms, per axis
=======================
The offset is Δc = clip(Δc_f + Δc_I, ±max_offset_m).

1. **Feed-forward** Δc_f is Δc_ff of the measured wrenches passed through a critically damped
   low-pass. It is two identical first-order stages in series, each with time constant
   T = ``wrench_filter_time_s``:

       T ẏ₁ = Δc_ff − y₁,   T ẏ₂ = y₁ − y₂,   Δc_f = y₂.

   Each stage uses the exact exponential discretization y ← y + β (u − y), β = 1 − e^(−dt/T),
   with its input held over dt. The filter must be second order. The cart-table gives
   p = c − c̈/ω² + s with ω² = g / z_c, and a first-order filter makes the CoM velocity jump
   when the wrench steps. In discrete time that acceleration impulse moves the ZMP by about
   Δc_ff / (T dt ω²), tens of times the wrench's own shift. The cascade keeps ċ continuous.
   For a step wrench its peak ZMP excursion is

       max |p − p_ref| = |s| (1 + z_c / (g T²)),

   reached as the CoM starts to move. The CoM has to be accelerated back, which pushes the
   ZMP forward first: the cart-table is non-minimum phase. The default T = 0.6 s gives
   1.23 |s| at z_c = 0.81 m.

2. **ZMP integral feedback** Δc_I acts on what the model does not explain. That is the measured
   ZMP, minus the reference, minus the ZMP that the model predicts from the measured wrenches
   and the feed-forward's own motion:

       e   = p − p_ref − p̂_ff,   p̂_ff = Δc_f − Δc_ff − Δc̈_f / ω²,
       τ_f ė_f = e − e_f,   Δċ_I = −k e_f,

   with τ_f = ``zmp_filter_time_s``, k = ``zmp_integral_gain_per_s``, and
   Δc̈_f = (Δc_ff − 2 y₁ + y₂) / T² the cascade's acceleration. p̂_ff is zero in steady state.
   With a constant reference and no wrench, e_f = p_f − p_ref: this is the low-passed ZMP
   error of the plain ZMP integral. Taking p̂_ff out means the integral no longer fights the
   feed-forward's (unavoidable) transient. Otherwise it would add k·2T·|s| of overshoot to
   every measured push, and push the offset into its limit. The ZMP measured now comes from
   the CoM commanded at the previous call, so p̂_ff uses the filter state of that call. The
   wrench moment of this call is used, because a wrench moves the ZMP at once.

Stability (the integral loop)
=============================
When the model is right, p̂_ff cancels the feed-forward and the measured wrenches. What is
left is p = c − c̈/ω² + δ, with c = c_ref + Δc_I and δ an unmeasured ZMP disturbance. The
loop is τ_f ṗ_f = p − p_f, ċ = −k (p_f − p_ref), written here for a constant reference
(e_f = p_f − p_ref). Then c̈ = −k ṗ_f = −k (p − p_f) / τ_f, so

    p (1 − a) = c − a p_f + δ,   a = k / (τ_f ω²) = k z_c / (τ_f g).

Eliminating p gives ṗ_f = (c + δ − p_f) / ((1 − a) τ_f). The characteristic polynomial is

    s² + s / ((1 − a) τ_f) + k / ((1 − a) τ_f),

which is Hurwitz iff a < 1, that is k < τ_f g / z_c (for k > 0). If a > 1, both
coefficients are negative. In steady state ṗ_f = 0 = ċ, so p_f = p_ref: a constant δ is
rejected. A step in δ moves the ZMP at once by δ / (1 − a), so a should stay well below 1.
The defaults (k = 0.5 1/s, τ_f = 0.1 s, z_c = 0.81 m) give a = 0.41.
:class:`BalanceStabilizer` raises ValueError for k ≥ τ_f g / z_c.

Limit and anti-windup
=====================
Each axis of Δc is clipped to ±``max_offset_m``. The integral is not let grow past the value
that puts the sum at the limit: if Δc_f + Δc_I would exceed +max_offset_m and the increment is
positive, Δc_I ← max(Δc_I, max_offset_m − Δc_f), and likewise for the lower limit. So when the
disturbance goes away the offset leaves the limit at once. The clip is a last resort. If the
limit is reached at speed, the commanded CoM stops abruptly, and on the real robot that is a
ZMP transient.

The feed-forward in the plan
============================
With a pattern generator, the lean Δc_f can be the generator's instead of an offset on its
CoM (``plan_feedforward``; Harada et al., "Real-time planning of humanoid robot's gait for
force-controlled manipulation", IEEE/ASME Trans. Mechatronics 12(1), 2007, plan the gait with
the hand force so). The generator then plans its cart-table ZMP at p_ref + Δc_f (the wrench
moves the robot's ZMP by s ≈ −Δc_f, so the feet still see p_ref), and its CoM carries the
lean: the stiff robot's CoM follows the plan, not the plan plus a lean the plan does not
know. :attr:`BalanceStabilizer.plan_lean_m` is clip(Δc_f, ±max_offset_m), for the generator;
the offset is then what is left of the clipped sum, clip(Δc_f + Δc_I) − clip(Δc_f): the
integral alone while neither is at the limit. The total CoM target (plan plus offset) is the
same as with the lean in the offset, up to how closely the generator's CoM follows its shifted
reference, which the integral takes up.

No ZMP
======
The measured ZMP may be NaN or infinite, or None: a lifted foot, no load. Then the integral and
its filter hold their values. The feed-forward keeps following the wrenches, and the call
still returns the offset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import FloatArray, cross3

XY_DIM: int = 2
"""The stabilizer works on the horizontal axes x, y."""
SPACE_DIM: int = 3
"""Points, forces and torques are 3-vectors (world frame, z up)."""
X, Y, Z = 0, 1, 2
"""Axis indices."""
STANDARD_GRAVITY_M_S2: float = 9.81
"""Default g [m/s²]."""


class StabilizerConfig(BaseModel):
    """Gains and limits of :class:`BalanceStabilizer` (see the module for the math)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    enabled: bool = Field(True, description="When False, the offset is zero.")
    wrench_filter_time_s: float = Field(
        0.6,
        gt=0,
        description=(
            "T [s] of each of the two first-order stages of the critically damped feed-forward "
            "filter. For a step wrench the ZMP peaks at (1 + z_c / (g T²)) times its "
            "uncompensated shift."
        ),
    )
    zmp_filter_time_s: float = Field(
        0.1, gt=0, description="τ_f [s]: first-order low-pass of the ZMP error."
    )
    zmp_integral_gain_per_s: float = Field(
        0.5,
        ge=0,
        description="k [1/s] of Δċ_I = −k e_f; it must be below τ_f g / z_c (stability).",
    )
    max_offset_m: float = Field(
        0.07, gt=0, description="Limit of each axis of the total CoM offset [m]."
    )


DEFAULT_CONFIG = StabilizerConfig()
"""The default gains and limits (frozen, so it can be shared)."""


def _vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` as a float64 array of shape (size,), all finite; ValueError naming ``name``."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}") from error
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def check_positive(value: float, name: str) -> float:
    """``value`` as a float if it is finite and > 0; ValueError naming ``name`` otherwise."""
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from error
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


@dataclass(frozen=True)
class HandWrench:
    """A wrench applied **to the robot** at a point, all in the world frame (z up).

    The arrays are validated and stored as read-only float64 copies.

    Attributes:
        point_m: r (3,) [m], where the force acts (e.g. the grasp site).
        force_N: f (3,) [N], the force on the robot.
        torque_Nm: τ (3,) [N·m], the torque about ``point_m``.
    """

    point_m: FloatArray
    force_N: FloatArray
    torque_Nm: FloatArray

    def __post_init__(self) -> None:
        """Check that each field is 3 finite numbers and freeze a copy of it."""
        for name in ("point_m", "force_N", "torque_Nm"):
            array = _vector(getattr(self, name), SPACE_DIM, f"HandWrench.{name}")
            array.flags.writeable = False
            object.__setattr__(self, name, array)


def _checked_wrenches(wrenches: Sequence[HandWrench]) -> Sequence[HandWrench]:
    """``wrenches`` if it is a sequence of :class:`HandWrench`; TypeError otherwise."""
    if isinstance(wrenches, HandWrench) or not isinstance(wrenches, Sequence):
        raise TypeError(f"wrenches must be a sequence of HandWrench, got {type(wrenches)!r}")
    for index, wrench in enumerate(wrenches):
        if not isinstance(wrench, HandWrench):
            raise TypeError(f"wrenches[{index}] must be a HandWrench, got {type(wrench)!r}")
    return wrenches


def wrench_com_offset(
    wrenches: Sequence[HandWrench],
    zmp_ref_xy_m: ArrayLike,
    mass_kg: float,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> FloatArray:
    """The static CoM shift Δc_ff (2,) [m] that keeps the ZMP at p_ref under ``wrenches``.

    With M = Σ_i [(r_i − p_ref) × f_i + τ_i] the wrenches' moment about p_ref (on the ground):

        Δc_ff,x = −M_y / (m g) = −Σ_i [r_iz f_ix − (r_ix − p_ref,x) f_iz + τ_iy] / (m g)
        Δc_ff,y = +M_x / (m g) = −Σ_i [r_iz f_iy − (r_iy − p_ref,y) f_iz − τ_ix] / (m g)

    This is the cart-table with external forces (Kajita et al. 2014; Harada et al. 2003) at
    c̈ = 0. An empty sequence gives zeros.

    Args:
        wrenches: the wrenches applied to the robot (world frame).
        zmp_ref_xy_m: p_ref (2,) [m], the ZMP reference on the ground.
        mass_kg: m, the robot's total mass [kg].
        gravity_m_s2: g [m/s²].

    Raises:
        ValueError: ``zmp_ref_xy_m`` is not 2 finite numbers, or m or g is not > 0.
        TypeError: ``wrenches`` is not a sequence of :class:`HandWrench`.
    """
    p_ref = np.zeros(SPACE_DIM)
    p_ref[:XY_DIM] = _vector(zmp_ref_xy_m, XY_DIM, "zmp_ref_xy_m")
    weight = check_positive(mass_kg, "mass_kg") * check_positive(gravity_m_s2, "gravity_m_s2")
    moment = np.zeros(SPACE_DIM)
    for wrench in _checked_wrenches(wrenches):
        moment += cross3(wrench.point_m - p_ref, wrench.force_N) + wrench.torque_Nm
    return np.array([-moment[Y], moment[X]]) / weight


class BalanceStabilizer:
    """ZMP stabilizer by CoM offset: wrench feed-forward plus ZMP integral (see the module).

    Call :meth:`update` once per control step. It returns the offset to add to the CoM
    reference (x, y) and the offset's rate.

    Example::

        stabilizer = BalanceStabilizer(mass_kg=58.0, com_height_m=0.81, dt_s=0.005)
        offset_m, rate_m_s = stabilizer.update(zmp_ref, zmp_measured, [left, right])
        com_target[:2] = com_ref[:2] + offset_m
    """

    def __init__(
        self,
        mass_kg: float,
        com_height_m: float,
        dt_s: float,
        config: StabilizerConfig = DEFAULT_CONFIG,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        *,
        plan_feedforward: bool = False,
    ) -> None:
        """Set up the stabilizer for a robot of ``mass_kg`` with its CoM at ``com_height_m``.

        Args:
            mass_kg: m [kg], > 0.
            com_height_m: z_c [m] above the ground, > 0.
            dt_s: the period of :meth:`update` [s], > 0.
            config: gains and limits (default :data:`DEFAULT_CONFIG`).
            gravity_m_s2: g [m/s²], > 0.
            plan_feedforward: the pattern generator plans the lean (:attr:`plan_lean_m`), and
                the offset leaves it out (see the module: the feed-forward in the plan).

        Raises:
            ValueError: an input is not finite and > 0, or the integral loop would be unstable
                (zmp_integral_gain_per_s ≥ zmp_filter_time_s · g / com_height_m).
        """
        self.config: StabilizerConfig = config
        self.plan_feedforward: bool = bool(plan_feedforward)
        """The generator plans the lean Δc_f; the offset leaves it out."""
        self.mass_kg: float = check_positive(mass_kg, "mass_kg")
        self.com_height_m: float = check_positive(com_height_m, "com_height_m")
        self.dt_s: float = check_positive(dt_s, "dt_s")
        self.gravity_m_s2: float = check_positive(gravity_m_s2, "gravity_m_s2")
        self.omega_squared_per_s2: float = self.gravity_m_s2 / self.com_height_m
        """ω² = g / z_c [1/s²] of the cart-table."""
        cfg = self.config
        gain_bound_per_s = cfg.zmp_filter_time_s * self.omega_squared_per_s2
        if cfg.zmp_integral_gain_per_s >= gain_bound_per_s:
            raise ValueError(
                "unstable ZMP integral: zmp_integral_gain_per_s "
                f"({cfg.zmp_integral_gain_per_s} 1/s) must be < zmp_filter_time_s · g / "
                f"com_height_m = {cfg.zmp_filter_time_s} · {self.gravity_m_s2} / "
                f"{self.com_height_m} = {gain_bound_per_s:.4g} 1/s"
            )
        self._wrench_beta: float = -math.expm1(-self.dt_s / cfg.wrench_filter_time_s)
        self._zmp_beta: float = -math.expm1(-self.dt_s / cfg.zmp_filter_time_s)
        self._stage1 = np.zeros(XY_DIM)
        self._stage2 = np.zeros(XY_DIM)
        self._target = np.zeros(XY_DIM)
        self._zmp_error_f = np.zeros(XY_DIM)
        self._integral = np.zeros(XY_DIM)
        self._offset = np.zeros(XY_DIM)

    def reset(self) -> None:
        """Back to the initial state: every filter, the integral and the offset at zero."""
        for state in (
            self._stage1,
            self._stage2,
            self._target,
            self._zmp_error_f,
            self._integral,
            self._offset,
        ):
            state.fill(0.0)

    @property
    def offset_m(self) -> FloatArray:
        """Δc (2,) [m]: the offset returned by the last :meth:`update` (a copy)."""
        return self._offset.copy()

    @property
    def plan_lean_m(self) -> FloatArray:
        """clip(Δc_f, ±max_offset_m) (2,) [m] after the last :meth:`update`, for the pattern
        generator to plan, when ``plan_feedforward``; zeros otherwise (a copy)."""
        if not self.plan_feedforward:
            return np.zeros(XY_DIM)
        limit = self.config.max_offset_m
        return np.clip(self._stage2, -limit, limit)

    @property
    def feedforward_m(self) -> FloatArray:
        """Δc_f (2,) [m]: the filtered wrench feed-forward (a copy; before the clip)."""
        return self._stage2.copy()

    @property
    def integral_m(self) -> FloatArray:
        """Δc_I (2,) [m]: the ZMP integral term (a copy; before the clip)."""
        return self._integral.copy()

    @property
    def filtered_zmp_error_m(self) -> FloatArray:
        """e_f (2,) [m]: the low-passed ZMP error the integral acts on (a copy)."""
        return self._zmp_error_f.copy()

    def update(
        self,
        zmp_ref_xy_m: ArrayLike,
        zmp_measured_xy_m: ArrayLike | None,
        wrenches: Sequence[HandWrench],
    ) -> tuple[FloatArray, FloatArray]:
        """Advance one period dt. Returns (offset (2,) [m], its rate (2,) [m/s]).

        The rate is (Δc_now − Δc_previous) / dt. With ``plan_feedforward`` the offset leaves
        out :attr:`plan_lean_m`, which the generator plans.

        Args:
            zmp_ref_xy_m: p_ref (2,) [m], world. Standing, this is the support polygon's centre.
            zmp_measured_xy_m: p (2,) [m] from the ankle force sensors. If it is None or not
                finite (no load), the integral holds.
            wrenches: the hand wrenches measured now, applied to the robot (world frame).

        Raises:
            ValueError: ``zmp_ref_xy_m`` or ``zmp_measured_xy_m`` does not have shape (2,), or
                ``zmp_ref_xy_m`` is not finite.
            TypeError: ``wrenches`` is not a sequence of :class:`HandWrench`.
        """
        p_ref = _vector(zmp_ref_xy_m, XY_DIM, "zmp_ref_xy_m")
        p_measured = self._measured_zmp(zmp_measured_xy_m)
        target = wrench_com_offset(wrenches, p_ref, self.mass_kg, self.gravity_m_s2)
        if not self.config.enabled:
            return np.zeros(XY_DIM), np.zeros(XY_DIM)
        cfg = self.config
        measured = bool(np.isfinite(p_measured).all())
        # Per axis on Python floats (the vector expressions' operations in their order: the
        # same bits, a third of the cost of ~40 numpy operations on 2-vectors).
        time_sq_s2 = cfg.wrench_filter_time_s * cfg.wrench_filter_time_s
        gain_dt = -cfg.zmp_integral_gain_per_s * self.dt_s
        limit = cfg.max_offset_m
        wrench_beta, zmp_beta, omega_sq = (
            self._wrench_beta,
            self._zmp_beta,
            self.omega_squared_per_s2,
        )
        p_meas, p_reference, goal = p_measured.tolist(), p_ref.tolist(), target.tolist()
        stage1, stage2 = self._stage1.tolist(), self._stage2.tolist()
        last_goal, error_f = self._target.tolist(), self._zmp_error_f.tolist()
        integral, previous = self._integral.tolist(), self._offset.tolist()
        offset, rate = [0.0, 0.0], [0.0, 0.0]
        for a in range(XY_DIM):
            u, s1, s2, i_old = goal[a], stage1[a], stage2[a], integral[a]
            increment = 0.0
            if measured:
                # ZMP the model predicts from the wrenches now and the CoM commanded last call,
                # with the cascade's Δc̈_f = (u_last − 2 y₁ + y₂) / T² at its state and input.
                accel = (last_goal[a] - 2.0 * s1 + s2) / time_sq_s2
                predicted = s2 - u - accel / omega_sq
                error = p_meas[a] - p_reference[a] - predicted
                error_f[a] = error_f[a] + zmp_beta * (error - error_f[a])
                increment = gain_dt * error_f[a]
            s1 = s1 + wrench_beta * (u - s1)
            s2 = s2 + wrench_beta * (s1 - s2)
            stage1[a], stage2[a] = s1, s2
            # Anti-windup: the integral does not grow past the value that puts the sum at the
            # limit.
            grown = i_old + increment
            if increment > 0.0:
                integral[a] = min(grown, max(i_old, limit - s2))
            else:
                integral[a] = max(grown, min(i_old, -limit - s2))
            value = min(max(s2 + integral[a], -limit), limit)
            if self.plan_feedforward:
                value = value - min(max(s2, -limit), limit)  # plan_lean_m
            offset[a] = value
            rate[a] = (value - previous[a]) / self.dt_s
        self._target[:] = goal
        self._stage1[:] = stage1
        self._stage2[:] = stage2
        self._zmp_error_f[:] = error_f
        self._integral[:] = integral
        self._offset[:] = offset
        return self._offset.copy(), np.array(rate)

    @staticmethod
    def _measured_zmp(value: ArrayLike | None) -> FloatArray:
        """The measured ZMP as (2,) floats; NaN (hold) for None; ValueError on a wrong shape."""
        if value is None:
            return np.full(XY_DIM, np.nan)
        try:
            array = np.array(value, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"zmp_measured_xy_m must be 2 numbers, got {value!r}") from error
        if array.shape != (XY_DIM,):
            raise ValueError(f"zmp_measured_xy_m must have shape (2,), got shape {array.shape}")
        return array
