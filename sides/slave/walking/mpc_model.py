"""The online MPC's prediction model: the cart-table over a horizon of samples, and the QP's
matrices for one sampling (:mod:`.mpc` solves the QP every control period); the CoM predicted
under a plan of jerks (:func:`predicted_states`); the support polygons padded to the QP's rows
of one shape (:func:`padded_schedule`).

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
re-solve. The ZMP at the next control instant t + dt — reached by holding u_0 over dt,
exactly what is executed — is one more constrained sample (p(t + dt) = C A_dt x̂ + C B_dt u_0,
the cart-table of period dt); in Wieber's original the ZMP at the 5 ms instants between the
0.1 s samples is not constrained (docs/walking-experiments.md). Without that sample the QP
would always be feasible in exact arithmetic (P_zu invertible, one polygon per sample); with
it, p(t + dt) and p(t + T) both depend on u_0 alone and a strong perturbation can make the
two polygons incompatible: DAQP then reports infeasibility. (Prepending a free dt-long
jerk instead diverges: the optimizer defers all effort to the later, 20× more effective
jerks and the applied one stays about 0.)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from sides.slave.walking.preview import (
    ACC,
    DEFAULT_COM_HEIGHT_M,
    DEFAULT_DT_S,
    POS,
    STATE_DIM,
    XY_DIM,
    FloatArray,
    cart_table,
)
from sides.slave.walking.stabilizer import STANDARD_GRAVITY_M_S2, check_positive
from sides.slave.walking.support import (
    HALF,
    HRP2_SOLE_LENGTH_M,
    HRP2_SOLE_WIDTH_M,
    MAX_SUPPORT_EDGES,
    MIN_POLYGON_EDGES,
    REGION_CACHE_SIZE,
    UNIT_NORMAL_TOL,
    Support,
    SupportPolygon,
    SupportRectangle,
    cached_polygon_area_m2,
)

DEFAULT_MPC_PERIOD_S: float = 0.1
"""Sampling period T_mpc of the MPC's prediction [s]."""
DEFAULT_N_SAMPLES: int = 16
"""Number N of MPC samples of T_mpc (a 1.6 s horizon)."""
DEFAULT_JERK_WEIGHT: float = 1e-6
"""Weight α of the squared jerks [1/(m/s³)²] (the preview controller's R)."""
DEFAULT_ZMP_WEIGHT: float = 1.0
"""Weight γ of the squared ZMP error to the rectangle centres [1/m²] (the preview's Q)."""
DEFAULT_SAFETY_MARGIN_M: float = 0.01
"""The ZMP is kept this far inside the support rectangles [m]."""
PERIOD_RATIO_TOL: float = 1e-6
"""T_mpc / dt within this of an integer is that integer (0.1 / 0.005 in floating point)."""


class MpcConfig(BaseModel):
    """Parameters of the MPC walking generator (defaults: HRP-2, Herdt 2010's sampling)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    mpc_period_s: float = Field(DEFAULT_MPC_PERIOD_S, gt=0, description="T_mpc, s.")
    n_samples: int = Field(DEFAULT_N_SAMPLES, ge=1, description="N samples of T_mpc.")
    control_period_s: float = Field(DEFAULT_DT_S, gt=0, description="dt between re-solves, s.")
    jerk_weight: float = Field(DEFAULT_JERK_WEIGHT, gt=0, description="α.")
    zmp_weight: float = Field(DEFAULT_ZMP_WEIGHT, ge=0, description="γ.")
    sole_length_m: float = Field(HRP2_SOLE_LENGTH_M, gt=0, description="Sole length, m.")
    sole_width_m: float = Field(HRP2_SOLE_WIDTH_M, gt=0, description="Sole width, m.")
    safety_margin_m: float = Field(DEFAULT_SAFETY_MARGIN_M, ge=0, description="Margin, m.")
    fallback_margin_m: float | None = Field(
        None,
        ge=0,
        description="If the QP is infeasible with the cycle's margin, it is solved again with "
        "this smaller one before the previous plan is applied (None: no second solve), m.",
    )

    @model_validator(mode="after")
    def _consistent(self) -> MpcConfig:
        """dt must not exceed T_mpc, and the margin must leave a non-empty sole rectangle."""
        if self.control_period_s > self.mpc_period_s:
            raise ValueError(
                f"control_period_s ({self.control_period_s}) must be <= mpc_period_s "
                f"({self.mpc_period_s})"
            )
        smallest_half_m = HALF * min(self.sole_length_m, self.sole_width_m)
        for name in ("safety_margin_m", "fallback_margin_m"):
            value = getattr(self, name)
            if value is not None and value >= smallest_half_m:
                raise ValueError(
                    f"{name} ({value}) must be < half the sole's smaller side ({smallest_half_m})"
                )
        return self

    def intervals_s(self, first_s: float | None = None) -> FloatArray:
        """The sample intervals T_k [s]: N × [T_mpc], the first one ``first_s`` if given."""
        intervals = np.full(self.n_samples, self.mpc_period_s)
        if first_s is not None:
            intervals[0] = first_s
        return intervals

    def first_interval_steps(self) -> int:
        """J, the control periods in T_mpc (rounded up): the first interval is j · dt for
        some j = 1 … J, the last one T_mpc itself."""
        return max(1, math.ceil(self.mpc_period_s / self.control_period_s - PERIOD_RATIO_TOL))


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


class QpSampling(NamedTuple):
    """The QP's matrices for one first interval T_0 = j · dt (the others T_mpc)."""

    sample_offsets_s: FloatArray
    """(N,) the samples' times after t [s]."""
    constraint_offsets_s: FloatArray
    """(S,) the constrained instants' times after t [s] (t + dt first, if constrained)."""
    sample_of_row: NDArray[np.intp]
    """(S,) σ(s): the sample whose ZMP the constrained instant s depends on."""
    row_scale: FloatArray
    """(S,) r_s."""
    row_state: FloatArray
    """(S, 3) D_s."""
    pzx: FloatArray
    """(N, 3) P_zx."""
    pzu_inv: FloatArray
    """(N, N) Q = P_zu⁻¹."""
    jerk_cost: FloatArray
    """(N, N) α QᵀWQ."""
    zmp_weights: FloatArray
    """(N,) γ W."""
    hessian: FloatArray
    """(2N, 2N) H = blockdiag(α QᵀWQ + γ W, same)."""


