"""Linear model predictive control of the CoM with the ZMP in the support polygons.

The online pattern generator of the paper's future work: instead of tracking a ZMP reference
fixed in advance (:mod:`.preview`), a quadratic program (QP) is re-solved every control cycle
(5 ms) from the measured CoM state, with the ZMP of every predicted sample constrained to the
support area of that sample (Wieber, "Trajectory free linear model predictive control for
stable walking in the presence of strong perturbations", Humanoids 2006; Herdt et al.,
"Online walking motion generation with automatic footstep placement", Adv. Robotics 2010 —
the footsteps are given here, not optimized: the planner moves them after a push by the
measured capture point instead, :mod:`.capture`).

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

Support polygons as half-planes
===============================
The support area in force at a constrained sample s is a convex polygon given by K =
``MAX_SUPPORT_EDGES`` = 8 half-planes, outward unit normals n_{s,i} and offsets b_{s,i}:

    { p : n_{s,i} · p ≤ b_{s,i},  i = 1 … K } .

Shrinking every offset by the safety margin μ, b_{s,i} − μ, keeps exactly the points at
least μ from every edge line: for a convex polygon, the points at least μ inside it.
Polygons with fewer edges are padded with void rows (n = 0, b = +∞: −∞ ≤ 0 ≤ +∞, never
active), so that every sample has K rows and the QP keeps one shape.

- Single support: the sole rectangle (``sole_length_m`` × ``sole_width_m``) around the
  support foot's centre, rotated by the footprint's yaw ψ: its normals ±(cos ψ, sin ψ),
  ±(−sin ψ, cos ψ), offsets n · c + half length or half width (4 edges).
- Double support: the convex hull of the two rotated soles (:func:`convex_hull`), at most
  8 edges (the hull of two quadrilaterals has at most their 8 corners as vertices). This is
  the support polygon of two flat feet itself — the set of ZMPs the two soles can produce —
  so the constraint is exact. The alternative, a rectangle in the mean-yaw frame bounding
  both soles (4 rows), is a superset: for staggered feet (any step forward) and for turned
  feet (a 0.3 rad step) its corners lie centimetres outside the hull, where the real robot
  would tip — margin the planner's 4.5 cm safety margin would be spent on. The hull costs
  4 more rows per sample; the solve stays within the 0.5 ms budget thanks to the
  formulation below (tests/benchmarks/bench_walking.py).

The ZMP reference of a sample is the centre of its area's feet: the support foot's centre
in single support, the two feet's midpoint in double support (both inside the polygon).

QP per control cycle: the samples' ZMPs as the variables
=========================================================
P_zu is invertible, so the N samples' ZMPs Z (per axis) are as good variables as the jerks
(Dimitrov et al., "An optimized linear model predictive control solver for online walking
motion generation", ICRA 2009): with f = P_zx x̂ (the ZMPs with zero jerk) and Q = P_zu⁻¹,

    U = Q (Z − f),

and over Z = (Z_x, Z_y) the QP of Wieber's cost

    minimize   ½ α ‖U‖² + ½ γ ‖Z − Z_ref‖²        (per axis, summed over x and y)
    subject to n_{s,i} · p_s ≤ b_{s,i} − μ          (every constrained instant s, every i)

is, per axis (x shown),

    H = blockdiag(α QᵀQ + γ I, same),     g_x = −(α QᵀQ f_x + γ Z_ref,x),

with Z_ref the areas' centres at the sample times (α = 1e-6, γ = 1: the preview controller's
R and Q, so the ZMP tracks the feet's centres as the preview does). The constrained
instants' ZMPs are affine in Z:

- the sample k: p = Z[k] itself;
- the control instant t + dt: u_0 = (Z[0] − f[0]) / P_zu[0, 0] (P_zu lower triangular), so
  p(t + dt) = C A_dt x̂ + C B_dt u_0 = D x̂ + r Z[0], r = C B_dt / P_zu[0, 0],
  D = C A_dt − r P_zx[0].

So, with p_s = D_s x̂ + r_s Z[σ(s)] (D_s = 0, r_s = 1, σ(s) = k for the sample k), the row
(s, i) of A is r_s n_{s,i,x} at the column of Z_x[σ(s)] and r_s n_{s,i,y} at that of
Z_y[σ(s)] (2 nonzeros), and

    lba = −∞,   uba[(s, i)] = b_{s,i} − μ − n_{s,i} · (D_s x̂_x, D_s x̂_y) .

H is constant (built once, well conditioned: γ I dominates); A follows the polygons' normals
(the footprints' yaws), g and uba the measured state, every cycle. A's shape and sparsity
never change, as ``casadi.conic(..., "daqp", ...)`` requires; the QP is passed through
CasADi's buffers (no conversion to DM per cycle: for the ~600 numbers of A, g and the bounds
it would cost more than DAQP). The jerks applied are then U = Q (Z* − f). With the yaws 0 and
the feet side by side the rows reduce to the former boxes lo ≤ Z_x, Z_y ≤ hi.

Starting from rest needs an initial double support at least as long as the horizon, or the
first single support cannot be prepared for (DESIGN §8).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import lru_cache
from typing import NamedTuple, cast

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from sides.slave.sot.solvers import bind_buffer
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
RECTANGLE_EDGES: int = 4
"""Edges of a sole rectangle."""
MAX_SUPPORT_EDGES: int = 2 * RECTANGLE_EDGES
"""K, the half-planes per constrained sample: the convex hull of two soles has at most their
8 corners as vertices. Polygons with fewer edges are padded with void rows."""
TIME_TOL_S: float = 1e-9
"""An area starting this close after an instant is in force at it (t + dt, summed in floating
point, would otherwise miss a change at exactly t + dt) [s]."""
MIN_POLYGON_EDGES: int = 3
"""The fewest edges of a bounded polygon."""
HULL_TOL_M2: float = 1e-12
"""Corners turning by less than this cross product are collinear: dropped from hulls [m²]."""
UNIT_NORMAL_TOL: float = 1e-9
"""Support polygons' normals must have a norm within this of 1."""
REGION_CACHE_SIZE: int = 256
"""Support polygons of footprints remembered (the planner asks every cycle for the same)."""

