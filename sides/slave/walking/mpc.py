"""Linear model predictive control of the CoM with the ZMP in the support rectangles.

The online pattern generator of the paper's future work: instead of tracking a ZMP reference
fixed in advance (:mod:`.preview`), a quadratic program (QP) is re-solved every control cycle
(5 ms) from the measured CoM state, with the ZMP of every predicted sample constrained to the
support area of that sample (Wieber, "Trajectory free linear model predictive control for
stable walking in the presence of strong perturbations", Humanoids 2006; Herdt et al.,
"Online walking motion generation with automatic footstep placement", Adv. Robotics 2010 —
the footsteps are given here, not optimized).

Prediction model (Wieber 2006 notation)
=======================================
Per horizontal axis the cart-table state is x̂ = (c, ċ, c̈) and the input the jerk, held
constant over each sample interval T_k (:func:`.preview.cart_table`). With m samples and the
jerks U = (u_0 … u_{m−1}), the CoM positions and ZMPs p = c − (z_c/g) c̈ at the sample ends are

    X = P_x x̂ + P_u U,      Z = P_zx x̂ + P_zu U,

    P_x[k] = e₁ᵀ Φ_k,   P_u[k, j] = e₁ᵀ A_k … A_{j+1} B_j (j ≤ k, else 0),
    P_zx[k] = C Φ_k,    P_zu[k, j] = C A_k … A_{j+1} B_j,      Φ_k = A_k … A_0

(:func:`prediction_matrices`). P_u and P_zu are lower triangular; the diagonal of P_zu is
C B_k = T_k³/6 − (z_c/g) T_k ≠ 0, so P_zu is invertible: any ZMP sequence is reachable.

Sampling. The MPC samples are N = 16 intervals of T_mpc = 0.1 s (a 1.6 s horizon), so
m = N jerks per axis. Only u_0 is applied, over the control period dt = 5 ms, before the next
re-solve. With ``MpcConfig.constrain_control_sample`` (the default) the ZMP at the next
control instant t + dt — reached by holding u_0 over dt, exactly what is executed — is one
more constrained row (p(t + dt) = C A_dt x̂ + C B_dt u_0, the cart-table of period dt);
without it (Wieber's original) the ZMP at the 5 ms instants between the 0.1 s samples is not
constrained. Without that row the QP is always feasible in exact arithmetic (P_zu
invertible, one box per jerk); with it, p(t + dt) and p(t + T) both depend on u_0 alone and
a strong perturbation can make the two boxes incompatible: DAQP then reports infeasibility.
(Prepending a free dt-long jerk instead diverges: the optimizer defers all effort to the
later, 20× more effective jerks and the applied one stays about 0.)

QP per control cycle
====================
Over the 2m jerks U = (U_x, U_y):

    minimize   ½ α ‖U‖² + ½ γ ‖Z − Z_ref‖²        (per axis, summed over x and y)
    subject to lo_k ≤ Z_k ≤ hi_k,  every sample k, both axes,

with Z_ref the centres of the support rectangles at the sample times and [lo, hi] those
rectangles shrunk by the safety margin (α = 1e-6, γ = 1: the preview controller's R and Q,
so the ZMP tracks the rectangle centres as the preview does). Substituting Z:

    H = blockdiag(α I + γ P_zuᵀ P_zu, same),     g = γ [P_zuᵀ (P_zx x̂_x − Z_ref,x); … y],
    A = blockdiag(P_zu, P_zu),   lba = lo − P_zx x̂,   uba = hi − P_zx x̂ .

H and A are constant (built once); g, lba and uba follow the measured state every cycle. It is
solved with DAQP through ``casadi.conic(..., "daqp", ...)``.

Support areas
=============
World-axis-aligned rectangles (footprint yaw 0 only in this first version). Single support:
the sole rectangle (``sole_length_m`` × ``sole_width_m``) around the support foot's centre.
Double support: the bounding box of both soles — a superset of their convex hull when the
feet are staggered, accepted here; its centre (the feet's midpoint) is the ZMP reference.

Starting from rest needs an initial double support at least as long as the horizon, or the
first single support cannot be prepared for (DESIGN §8).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field, model_validator

from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.preview import (
    ACC,
    DEFAULT_COM_HEIGHT_M,
    DEFAULT_DT_S,
    POS,
    STATE_DIM,
    VEL,
    XY_DIM,
    FloatArray,
    _finite_array,
    cart_table,
)
from sides.slave.walking.stabilizer import STANDARD_GRAVITY_M_S2, check_positive

LOGGER = logging.getLogger(__name__)

DEFAULT_MPC_PERIOD_S: float = 0.1
"""Sampling period T_mpc of the MPC's prediction [s]."""
DEFAULT_N_SAMPLES: int = 16
"""Number N of MPC samples of T_mpc (a 1.6 s horizon)."""
DEFAULT_JERK_WEIGHT: float = 1e-6
"""Weight α of the squared jerks [1/(m/s³)²] (the preview controller's R)."""
DEFAULT_ZMP_WEIGHT: float = 1.0
"""Weight γ of the squared ZMP error to the rectangle centres [1/m²] (the preview's Q)."""
HRP2_SOLE_LENGTH_M: float = 0.2172
"""Length of HRP-2's sole rectangle (along the foot's x) [m]."""
HRP2_SOLE_WIDTH_M: float = 0.138
"""Width of HRP-2's sole rectangle (along the foot's y) [m]."""
DEFAULT_SAFETY_MARGIN_M: float = 0.01
"""The ZMP is kept this far inside the support rectangles [m]."""
YAW_TOLERANCE_RAD: float = 1e-6
"""Footprints must have |yaw| below this (world-axis-aligned rectangles only) [rad]."""