def qp_sampling(
    config: MpcConfig, first_s: float, com_height_m: float, gravity_m_s2: float
) -> QpSampling:
    """The QP's matrices for the sample intervals T_0 = ``first_s``, then T_mpc (module
    docstring of :mod:`.mpc`): Q = P_zu⁻¹, the cost's blocks α QᵀWQ + γ W with each sample
    weighted by w_k = T_k / T_mpc (a quadrature of the integral cost: a short first interval
    must not make its sample a deadbeat ZMP target), and the constrained instants
    p_s = D_s x̂ + r_s Z[σ(s)]: the ZMP at t + dt from u_0 = (Z_0 − f_0) / P_zu[0, 0], then the
    N samples' ZMPs themselves."""
    cfg = config
    a_dt, b_dt, c = cart_table(cfg.control_period_s, com_height_m, gravity_m_s2)
    intervals = cfg.intervals_s(first_s)
    mats = prediction_matrices(intervals, com_height_m, gravity_m_s2)
    m = intervals.size
    pzu_inv = cast(FloatArray, np.linalg.inv(mats.pzu))  # numpy types it floating[Any]
    # Each sample's terms weighted by w_k = T_k / T_mpc (a quadrature of the integral
    # cost): a short first interval must not make its sample a deadbeat ZMP target.
    weights = intervals / cfg.mpc_period_s
    jerk_cost = cfg.jerk_weight * (pzu_inv.T @ (weights[:, None] * pzu_inv))  # α QᵀWQ
    zmp_weights = cfg.zmp_weight * weights  # γ W
    block = jerk_cost + np.diag(zmp_weights)
    zeros = np.zeros((m, m))
    offsets = np.cumsum(intervals)
    # The constrained instants s: p_s = D_s x̂ + r_s Z[σ(s)] — the ZMP at t + dt, from
    # u_0 = (Z_0 − f_0) / P_zu[0, 0], then the N samples' ZMPs themselves.
    scale = float(c @ b_dt) / mats.pzu[0, 0]
    sample_of_row = np.concatenate([[0], np.arange(m)])
    row_scale = np.concatenate([[scale], np.ones(m)])
    control_row = c @ a_dt - scale * mats.pzx[0]
    row_state = np.vstack([control_row, np.zeros((m, STATE_DIM))])
    constraint_offsets = np.concatenate([[cfg.control_period_s], offsets])
    return QpSampling(
        offsets,
        constraint_offsets,
        sample_of_row,
        row_scale,
        row_state,
        mats.pzx,
        pzu_inv,
        jerk_cost,
        zmp_weights,
        np.block([[block, zeros], [zeros, block]]),
    )


class MpcOutput(NamedTuple):
    """The generator's CoM state and model ZMP after one control period (each (2,), x y)."""

    com_m: FloatArray
    com_vel_m_s: FloatArray
    com_acc_m_s2: FloatArray
    zmp_m: FloatArray