DAQP_SUCCESS_MIN_STATUS: int = 1
"""DAQP's exit flags: 1 optimal, 2 soft optimal; ≤ 0 infeasible, cycling, unbounded, ...."""
HALF: float = 0.5
"""Half of a length (rectangle extents)."""
AREA_VERTEX_TOL_M: float = 1e-9
"""An edge lines' intersection this close outside a half-plane is a vertex of the polygon [m]."""
PERIOD_RATIO_TOL: float = 1e-6
"""T_mpc / dt within this of an integer is that integer (0.1 / 0.005 in floating point)."""
BOUNDARY_FRACTION: float = 0.5
"""A sample within this fraction of dt of a support phase change is at the change: it gets
the smaller of the two areas either side (module docstring)."""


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


class SupportRectangle(NamedTuple):
    """A world-axis-aligned support area over [t_start_s, t_end_s): centre ± half extents.

    Kept for hand-made schedules (:meth:`MpcWalkingGenerator.set_supports` takes it and
    converts it with :meth:`to_polygon`); :func:`support_schedule` gives
    :class:`SupportPolygon`.
    """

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

    def to_polygon(self) -> SupportPolygon:
        """The same area as a :class:`SupportPolygon` (4 axis-aligned half-planes)."""
        values = np.array(self[2:], dtype=np.float64)
        if not (np.isfinite(values).all() and np.all(values[2:] >= 0.0)):
            raise ValueError(
                f"schedule rectangles must have finite centres and extents >= 0, got {self}"
            )
        return rectangle_polygon(
            self.t_start_s,
            self.t_end_s,
            (self.centre_x_m, self.centre_y_m),
            0.0,
            self.half_length_m,
            self.half_width_m,
        )


class SupportPolygon(NamedTuple):
    """A convex support area over [t_start_s, t_end_s): {p : nᵢ · p ≤ bᵢ}, and its ZMP
    reference (centre_x_m, centre_y_m).

    ``normals`` are the outward unit normals (nᵢₓ, nᵢᵧ) of its edges, ``offsets_m`` the bᵢ
    [m] (world frame), at most ``MAX_SUPPORT_EDGES`` of them.
    """

    t_start_s: float
    t_end_s: float
    centre_x_m: float
    centre_y_m: float
    normals: tuple[tuple[float, float], ...]
    offsets_m: tuple[float, ...]

    def margin_m(self, xy_m: ArrayLike) -> float:
        """minᵢ (bᵢ − nᵢ · p) [m]: inside, the distance of ``xy_m`` to the boundary;
        outside, minus its largest distance beyond an edge line (negative)."""
        point = np.asarray(xy_m, dtype=np.float64)
        return float(np.min(np.asarray(self.offsets_m) - np.asarray(self.normals) @ point))

    def contains(self, xy_m: ArrayLike, margin_m: float = 0.0, tol_m: float = 0.0) -> bool:
        """True if ``xy_m`` is inside the polygon shrunk by ``margin_m``, within ``tol_m``."""
        return self.margin_m(xy_m) >= margin_m - tol_m


Support = SupportRectangle | SupportPolygon
"""A support area :meth:`MpcWalkingGenerator.set_supports` accepts."""

ZmpOffsets = Callable[[FloatArray, FloatArray, FloatArray], FloatArray]
"""Δ(times (S,) s, CoM (S, 2) m, CoM acceleration (S, 2) m/s²) → (S, 2) m: a known offset of
the robot's ZMP from the cart-table's at each instant, given the CoM there
(:meth:`MpcWalkingGenerator.step`)."""


def rectangle_polygon(
    t_start_s: float,
    t_end_s: float,
    centre_xy_m: ArrayLike,
    yaw_rad: float,
    half_length_m: float,
    half_width_m: float,
) -> SupportPolygon:
    """The rectangle centre ± (half_length_m, half_width_m) along its axes, turned by
    ``yaw_rad`` about its centre: normals ±(cos ψ, sin ψ), ±(−sin ψ, cos ψ), offsets
    n · centre + the half extent along n."""
    centre = _finite_array(centre_xy_m, (XY_DIM,), "centre_xy_m")
    if not math.isfinite(yaw_rad):
        raise ValueError(f"yaw_rad must be finite, got {yaw_rad!r}")
    for value, name in ((half_length_m, "half_length_m"), (half_width_m, "half_width_m")):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    axes = np.array([[c, s], [-s, c], [-c, -s], [s, -c]])
    halves = np.array([half_length_m, half_width_m, half_length_m, half_width_m])
    offsets = axes @ centre + halves
    return SupportPolygon(
        float(t_start_s),
        float(t_end_s),
        float(centre[0]),
        float(centre[1]),
        tuple((float(n[0]), float(n[1])) for n in axes),
        tuple(float(b) for b in offsets),
    )