DAQP_SUCCESS_MIN_STATUS: int = 1
"""DAQP's exit flags: 1 optimal, 2 soft optimal; ≤ 0 infeasible, cycling, unbounded, ...."""
HALF: float = 0.5
"""Half of a length (rectangle extents)."""


class MpcConfig(BaseModel):
    """Parameters of the MPC walking generator (defaults: HRP-2, Herdt 2010's sampling)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    mpc_period_s: float = Field(DEFAULT_MPC_PERIOD_S, gt=0, description="T_mpc, s.")
    n_samples: int = Field(DEFAULT_N_SAMPLES, ge=1, description="N samples of T_mpc.")
    control_period_s: float = Field(DEFAULT_DT_S, gt=0, description="dt between re-solves, s.")
    constrain_control_sample: bool = Field(
        True, description="Also constrain the ZMP at the next control instant t + dt."
    )
    jerk_weight: float = Field(DEFAULT_JERK_WEIGHT, gt=0, description="α.")
    zmp_weight: float = Field(DEFAULT_ZMP_WEIGHT, ge=0, description="γ.")
    sole_length_m: float = Field(HRP2_SOLE_LENGTH_M, gt=0, description="Sole length, m.")
    sole_width_m: float = Field(HRP2_SOLE_WIDTH_M, gt=0, description="Sole width, m.")
    safety_margin_m: float = Field(DEFAULT_SAFETY_MARGIN_M, ge=0, description="Margin, m.")

    @model_validator(mode="after")
    def _consistent(self) -> MpcConfig:
        """dt must not exceed T_mpc, and the margin must leave a non-empty sole rectangle."""
        if self.control_period_s > self.mpc_period_s:
            raise ValueError(
                f"control_period_s ({self.control_period_s}) must be <= mpc_period_s "
                f"({self.mpc_period_s})"
            )
        smallest_half_m = HALF * min(self.sole_length_m, self.sole_width_m)
        if self.safety_margin_m >= smallest_half_m:
            raise ValueError(
                f"safety_margin_m ({self.safety_margin_m}) must be < half the sole's smaller "
                f"side ({smallest_half_m})"
            )
        return self

    def intervals_s(self) -> FloatArray:
        """The sample intervals T_k [s]: N × [T_mpc]."""
        return np.full(self.n_samples, self.mpc_period_s)


class PredictionMatrices(NamedTuple):
    """X = px x̂ + pu U and Z = pzx x̂ + pzu U at the ends of the m sample intervals."""

    px: FloatArray
    """(m, 3) CoM position from the state."""
    pu: FloatArray
    """(m, m) CoM position from the jerks (lower triangular)."""
    pzx: FloatArray
    """(m, 3) ZMP from the state."""
    pzu: FloatArray
    """(m, m) ZMP from the jerks (lower triangular, invertible)."""


def prediction_matrices(
    intervals_s: ArrayLike,
    com_height_m: float = DEFAULT_COM_HEIGHT_M,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> PredictionMatrices:
    """Wieber's P_x, P_u, P_zx, P_zu for jerks held over the intervals T_0 … T_{m−1} [s].

    Row k predicts the sample at the end of interval k, t + T_0 + … + T_k, by chaining the
    exact cart-table steps x_{k+1} = A_k x_k + B_k u_k: with x_{k+1} = Φ_k x̂ + M_k U,
    Φ_k = A_k Φ_{k−1} and M_k = A_k M_{k−1} + B_k e_kᵀ; P_x[k] = Φ_k[0], P_u[k] = M_k[0],
    P_zx[k] = C Φ_k, P_zu[k] = C M_k.
    """
    intervals = np.atleast_1d(np.asarray(intervals_s, dtype=np.float64))
    if intervals.ndim != 1 or intervals.size < 1:
        raise ValueError(f"intervals_s must be a non-empty 1-D array, got {intervals_s!r}")
    if not np.all(np.isfinite(intervals) & (intervals > 0.0)):
        raise ValueError(f"intervals_s must be finite and > 0, got {intervals}")
    check_positive(com_height_m, "com_height_m")
    check_positive(gravity_m_s2, "gravity_m_s2")
    m = intervals.size
    phi = np.eye(STATE_DIM)
    jerk_map = np.zeros((STATE_DIM, m))
    px, pu, pzx, pzu = np.zeros((m, 3)), np.zeros((m, m)), np.zeros((m, 3)), np.zeros((m, m))
    for k, interval in enumerate(intervals):
        a, b, c = cart_table(float(interval), com_height_m, gravity_m_s2)
        phi = a @ phi
        jerk_map = a @ jerk_map
        jerk_map[:, k] += b
        px[k], pu[k] = phi[POS], jerk_map[POS]
        pzx[k], pzu[k] = c @ phi, c @ jerk_map
    return PredictionMatrices(px, pu, pzx, pzu)


class SupportRectangle(NamedTuple):
    """A world-axis-aligned support area over [t_start_s, t_end_s): centre ± half extents."""

    t_start_s: float
    t_end_s: float
    centre_x_m: float
    centre_y_m: float
    half_length_m: float
    half_width_m: float

    def contains(self, xy_m: ArrayLike, margin_m: float = 0.0, tol_m: float = 0.0) -> bool:
        """True if ``xy_m`` is inside the rectangle shrunk by ``margin_m``, within ``tol_m``."""
        x, y = np.asarray(xy_m, dtype=np.float64)
        return bool(
            abs(x - self.centre_x_m) <= max(self.half_length_m - margin_m, 0.0) + tol_m
            and abs(y - self.centre_y_m) <= max(self.half_width_m - margin_m, 0.0) + tol_m
        )


def _bounding_box(
    t_start_s: float, t_end_s: float, feet: Sequence[Footprint], half_l: float, half_w: float
) -> SupportRectangle:
    """The rectangle over [t_start_s, t_end_s) covering the soles of ``feet``."""
    lo_x = min(f.x_m for f in feet) - half_l
    hi_x = max(f.x_m for f in feet) + half_l
    lo_y = min(f.y_m for f in feet) - half_w
    hi_y = max(f.y_m for f in feet) + half_w
    return SupportRectangle(
        t_start_s,
        t_end_s,
        HALF * (lo_x + hi_x),
        HALF * (lo_y + hi_y),
        HALF * (hi_x - lo_x),
        HALF * (hi_y - lo_y),
    )


def support_schedule(
    footprints: Sequence[Footprint],
    t_s: float,
    step_period_s: float,
    double_support_ratio: float,
    horizon_s: float,
    *,
    sole_length_m: float = HRP2_SOLE_LENGTH_M,
    sole_width_m: float = HRP2_SOLE_WIDTH_M,
) -> list[SupportRectangle]:
    """The support rectangles (unshrunk soles) covering [t_s, t_s + horizon_s).

    ``footprints`` are in planting order (``Footprint.t_s`` non-decreasing); the first two are
    the initial stance. With D = ``double_support_ratio`` · ``step_period_s``:

    - initial stance: both first feet, from min(t_s, t_0) until t_1 + D;
    - for each later footprint i: single support on footprint i−1 over [t_{i−1} + D, t_i),
      then double support on footprints i−1 and i over [t_i, t_i + D);
    - the last double support (the final stance) lasts at least until t_s + horizon_s.

    Single support: the sole rectangle around the support foot's centre; double support: the
    bounding box of both soles. Only yaw 0 is supported (ValueError otherwise).
    """
    prints = list(footprints)
    if len(prints) < XY_DIM or not all(isinstance(f, Footprint) for f in prints):
        raise ValueError(f"footprints must be at least 2 Footprint, got {footprints!r}")
    times = np.array([f.t_s for f in prints], dtype=np.float64)
    coords = np.array([(f.x_m, f.y_m, f.yaw_rad) for f in prints], dtype=np.float64)
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(coords))):
        raise ValueError("footprints must be finite")
    if np.any(np.abs(coords[:, 2]) > YAW_TOLERANCE_RAD):
        raise ValueError("footprints must have yaw_rad 0 (world-axis-aligned rectangles only)")
    if not np.isfinite(t_s):
        raise ValueError(f"t_s must be finite, got {t_s!r}")
    period = check_positive(step_period_s, "step_period_s")
    ratio = float(double_support_ratio)
    if not (np.isfinite(ratio) and 0.0 <= ratio <= 1.0):
        raise ValueError(f"double_support_ratio must be in [0, 1], got {double_support_ratio!r}")
    horizon = check_positive(horizon_s, "horizon_s")
    half_l = HALF * check_positive(sole_length_m, "sole_length_m")
    half_w = HALF * check_positive(sole_width_m, "sole_width_m")
    double_s = ratio * period
    if np.any(np.diff(times[1:]) < double_s) or times[1] < times[0]:
        raise ValueError(
            "footprints times must be in order, later ones at least the double support apart"
        )

    rects = [_bounding_box(min(t_s, times[0]), times[1] + double_s, prints[:2], half_l, half_w)]
    for i in range(2, len(prints)):
        support = prints[i - 1]
        rects.append(_bounding_box(times[i - 1] + double_s, times[i], [support], half_l, half_w))
        rects.append(
            _bounding_box(times[i], times[i] + double_s, prints[i - 1 : i + 1], half_l, half_w)
        )
    last = rects[-1]
    rects[-1] = last._replace(t_end_s=max(last.t_end_s, t_s + horizon))
    t_end = t_s + horizon
    return [r for r in rects if r.t_end_s > r.t_start_s and r.t_end_s > t_s and r.t_start_s < t_end]


class MpcOutput(NamedTuple):
    """The generator's CoM state and model ZMP after one control period (each (2,), x y)."""

    com_m: FloatArray
    com_vel_m_s: FloatArray
    com_acc_m_s2: FloatArray
    zmp_m: FloatArray