ZmpOffsets = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]
"""Δ(times (S,) s, CoM (S, 2) m, CoM acceleration (S, 2) m/s²) → (S, 2) m: a known offset of
the robot's ZMP from the cart-table's at each instant, given the CoM there
(:meth:`CartTableMpc.step`)."""

# -- the CoM predicted under a plan ----------------------------------------------------------


CART_TABLE_CACHE_SIZE: int = 256
"""Cart-table discretizations remembered (:func:`cached_cart_table`): the prediction's
intervals t_{j+1} − t_j take a few dozen distinct float values over a walk."""


@lru_cache(maxsize=CART_TABLE_CACHE_SIZE)
def cached_cart_table(
    dt_s: float, com_height_m: float, gravity_m_s2: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`.preview.cart_table`'s (A, B) for the interval ``dt_s``, remembered and
    read-only: A = [[1, T, T²/2], [0, 1, T], [0, 0, 1]], B = [T³/6, T²/2, T] — a pure
    function of the three floats, so the cached arrays are the uncached ones to the bit.

    (The key is the floats' equality; T = ±0 is no interval, ``cart_table`` rejects it, so
    no two distinct bit patterns of an accepted key are equal.)"""
    a, b, _ = cart_table(dt_s, com_height_m, gravity_m_s2)
    a.flags.writeable = False
    b.flags.writeable = False
    return a, b


def predicted_states(
    state: FloatArray,
    t_s: float,
    times_s: list[float],
    jerks_at: Callable[[list[float]], FloatArray],
    heights: tuple[float, float],
    min_interval_s: float,
) -> tuple[FloatArray, FloatArray]:
    """The CoM (n, 2) [m] and its acceleration (n, 2) [m/s²] at ``times_s`` (increasing,
    after ``t_s``) from the cart-table ``state`` (3, 2) at ``t_s``, each interval's jerk
    ``jerks_at(middles)`` (n', 2) at its middle: x_{j+1} = A(T_j) x_j + B(T_j) u_j, the exact
    cart-table of ``heights`` = (z_c, g); an interval T_j = t_j − t_{j−1} not above
    ``min_interval_s`` keeps the state."""
    com = np.empty((len(times_s), XY_DIM))
    acc = np.empty((len(times_s), XY_DIM))
    # The intervals and their middles on Python floats (the same IEEE operations as on
    # numpy's scalars), the jerks at the middles in one call.
    intervals: list[float] = []
    middles: list[float] = []
    previous = t_s
    for t in times_s:
        interval = t - previous
        intervals.append(interval)
        if interval > min_interval_s:
            middles.append(previous + HALF * interval)
        previous = t
    jerks = iter(jerks_at(middles))
    x = state.copy()
    for j, interval in enumerate(intervals):
        if interval > min_interval_s:
            a, b = cached_cart_table(interval, *heights)
            # b uᵀ: np.outer(b, u)'s own product b[:, None] · u[None, :]
            x = a @ x + b[:, None] * next(jerks)[None, :]
        com[j], acc[j] = x[POS], x[ACC]
    return com, acc


# -- the support polygons as the QP's rows of one shape ---------------------------------------


class PaddedRows(NamedTuple):
    """One support polygon's half-planes padded to ``MAX_SUPPORT_EDGES`` rows, and what
    :func:`padded_schedule` checks of them (:func:`padded_rows`)."""

    normals: FloatArray
    """(K, 2) outward normals, zero in the void padding rows (read-only)."""
    offsets_m: FloatArray
    """(K,) offsets [m], +∞ in the void padding rows (read-only)."""
    finite: bool
    """The normals and the real rows' offsets are finite."""
    unit: bool
    """The real rows' normals have norms within ``UNIT_NORMAL_TOL`` of 1."""
    area_m2: float
    """The polygon's area [m²] (:func:`cached_polygon_area_m2`; NaN unless finite and unit)."""


def padded_rows(polygon: SupportPolygon) -> PaddedRows:
    """``polygon``'s rows padded with void ones (n = 0, b = +∞) and their checks; a
    ValueError if it has not 3 to ``MAX_SUPPORT_EDGES`` normals (x, y) and as many offsets."""
    edges = len(polygon.offsets_m)
    if not (MIN_POLYGON_EDGES <= edges <= MAX_SUPPORT_EDGES) or np.shape(polygon.normals) != (
        edges,
        XY_DIM,
    ):
        raise ValueError(
            f"schedule polygons must have {MIN_POLYGON_EDGES} to {MAX_SUPPORT_EDGES} "
            f"normals (x, y) and as many offsets, got {polygon}"
        )
    normals = np.zeros((MAX_SUPPORT_EDGES, XY_DIM))
    offsets = np.full(MAX_SUPPORT_EDGES, np.inf)
    normals[:edges] = polygon.normals
    offsets[:edges] = polygon.offsets_m
    finite = bool(np.isfinite(normals).all() and np.isfinite(offsets[:edges]).all())
    unit = bool(np.allclose(np.linalg.norm(normals[:edges], axis=1), 1.0, atol=UNIT_NORMAL_TOL))
    normals.flags.writeable = False
    offsets.flags.writeable = False
    checked = finite and unit  # padded_schedule raises for any other
    area = cached_polygon_area_m2(polygon.normals, polygon.offsets_m) if checked else math.nan
    return PaddedRows(normals, offsets, finite, unit, area)


class PolygonRowsCache:
    """:func:`padded_rows` remembered by the identity of a polygon's ``normals`` and
    ``offsets_m`` objects (the schedule's polygons come from :func:`_feet_region`'s cache,
    so the planner's same areas every cycle hold the same tuples).

    An entry keeps both objects alive, so an id in the table is never another object's:
    a hit is the very tuples the rows were computed from, the same bits — unlike a key by
    equality, which would take (−0.0, 1.0) for (0.0, 1.0). Cleared when ``size`` entries
    are held (one-off polygons, e.g. converted rectangles, only fill it)."""

    def __init__(self, size: int = REGION_CACHE_SIZE) -> None:
        self.size = size
        self._entries: dict[tuple[int, int], tuple[object, object, PaddedRows]] = {}

    def rows(self, polygon: SupportPolygon) -> PaddedRows:
        """:func:`padded_rows` of ``polygon``."""
        normals, offsets = polygon.normals, polygon.offsets_m
        key = (id(normals), id(offsets))
        entry = self._entries.get(key)
        if entry is not None and entry[0] is normals and entry[1] is offsets:
            return entry[2]
        rows = padded_rows(polygon)
        if len(self._entries) >= self.size:
            self._entries.clear()
        self._entries[key] = (normals, offsets, rows)
        return rows


_POLYGON_ROWS = PolygonRowsCache()


class PaddedSchedule(NamedTuple):
    """A support schedule as arrays of one shape: n areas of ``MAX_SUPPORT_EDGES`` rows."""

    polygons: list[SupportPolygon]
    """The areas, as polygons (rectangles converted)."""
    times_s: FloatArray
    """(n, 2) each area's [t_start, t_end) [s]."""
    centres_m: FloatArray
    """(n, 2) each area's centre [m]."""
    normals: FloatArray
    """(n, K, 2) outward unit normals, zero in the void padding rows."""
    offsets_m: FloatArray
    """(n, K) offsets [m], +∞ in the void padding rows."""
    areas_m2: FloatArray
    """(n,) each area's area [m²] (:func:`cached_polygon_area_m2`)."""


def padded_schedule(schedule: Sequence[Support]) -> PaddedSchedule:
    """``schedule`` (areas ordered by start time: :class:`SupportPolygon` of 3 to
    ``MAX_SUPPORT_EDGES`` edges, or :class:`SupportRectangle`, converted) checked and padded
    with void rows (n = 0, b = +∞: never active); a ValueError names what is wrong."""
    areas = list(schedule)
    if not areas or not all(isinstance(r, SupportRectangle | SupportPolygon) for r in areas):
        raise ValueError(
            f"schedule must be a non-empty list of SupportPolygon or SupportRectangle, got {areas}"
        )
    polygons = [a.to_polygon() if isinstance(a, SupportRectangle) else a for a in areas]
    times = np.array([(p.t_start_s, p.t_end_s) for p in polygons], dtype=np.float64)
    centres = np.array([(p.centre_x_m, p.centre_y_m) for p in polygons], dtype=np.float64)
    # Each polygon's padded rows and checks (remembered: the same areas every cycle); every
    # polygon's edge count is checked before any finiteness, as one loop over them did.
    rows = [_POLYGON_ROWS.rows(p) for p in polygons]
    if not (np.isfinite(centres).all() and all(r.finite for r in rows)):
        raise ValueError("schedule polygons must have finite centres, normals and offsets")
    if not all(r.unit for r in rows):
        raise ValueError("schedule polygons' normals must be unit vectors")
    if not np.isfinite(times).all():
        raise ValueError("schedule polygons must have finite times")
    starts = times[:, 0]  # np.diff(starts) is starts[1:] − starts[:-1]
    if (times[:, 1] <= starts).any() or (starts[1:] - starts[:-1] < 0.0).any():
        raise ValueError("schedule areas must have t_end_s > t_start_s, ordered by start")
    normals = np.array([r.normals for r in rows])
    offsets = np.array([r.offsets_m for r in rows])
    sizes = np.array([r.area_m2 for r in rows])
    return PaddedSchedule(polygons, times, centres, normals, offsets, sizes)