def _cross(o: FloatArray, a: FloatArray, b: FloatArray) -> float:
    """z of (a − o) × (b − o): > 0 if o → a → b turns left."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def convex_hull(points_m: ArrayLike) -> FloatArray:
    """The vertices (h, 2) of the convex hull of ``points_m`` (n, 2), counter-clockwise,
    collinear and repeated points dropped (Andrew's monotone chain)."""
    points = np.asarray(points_m, dtype=np.float64)
    if points.ndim != XY_DIM or points.shape[1] != XY_DIM or not np.isfinite(points).all():
        raise ValueError(f"points_m must be finite, of shape (n, 2), got {points_m!r}")
    ordered = points[np.lexsort((points[:, 1], points[:, 0]))]
    chains: list[list[FloatArray]] = []
    for sweep in (ordered, ordered[::-1]):  # the lower chain, then the upper one
        chain: list[FloatArray] = []
        for point in sweep:
            while len(chain) >= XY_DIM and _cross(chain[-2], chain[-1], point) <= HULL_TOL_M2:
                chain.pop()
            chain.append(point)
        chains.append(chain[:-1])  # each chain's last point starts the other
    hull = np.array(chains[0] + chains[1])
    if len(hull) < MIN_POLYGON_EDGES:
        raise ValueError(f"points_m must span an area, got {points_m!r}")
    return hull


def hull_polygon(
    t_start_s: float, t_end_s: float, centre_xy_m: ArrayLike, points_m: ArrayLike
) -> SupportPolygon:
    """The convex hull of ``points_m`` (n, 2) over [t_start_s, t_end_s) as half-planes: for
    each counter-clockwise edge v_j → v_{j+1}, the outward normal n = (d_y, −d_x)/‖d‖ of
    d = v_{j+1} − v_j and the offset b = n · v_j."""
    centre = _finite_array(centre_xy_m, (XY_DIM,), "centre_xy_m")
    vertices = convex_hull(points_m)
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.column_stack([edges[:, 1], -edges[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, vertices)
    return SupportPolygon(
        float(t_start_s),
        float(t_end_s),
        float(centre[0]),
        float(centre[1]),
        tuple((float(n[0]), float(n[1])) for n in normals),
        tuple(float(b) for b in offsets),
    )


def sole_corners(footprint: Footprint, half_length_m: float, half_width_m: float) -> FloatArray:
    """The 4 corners (4, 2) [m] of the sole rectangle on ``footprint`` (turned by its yaw)."""
    c, s = math.cos(footprint.yaw_rad), math.sin(footprint.yaw_rad)
    local = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]) * [
        half_length_m,
        half_width_m,
    ]
    return local @ np.array([[c, s], [-s, c]]) + [footprint.x_m, footprint.y_m]


@lru_cache(maxsize=REGION_CACHE_SIZE)
def _feet_region(
    feet: tuple[Footprint, ...], half_length_m: float, half_width_m: float
) -> SupportPolygon:
    """The support polygon of ``feet`` (one: its rotated sole; two: the hull of both), over
    [0, 0) — the caller sets the times. Cached: the planner asks again every cycle."""
    centre = np.mean([(f.x_m, f.y_m) for f in feet], axis=0)
    if len(feet) == 1:
        (foot,) = feet
        return rectangle_polygon(0.0, 0.0, centre, foot.yaw_rad, half_length_m, half_width_m)
    corners = np.vstack([sole_corners(f, half_length_m, half_width_m) for f in feet])
    return hull_polygon(0.0, 0.0, centre, corners)


def _region(
    t_start_s: float, t_end_s: float, feet: Sequence[Footprint], half_l: float, half_w: float
) -> SupportPolygon:
    """The support polygon of ``feet`` over [t_start_s, t_end_s)."""
    key = tuple(replace(f, t_s=0.0) for f in feet)  # the area does not depend on the time
    return _feet_region(key, half_l, half_w)._replace(t_start_s=t_start_s, t_end_s=t_end_s)


def support_schedule(
    footprints: Sequence[Footprint],
    t_s: float,
    step_period_s: float,
    double_support_ratio: float,
    horizon_s: float,
    *,
    sole_length_m: float = HRP2_SOLE_LENGTH_M,
    sole_width_m: float = HRP2_SOLE_WIDTH_M,
) -> list[SupportPolygon]:
    """The support polygons (unshrunk soles) covering [t_s, t_s + horizon_s).

    ``footprints`` are in planting order (``Footprint.t_s`` non-decreasing); the first two are
    the initial stance. With D = ``double_support_ratio`` · ``step_period_s``:

    - initial stance: both first feet, from min(t_s, t_0) until t_1 + D;
    - for each later footprint i: single support on footprint i−1 over [t_{i−1} + D, t_i),
      then double support on footprints i−1 and i over [t_i, t_i + D);
    - the last double support (the final stance) lasts at least until t_s + horizon_s.

    Single support: the sole rectangle around the support foot's centre, turned by its yaw;
    double support: the convex hull of both turned soles (module docstring). Any yaws.
    """
    prints = list(footprints)
    if len(prints) < XY_DIM or not all(isinstance(f, Footprint) for f in prints):
        raise ValueError(f"footprints must be at least 2 Footprint, got {footprints!r}")
    times = np.array([f.t_s for f in prints], dtype=np.float64)
    coords = np.array([(f.x_m, f.y_m, f.yaw_rad) for f in prints], dtype=np.float64)
    if not (np.isfinite(times).all() and np.isfinite(coords).all()):
        raise ValueError("footprints must be finite")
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

    t_end = t_s + horizon
    regions = [_region(min(t_s, times[0]), times[1] + double_s, prints[:2], half_l, half_w)]
    for i in range(2, len(prints)):
        if times[i - 1] + double_s >= t_end:  # beyond the horizon: not needed
            break
        regions.append(
            _region(times[i - 1] + double_s, times[i], prints[i - 1 : i], half_l, half_w)
        )
        regions.append(
            _region(times[i], times[i] + double_s, prints[i - 1 : i + 1], half_l, half_w)
        )
    last = regions[-1]
    if last.t_start_s < t_end:
        regions[-1] = last._replace(t_end_s=max(last.t_end_s, t_end))
    return [
        r for r in regions if r.t_end_s > r.t_start_s and r.t_end_s > t_s and r.t_start_s < t_end
    ]


class HalfPlanes(NamedTuple):
    """The margin-shrunk support polygons at n instants: nᵢ · p ≤ bᵢ for every i."""

    normals: FloatArray
    """(n, K, 2) outward unit normals (zero in the void padding rows)."""
    offsets_m: FloatArray
    """(n, K) offsets bᵢ − μ [m] (+∞ in the void padding rows)."""

    def margins_m(self, xy_m: ArrayLike) -> FloatArray:
        """(n,) minᵢ (bᵢ − μ − nᵢ · p) [m] of the points ``xy_m`` (n, 2): ≥ 0 inside."""
        points = np.asarray(xy_m, dtype=np.float64).reshape(-1, XY_DIM)
        return np.min(self.offsets_m - np.einsum("nkj,nj->nk", self.normals, points), axis=1)


class _Sampling(NamedTuple):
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


def polygon_area_m2(normals: ArrayLike, offsets_m: ArrayLike) -> float:
    """The area [m²] of the bounded polygon {p : nᵢ · p ≤ bᵢ}: its vertices are the pairwise
    intersections of the edge lines that satisfy every half-plane; their hull's shoelace sum.
    (0 for an empty or degenerate polygon.)"""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, XY_DIM)
    b = np.asarray(offsets_m, dtype=np.float64).reshape(-1)
    points = []
    for i in range(len(b)):
        for k in range(i + 1, len(b)):
            pair = n[[i, k]]
            if abs(np.linalg.det(pair)) < UNIT_NORMAL_TOL:
                continue
            point = np.linalg.solve(pair, b[[i, k]])
            if np.all(n @ point <= b + AREA_VERTEX_TOL_M):
                points.append(point)
    if len(points) < MIN_POLYGON_EDGES:
        return 0.0
    try:
        hull = convex_hull(np.array(points))
    except ValueError:  # collinear: no area
        return 0.0
    x, y = hull[:, 0], hull[:, 1]
    return float(HALF * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


@lru_cache(maxsize=REGION_CACHE_SIZE)
def _cached_area(normals: tuple[tuple[float, float], ...], offsets: tuple[float, ...]) -> float:
    """:func:`polygon_area_m2`, remembered (the planner gives the same polygons every cycle)."""
    return polygon_area_m2(normals, offsets)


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
        self._first_steps = config.first_interval_steps()
        self._samplings: dict[int, _Sampling] = {}
        base = self._sampling(self._first_steps)  # the regular grid: N × T_mpc
        self._h = ca.DM(base.hessian)
        n_samples = base.sample_of_row.size
        self.n_constraint_rows = n_samples * MAX_SUPPORT_EDGES
        """S · K rows of A: K half-planes per constrained sample."""
        # A's nonzeros: row (s, i) has r_s n_x at column σ(s) and r_s n_y at m + σ(s).
        rows = np.repeat(np.arange(self.n_constraint_rows), XY_DIM)
        columns = np.repeat(base.sample_of_row, MAX_SUPPORT_EDGES * XY_DIM)
        columns = columns + np.tile([0, m], self.n_constraint_rows)
        self._a_sparsity = ca.Sparsity.triplet(
            self.n_constraint_rows, XY_DIM * m, rows.tolist(), columns.tolist()
        )
        self._a_order = np.lexsort((rows, columns))  # (s, i, axis) order → CasADi's (CCS)
        self._solver = ca.conic(
            "mpc",
            "daqp",
            {"h": self._h.sparsity(), "a": self._a_sparsity},
            {"error_on_fail": False},
        )
        # Called through CasADi's buffers (nonzeros read and written in place): converting
        # the ~600 numbers of A, g and the bounds to DM each cycle would cost more than DAQP.
        self._qp_in = {
            name: np.zeros(self._solver.nnz_in(i)) for i, name in enumerate(self._solver.name_in())
        }
        self._qp_out = {
            name: np.zeros(self._solver.nnz_out(i))
            for i, name in enumerate(self._solver.name_out())
        }
        self._qp_in["h"][:] = base.hessian.ravel(order="F")  # dense: CasADi's column order
        self._qp_in["lba"][:] = -np.inf
        self._qp_in["lbx"][:] = -np.inf
        self._qp_in["ubx"][:] = np.inf
        self._qp_buffer, self._qp_evaluate = bind_buffer(
            self._solver, list(self._qp_in.values()), list(self._qp_out.values())
        )
        self._schedule: list[SupportPolygon] = []
        self._starts_s = np.zeros(0)
        self._centres = np.zeros((0, XY_DIM))
        self._normals = np.zeros((0, MAX_SUPPORT_EDGES, XY_DIM))
        self._offsets = np.zeros((0, MAX_SUPPORT_EDGES))
        self._areas = np.zeros(0)
        self._ends_s = np.zeros(0)
        self._ramp_from = np.zeros((0, XY_DIM))
        self._ramp_to = np.zeros((0, XY_DIM))
        self._row_offsets = np.zeros((base.constraint_offsets_s.size, XY_DIM))
        """Δ at this cycle's constrained instants (S, 2) [m] (:meth:`step`)."""
        self.last_zmp_offsets_m = self._row_offsets.copy()
        """Δ of the last cycle's constrained instants (S, 2) [m] (zero without zmp_offsets)."""
        self._plan: FloatArray | None = None
        self._plan_offsets_s = base.sample_offsets_s
        self._plan_t_s = 0.0
        self.last_solve_s = math.nan
        """Wall time of the last QP call (A from the normals, the buffers, DAQP) [s]."""
        self.solve_times_s: list[float] = []
        """Wall time of every QP call [s]."""
        self.infeasible_count = 0
        """Cycles where DAQP failed (with the fallback margin too, if any) and the shifted
        previous plan was applied."""
        self.relaxed_count = 0
        """Cycles solved only with ``MpcConfig.fallback_margin_m`` (not counted above)."""
        self.last_margin_m = config.safety_margin_m
        """The margin μ of the last cycle's applied solution [m]."""
        self.last_first_interval_s = base.sample_offsets_s[0]
        """T_0 of the last cycle's QP (shorter than T_mpc when aligned to a phase change) [s]."""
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

    def set_supports(self, schedule: Sequence[Support]) -> None:
        """Set the support areas (ordered by start time; e.g. :func:`support_schedule`):
        :class:`SupportPolygon` of 3 to ``MAX_SUPPORT_EDGES`` edges, or
        :class:`SupportRectangle` (converted).

        A sample time is given the last area started at or before it: the first holds
        before the schedule starts, the last after it ends.
        """
        areas = list(schedule)
        if not areas or not all(isinstance(r, SupportRectangle | SupportPolygon) for r in areas):
            raise ValueError(
                f"schedule must be a non-empty list of SupportPolygon or SupportRectangle, "
                f"got {areas}"
            )
        polygons = [a.to_polygon() if isinstance(a, SupportRectangle) else a for a in areas]
        n = len(polygons)
        times = np.array([(p.t_start_s, p.t_end_s) for p in polygons], dtype=np.float64)
        centres = np.array([(p.centre_x_m, p.centre_y_m) for p in polygons], dtype=np.float64)
        normals = np.zeros((n, MAX_SUPPORT_EDGES, XY_DIM))
        offsets = np.full((n, MAX_SUPPORT_EDGES), np.inf)
        real = np.zeros((n, MAX_SUPPORT_EDGES), dtype=bool)  # not a void padding row
        for j, polygon in enumerate(polygons):
            edges = len(polygon.offsets_m)
            if not (MIN_POLYGON_EDGES <= edges <= MAX_SUPPORT_EDGES) or np.shape(
                polygon.normals
            ) != (edges, XY_DIM):
                raise ValueError(
                    f"schedule polygons must have {MIN_POLYGON_EDGES} to {MAX_SUPPORT_EDGES} "
                    f"normals (x, y) and as many offsets, got {polygon}"
                )
            normals[j, :edges] = polygon.normals
            offsets[j, :edges] = polygon.offsets_m
            real[j, :edges] = True
        finite = np.isfinite(centres).all() and np.isfinite(normals).all()
        if not (finite and np.isfinite(offsets[real]).all()):
            raise ValueError("schedule polygons must have finite centres, normals and offsets")
        if not np.allclose(np.linalg.norm(normals[real], axis=1), 1.0, atol=UNIT_NORMAL_TOL):
            raise ValueError("schedule polygons' normals must be unit vectors")
        if not np.isfinite(times).all():
            raise ValueError("schedule polygons must have finite times")
        if np.any(times[:, 1] <= times[:, 0]) or np.any(np.diff(times[:, 0]) < 0.0):
            raise ValueError("schedule areas must have t_end_s > t_start_s, ordered by start")
        self._schedule = polygons
        self._starts_s = times[:, 0]
        self._areas = np.array([_cached_area(p.normals, p.offsets_m) for p in polygons])
        # The ZMP reference: the area's centre, except in a double support between two
        # single supports (an area larger than both neighbours): from the previous area's
        # centre to the next one's, linearly over the area's time (as the preview's).
        self._ramp_from, self._ramp_to = centres.copy(), centres.copy()
        self._ends_s = times[:, 1]
        if n > MIN_POLYGON_EDGES - 1:
            inner = np.arange(1, n - 1)
            between = (self._areas[inner] > self._areas[inner - 1]) & (
                self._areas[inner] > self._areas[inner + 1]
            )
            ramped = inner[between]
            self._ramp_from[ramped] = centres[ramped - 1]
            self._ramp_to[ramped] = centres[ramped + 1]
        self._centres, self._normals, self._offsets = centres, normals, offsets

    def _indices(self, times_s: ArrayLike) -> NDArray[np.intp]:
        """The schedule's area in force at each of ``times_s``."""
        if not self._schedule:
            raise RuntimeError("set_supports() must be called before using the generator")
        times = np.atleast_1d(np.asarray(times_s, dtype=np.float64)) + TIME_TOL_S
        return np.clip(np.searchsorted(self._starts_s, times, side="right") - 1, 0, None)

    def regions_at(self, times_s: ArrayLike) -> tuple[FloatArray, HalfPlanes]:
        """The ZMP references (n, 2) [m] (the areas' centres) and the margin-shrunk support
        polygons (:class:`HalfPlanes`) at ``times_s``."""
        idx = self._indices(times_s)
        shrunk = self._offsets[idx] - self.config.safety_margin_m  # +∞ stays +∞
        return self._centres[idx], HalfPlanes(self._normals[idx], shrunk)

    rectangles_at = regions_at
    """The former name of :meth:`regions_at` (its first element, the centres, unchanged)."""

    def region_at(self, t_s: float) -> SupportPolygon:
        """The support polygon (unshrunk) in force at ``t_s``."""
        return self._schedule[int(self._indices(t_s)[0])]

    rectangle_at = region_at
    """The former name of :meth:`region_at`."""

    def _sampling(self, first_steps: int) -> _Sampling:
        """The QP's matrices with T_0 = min(j · dt, T_mpc), j = ``first_steps`` (cached: J
        of them at most)."""
        cached = self._samplings.get(first_steps)
        if cached is not None:
            return cached
        cfg = self.config
        first = min(first_steps * cfg.control_period_s, cfg.mpc_period_s)
        if first_steps >= self._first_steps:
            first = cfg.mpc_period_s
        intervals = cfg.intervals_s(first)
        mats = prediction_matrices(intervals, self.com_height_m, self.gravity_m_s2)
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
        scale = float(self._c @ self._b_dt) / mats.pzu[0, 0]
        sample_of_row = np.concatenate([[0], np.arange(m)])
        row_scale = np.concatenate([[scale], np.ones(m)])
        control_row = self._c @ self._a_dt - scale * mats.pzx[0]
        row_state = np.vstack([control_row, np.zeros((m, STATE_DIM))])
        constraint_offsets = np.concatenate([[cfg.control_period_s], offsets])
        sampling = _Sampling(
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
        self._samplings[first_steps] = sampling
        return sampling

    def _first_steps_at(self, t_s: float) -> int:
        """j of T_0 = j · dt at ``t_s``: the next phase change (the next area's start after
        t + dt / 2) on a sample instant, t + T_0 + k T_mpc; J (T_0 = T_mpc) without a
        change ahead."""
        dt = self.config.control_period_s
        later = self._starts_s[self._starts_s > t_s + BOUNDARY_FRACTION * dt]
        if later.size == 0:
            return self._first_steps
        ahead = float(later[0]) - t_s
        steps = round((ahead % self.config.mpc_period_s) / dt)
        if steps <= 0 or steps >= self._first_steps:
            return self._first_steps
        return int(steps)

    def _sample_indices(self, times_s: FloatArray) -> NDArray[np.intp]:
        """The area of each sample instant: at a phase change (within dt/2), the smaller of
        the areas just before and just after it — for the nested areas of a walk (a sole
        inside the hull of both), their intersection."""
        half = BOUNDARY_FRACTION * self.config.control_period_s
        before = self._indices(times_s - half)
        after = self._indices(times_s + half)
        return np.where(self._areas[before] < self._areas[after], before, after)

    def _references(self, times_s: FloatArray, idx: NDArray[np.intp]) -> FloatArray:
        """The ZMP references (n, 2) at ``times_s`` in the areas ``idx``: their centres, or
        the linear ramp of a double support (:meth:`set_supports`)."""
        start, end = self._starts_s[idx], self._ends_s[idx]
        share = np.clip((times_s - start) / np.maximum(end - start, TIME_TOL_S), 0.0, 1.0)
        return self._ramp_from[idx] + share[:, None] * (self._ramp_to[idx] - self._ramp_from[idx])

    def _solve(self, t_s: float, margin_m: float, sampling: _Sampling) -> FloatArray | None:
        """The 2m jerks (x then y) of the QP at ``t_s`` with the margin μ = ``margin_m``, or
        None if DAQP failed."""
        cfg = self.config
        sample_times = t_s + sampling.sample_offsets_s
        sample_idx = self._sample_indices(sample_times)
        # Δ of the samples: the constrained instants less t + dt (if constrained)
        sample_delta = self._row_offsets[-sampling.sample_offsets_s.size :]
        centres = self._references(sample_times, sample_idx) - sample_delta
        free = sampling.pzx @ self._state  # (N, 2) f: the samples' ZMPs with zero jerk
        gradient = -(sampling.jerk_cost @ free + sampling.zmp_weights[:, None] * centres)
        control_idx = self._indices(t_s + cfg.control_period_s)
        area_idx = np.concatenate([control_idx, sample_idx])
        normals = self._normals[area_idx]  # (S, K, 2)
        # n · (p + Δ) ≤ b − μ (+∞ stays +∞: the void rows' normals are 0)
        offsets = (
            self._offsets[area_idx]
            - margin_m
            - np.einsum("skj,sj->sk", self._normals[area_idx], self._row_offsets)
        )
        if sampling.sample_offsets_s[0] <= cfg.control_period_s + TIME_TOL_S:
            offsets[0] = np.inf  # t + dt is the sample 0 itself: its rows are void
        state_part = sampling.row_state @ self._state  # (S, 2): D_s x̂
        upper = offsets - np.einsum("skj,sj->sk", normals, state_part)
        start = time.perf_counter()
        qp = self._qp_in
        values = (sampling.row_scale[:, None, None] * normals).ravel()
        qp["uba"][:] = upper.ravel()
        np.take(values, self._a_order, out=qp["a"])
        qp["g"][:] = gradient.T.ravel()
        qp["h"][:] = sampling.hessian.ravel(order="F")
        try:
            self._qp_evaluate()
            status = int(self._qp_buffer.stats()["return_status"])
        except RuntimeError as error:  # CasADi's ill-posed-problem checks
            LOGGER.warning("MPC QP at t = %.3f s raised: %s", t_s, error)
            status = 0
        self.last_solve_s = time.perf_counter() - start
        self.solve_times_s.append(self.last_solve_s)
        self.last_status = status
        if status < DAQP_SUCCESS_MIN_STATUS:
            return None
        zmps = self._qp_out["x"].reshape(XY_DIM, self.n_jerks).T
        jerks = (sampling.pzu_inv @ (zmps - free)).T.ravel()  # U = Q (Z − f), x then y
        return jerks if np.isfinite(jerks).all() else None

    def predicted_com(self, t_s: float, times_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The CoM (n, 2) [m] and its acceleration (n, 2) [m/s²] at ``times_s`` (increasing,
        after ``t_s``) from the current state under the previous plan's jerks
        (:meth:`_shifted_plan_jerk`, each interval's jerk taken at its middle; zero before
        any plan): x_{j+1} = A(T_j) x_j + B(T_j) u_j, the exact cart-table."""
        times = np.asarray(times_s, dtype=np.float64)
        state = self._state.copy()
        com = np.empty((times.size, XY_DIM))
        acc = np.empty((times.size, XY_DIM))
        previous = float(t_s)
        for j, t in enumerate(times):
            interval = float(t) - previous
            if interval > TIME_TOL_S:
                a, b, _ = cart_table(interval, self.com_height_m, self.gravity_m_s2)
                jerk = self._shifted_plan_jerk(previous + HALF * interval)
                state = a @ state + np.outer(b, jerk)
            com[j], acc[j] = state[POS], state[ACC]
            previous = float(t)
        return com, acc

    def _shifted_plan_jerk(self, t_s: float) -> FloatArray:
        """The previous plan's jerk (2,) in force at ``t_s`` (zero past its horizon)."""
        if self._plan is None:
            return np.zeros(XY_DIM)
        k = int(np.searchsorted(self._plan_offsets_s, t_s - self._plan_t_s, side="right"))
        if k >= self.n_jerks:
            return np.zeros(XY_DIM)
        return self._plan.reshape(XY_DIM, self.n_jerks)[:, k].copy()

    def step(
        self,
        t_s: float,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        safety_margin_m: float | None = None,
        zmp_offsets: ZmpOffsets | None = None,
    ) -> MpcOutput:
        """Advance from ``t_s`` to ``t_s`` + dt; return the state and model ZMP at t_s + dt.

        ``measured_com_xy`` [m] and ``measured_com_vel_xy`` [m/s], if given, replace the CoM
        position / velocity of the state first (the acceleration stays the model's).
        ``safety_margin_m`` [m], if given, is this cycle's margin μ instead of the config's
        (e.g. a smaller one while recovering from a push). If the QP is infeasible it is
        solved again with ``MpcConfig.fallback_margin_m`` when that is smaller
        (``relaxed_count``), and if that fails too the previous plan is applied
        (``infeasible_count``).

        ``zmp_offsets``, if given, is Δ of :data:`ZmpOffsets`: the robot's ZMP at the
        constrained instant s is p_s + Δ_s (e.g. the multibody ZMP of the swinging legs less
        the cart-table's), Δ_s evaluated on the CoM the previous plan predicts there
        (:meth:`predicted_com`; Δ depends on it only weakly). The QP then keeps p_s + Δ_s in
        the shrunk polygon and tracks p_k + Δ_k to the reference:

            n_{s,i} · p_s ≤ b_{s,i} − μ − n_{s,i} · Δ_s,     ‖Z − (Z_ref − Δ)‖² .
        """
        t = float(t_s)
        if not np.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        margin = self.config.safety_margin_m
        if safety_margin_m is not None:
            margin = float(safety_margin_m)
            smallest_half_m = HALF * min(self.config.sole_length_m, self.config.sole_width_m)
            if not (math.isfinite(margin) and 0.0 <= margin < smallest_half_m):
                raise ValueError(
                    f"safety_margin_m must be in [0, {smallest_half_m}), got {safety_margin_m!r}"
                )
        if measured_com_xy is not None:
            self._state[POS] = _finite_array(measured_com_xy, (XY_DIM,), "measured_com_xy")
        if measured_com_vel_xy is not None:
            self._state[VEL] = _finite_array(measured_com_vel_xy, (XY_DIM,), "measured_com_vel_xy")
        sampling = self._sampling(self._first_steps_at(t))
        self.last_first_interval_s = float(sampling.sample_offsets_s[0])
        self._row_offsets = np.zeros((sampling.constraint_offsets_s.size, XY_DIM))
        if zmp_offsets is not None:
            times = t + sampling.constraint_offsets_s
            com, acc = self.predicted_com(t, times)
            delta = np.asarray(zmp_offsets(times, com, acc), dtype=np.float64)
            if delta.shape != self._row_offsets.shape or not np.isfinite(delta).all():
                raise ValueError(f"zmp_offsets must give finite {self._row_offsets.shape} offsets")
            self._row_offsets = delta
        self.last_zmp_offsets_m = self._row_offsets.copy()
        jerks = self._solve(t, margin, sampling)
        fallback = self.config.fallback_margin_m
        if jerks is None and fallback is not None and fallback < margin:
            jerks = self._solve(t, fallback, sampling)
            if jerks is not None:
                self.relaxed_count += 1
                margin = fallback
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
            self.last_margin_m = margin
            self._plan, self._plan_t_s = jerks, t
            self._plan_offsets_s = sampling.sample_offsets_s
            jerk = jerks.reshape(XY_DIM, self.n_jerks)[:, 0].copy()
        self._state = self._a_dt @ self._state + np.outer(self._b_dt, jerk)
        return MpcOutput(
            self._state[POS].copy(),
            self._state[VEL].copy(),
            self._state[ACC].copy(),
            self.zmp_m,
        )


class StateFeedback:
    """What of the measured CoM state the MPC is reset by, per axis of a horizontal frame
    (forward, lateral: the feet's heading ψ), for one quantity (the position, or the velocity).

    With e = measured − model (world x, y), a slow estimate b of the bias of e (the multibody
    robot's CoM trails the cart-table's by a few centimetres while walking: not a push),

        b ← b + β (e − b),   β = 1 − exp(−dt / τ)        (first-order low-pass, τ = bias time),

    the deviation in the frame d = R(ψ)ᵀ (e − b), the dead zone δ and the gains κ = (κ_f, κ_l),
    the model is moved to model + R(ψ) κ ∘ sign(d) max(|d| − δ, 0): by (a share of) what the
    measurement is off beyond the bias and the dead zone. While the state is being reset, and
    while the caller says so (``hold_bias``), b is held (a push is not a bias). τ = 0
    estimates no bias (b = 0).
    """

    def __init__(
        self,
        dead_zone: float,
        bias_time_s: float,
        dt_s: float,
        gains: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        """``dead_zone`` δ (m or m/s), ``bias_time_s`` τ [s] (0: none), ``dt_s`` the period,
        ``gains`` (κ_f, κ_l) ∈ [0, 1]² the shares of the excess the model is moved by along
        and across the heading."""
        for value, name in ((dead_zone, "dead_zone"), (bias_time_s, "bias_time_s")):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        check_positive(dt_s, "dt_s")
        gain = np.asarray(gains, dtype=np.float64)
        if gain.shape != (XY_DIM,) or not np.all(np.isfinite(gain) & (gain >= 0) & (gain <= 1)):
            raise ValueError(f"gains must be two numbers in [0, 1], got {gains!r}")
        self.gains = gain
        self.dead_zone = float(dead_zone)
        self.bias_gain = 0.0 if bias_time_s == 0.0 else 1.0 - math.exp(-dt_s / bias_time_s)
        self.bias = np.zeros(XY_DIM)
        """b, the estimated bias of measured − model (world x, y)."""

    def reset_value(
        self,
        measured: ArrayLike | None,
        model: ArrayLike,
        hold_bias: bool = False,
        heading_rad: float = 0.0,
    ) -> FloatArray | None:
        """The value to reset the model's ``model`` to (None: no measurement, or nothing
        beyond the dead zone about the bias); the bias is updated unless ``hold_bias`` or a
        reset. ``heading_rad`` ψ: the frame of the gains."""
        if measured is None:
            return None
        base = np.asarray(model, dtype=np.float64)
        error = _finite_array(measured, (XY_DIM,), "measured") - base
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        rotation = np.array([[c, -s], [s, c]])
        deviation = rotation.T @ (error - self.bias)
        beyond = np.sign(deviation) * np.maximum(np.abs(deviation) - self.dead_zone, 0.0)
        if not np.any(beyond != 0.0):
            if not hold_bias:
                self.bias += self.bias_gain * (error - self.bias)
            return None
        excess = rotation @ (self.gains * beyond)
        return base + excess if np.any(excess != 0.0) else None