class MpcWalkingGenerator:
    """The CoM of the walking humanoid by linear MPC, re-solved every control period.

    Each :meth:`step` (optionally) resets the state to the measured CoM, solves the QP of the
    module docstring for the 2m jerks and integrates the first jerk of each axis over the
    control period dt. If DAQP reports failure the previous solution, shifted by the time
    elapsed since it was computed, is used instead (``infeasible_count`` counts those cycles).
    """

    def __init__(
        self,
        com_xy_m: ArrayLike,
        com_height_m: float = DEFAULT_COM_HEIGHT_M,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        config: MpcConfig | None = None,
    ) -> None:
        """At rest at ``com_xy_m`` [m] (world x, y), with the CoM at ``com_height_m``."""
        if config is None:
            config = MpcConfig()
        if not isinstance(config, MpcConfig):
            raise ValueError(f"config must be an MpcConfig, got {type(config).__name__}")
        self.config = config
        self.com_height_m = check_positive(com_height_m, "com_height_m")
        self.gravity_m_s2 = check_positive(gravity_m_s2, "gravity_m_s2")
        self._state = np.zeros((STATE_DIM, XY_DIM))
        self._state[POS] = _finite_array(com_xy_m, (XY_DIM,), "com_xy_m")

        self.intervals_s = config.intervals_s()
        self._sample_offsets_s = np.cumsum(self.intervals_s)
        self.matrices = prediction_matrices(self.intervals_s, com_height_m, gravity_m_s2)
        self._a_dt, self._b_dt, self._c = cart_table(
            config.control_period_s, com_height_m, gravity_m_s2
        )
        m = self.intervals_s.size
        self.n_jerks = m
        pzu = self.matrices.pzu
        block = config.jerk_weight * np.eye(m) + config.zmp_weight * pzu.T @ pzu
        zeros = np.zeros((m, m))
        self._h = ca.DM(np.block([[block, zeros], [zeros, block]]))
        # Constraint rows per axis: (the ZMP at t + dt from u_0, then) the N samples' ZMPs.
        self._constraint_zx, self._constraint_zu = self.matrices.pzx, pzu
        self._constraint_offsets_s = self._sample_offsets_s
        if config.constrain_control_sample:
            first_row = np.zeros((1, m))
            first_row[0, 0] = self._c @ self._b_dt
            self._constraint_zx = np.vstack([self._c @ self._a_dt, self.matrices.pzx])
            self._constraint_zu = np.vstack([first_row, pzu])
            self._constraint_offsets_s = np.concatenate(
                [[config.control_period_s], self._sample_offsets_s]
            )
        rows = np.zeros_like(self._constraint_zu)
        self._a = ca.DM(np.block([[self._constraint_zu, rows], [rows, self._constraint_zu]]))
        self._solver = ca.conic(
            "mpc",
            "daqp",
            {"h": self._h.sparsity(), "a": self._a.sparsity()},
            {"error_on_fail": False},
        )
        self._schedule: list[SupportRectangle] = []
        self._starts_s = np.zeros(0)
        self._plan: FloatArray | None = None
        self._plan_t_s = 0.0
        self.last_solve_s = math.nan
        """Wall time of the last QP call (conversion + DAQP) [s]."""
        self.solve_times_s: list[float] = []
        """Wall time of every QP call [s]."""
        self.infeasible_count = 0
        """Cycles where DAQP failed and the shifted previous plan was applied."""
        self.last_feasible = True
        """Whether the last cycle's QP was solved."""
        self.last_status = DAQP_SUCCESS_MIN_STATUS
        """DAQP's exit flag of the last cycle."""

    @property
    def state(self) -> FloatArray:
        """The cart-table state (3, 2): rows c, ċ, c̈; columns x, y (a copy)."""
        return self._state.copy()

    @property
    def zmp_m(self) -> FloatArray:
        """The model ZMP c − (z_c/g) c̈ (2,) [m] of the current state."""
        return self._c @ self._state

    def set_supports(self, schedule: Sequence[SupportRectangle]) -> None:
        """Set the support rectangles (ordered by start time; e.g. :func:`support_schedule`).

        A sample time is given the last rectangle started at or before it: the first holds
        before the schedule starts, the last after it ends.
        """
        rects = list(schedule)
        if not rects or not all(isinstance(r, SupportRectangle) for r in rects):
            raise ValueError(f"schedule must be a non-empty list of SupportRectangle, got {rects}")
        values = np.array(rects, dtype=np.float64)
        if not np.all(np.isfinite(values[:, 2:])) or np.any(values[:, 4:] < 0.0):
            raise ValueError("schedule rectangles must have finite centres and extents >= 0")
        if np.any(values[:, 1] <= values[:, 0]) or np.any(np.diff(values[:, 0]) < 0.0):
            raise ValueError("schedule rectangles must have t_end_s > t_start_s, ordered by start")
        self._schedule = rects
        self._starts_s = values[:, 0]

    def rectangles_at(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Centres (n, 2) and margin-shrunk half extents (n, 2) [m] at ``times_s``."""
        if not self._schedule:
            raise RuntimeError("set_supports() must be called before using the generator")
        times = np.atleast_1d(np.asarray(times_s, dtype=np.float64))
        idx = np.clip(np.searchsorted(self._starts_s, times, side="right") - 1, 0, None)
        values = np.array(self._schedule, dtype=np.float64)[idx]
        half = np.maximum(values[:, 4:6] - self.config.safety_margin_m, 0.0)
        return values[:, 2:4], half

    def rectangle_at(self, t_s: float) -> SupportRectangle:
        """The support rectangle (unshrunk) in force at ``t_s``."""
        if not self._schedule:
            raise RuntimeError("set_supports() must be called before using the generator")
        idx = max(int(np.searchsorted(self._starts_s, t_s, side="right")) - 1, 0)
        return self._schedule[idx]

    def _solve(self, t_s: float) -> FloatArray | None:
        """The 2m jerks (x then y) of the QP at ``t_s``, or None if DAQP failed."""
        mats, cfg = self.matrices, self.config
        centres = self.rectangles_at(t_s + self._sample_offsets_s)[0]
        free = mats.pzx @ self._state  # (N, 2): the samples' ZMPs with zero jerk
        gradient = cfg.zmp_weight * mats.pzu.T @ (free - centres)
        box_centres, half = self.rectangles_at(t_s + self._constraint_offsets_s)
        box_free = self._constraint_zx @ self._state
        lower = box_centres - half - box_free
        upper = box_centres + half - box_free
        start = time.perf_counter()
        try:
            result = self._solver(
                h=self._h,
                a=self._a,
                g=gradient.T.ravel(),
                lba=lower.T.ravel(),
                uba=upper.T.ravel(),
            )
            status = int(self._solver.stats()["return_status"])
        except RuntimeError as error:  # CasADi's ill-posed-problem checks
            LOGGER.warning("MPC QP at t = %.3f s raised: %s", t_s, error)
            result, status = None, 0
        self.last_solve_s = time.perf_counter() - start
        self.solve_times_s.append(self.last_solve_s)
        self.last_status = status
        if result is None or status < DAQP_SUCCESS_MIN_STATUS:
            return None
        jerks = np.asarray(result["x"], dtype=np.float64).ravel()
        return jerks if np.all(np.isfinite(jerks)) else None

    def _shifted_plan_jerk(self, t_s: float) -> FloatArray:
        """The previous plan's jerk (2,) in force at ``t_s`` (zero past its horizon)."""
        if self._plan is None:
            return np.zeros(XY_DIM)
        k = int(np.searchsorted(self._sample_offsets_s, t_s - self._plan_t_s, side="right"))
        if k >= self.n_jerks:
            return np.zeros(XY_DIM)
        return self._plan.reshape(XY_DIM, self.n_jerks)[:, k].copy()

    def step(
        self,
        t_s: float,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
    ) -> MpcOutput:
        """Advance from ``t_s`` to ``t_s`` + dt; return the state and model ZMP at t_s + dt.

        ``measured_com_xy`` [m] and ``measured_com_vel_xy`` [m/s], if given, replace the CoM
        position / velocity of the state first (the acceleration stays the model's).
        """
        t = float(t_s)
        if not np.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if measured_com_xy is not None:
            self._state[POS] = _finite_array(measured_com_xy, (XY_DIM,), "measured_com_xy")
        if measured_com_vel_xy is not None:
            self._state[VEL] = _finite_array(measured_com_vel_xy, (XY_DIM,), "measured_com_vel_xy")
        jerks = self._solve(t)
        if jerks is None:
            self.infeasible_count += 1
            log = LOGGER.warning if self.last_feasible else LOGGER.debug  # once per streak
            self.last_feasible = False
            log(
                "MPC QP infeasible at t = %.3f s (DAQP status %d): applying the previous plan",
                t,
                self.last_status,
            )
            jerk = self._shifted_plan_jerk(t)
        else:
            self.last_feasible = True
            self._plan, self._plan_t_s = jerks, t
            jerk = jerks.reshape(XY_DIM, self.n_jerks)[:, 0].copy()
        self._state = self._a_dt @ self._state + np.outer(self._b_dt, jerk)
        return MpcOutput(
            self._state[POS].copy(),
            self._state[VEL].copy(),
            self._state[ACC].copy(),
            self.zmp_m,
        )
