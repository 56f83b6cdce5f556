"""The walking's support geometry: sole rectangles, convex hulls, half-planes, the schedule.

The support area of the feet at an instant is a convex polygon — the set of ZMPs the soles on
the floor can produce (:mod:`.mpc` keeps the ZMP in it, :func:`sides.slave.soles.support_polygon`
measures the simulated robot's margin to it).

Convex hull
===========
The convex hull of points p_1 … p_n in the plane is the smallest convex polygon holding them.
:func:`convex_hull` gives its vertices v_0 … v_{h−1} (h ≥ 3), which are input points:

- counter-clockwise: every turn is to the left, (v_{j+1} − v_j) × (v_{j+2} − v_{j+1}) > 0
  (indices mod h; a × b = a_x b_y − a_y b_x), so the signed area ½ Σ_j v_j × v_{j+1} is > 0;
- starting at the lexicographically smallest vertex (smallest x, then smallest y): the order
  Andrew's monotone chain gives;
- without collinear vertices: a vertex v_j whose distance to the line through its neighbours,

      d_j = |(v_{j+1} − v_{j−1}) × (v_j − v_{j−1})| / ‖v_{j+1} − v_{j−1}‖,

  is below the tolerance ε (``collinear_tol_m``) is dropped — the first such from the start,
  then again from the start, while more than 3 vertices are left. A dropped vertex is within ε
  of the new edge: the polygon loses a sliver less than ε thick. (If the starting vertex
  itself is dropped, the next one counter-clockwise starts.)

It is computed by Qhull (``scipy.spatial.ConvexHull``): its 2-D vertices are counter-clockwise
already and are rolled to start at the smallest one. Qhull leaves out the points on an edge
(exactly collinear) and those within its roundoff of one; ε then drops the near-collinear
ones. Points spanning no area (fewer than 3, or all on a line within Qhull's roundoff) raise
:class:`DegenerateHullError`.

ε per caller: the MPC's ``HULL_COLLINEAR_TOL_M`` = 1 nm, the robot's telemetry 1 µm (its
former hull's rule). The MPC's former hull (a monotone chain) dropped a corner whose cross
product with its chord was ≤ 1e-12 m², i.e. one within 1e-12 m² / ‖chord‖ of the chord:
≤ 7.2 pm for the soles' hulls (their chords are at least a sole's 0.138 m width), ≤ 1 nm for
any chord ≥ 1 mm. So 1 nm drops every corner that rule dropped; the corners it drops besides
are less than 1 nm off the line (10⁷ times below the safety margin) and would only give the QP
nearly duplicate rows. (That chain applied its tolerance while sweeping, so it also dropped
true corners when two points' x differed by less than about 7 pm — two soles side by side,
one 1e-15 m behind the other, lost a corner; Qhull does not.)

Half-plane form
===============
For each counter-clockwise edge v_j → v_{j+1}, with d = v_{j+1} − v_j, the interior is on the
left: the outward unit normal is d turned clockwise, n_j = (d_y, −d_x) / ‖d‖, and the offset
b_j = n_j · v_j. The polygon is then

    { p : n_j · p ≤ b_j,  j = 0 … h−1 },

and min_j (b_j − n_j · p) is the distance of an inside point p to the boundary
(:meth:`SupportPolygon.margin_m`). A rectangle centre c ± (a, b) along its axes turned by ψ has
n = ±(cos ψ, sin ψ), ±(−sin ψ, cos ψ) and b = n · c + a or b (:func:`rectangle_polygon`).

The walk's supports
===================
- Single support: the sole rectangle (HRP-2's 0.2172 × 0.138 m) around the support foot's
  centre, turned by the footprint's yaw ψ (4 edges).
- Double support: the convex hull of the two turned soles, at most ``MAX_SUPPORT_EDGES`` = 8
  edges (the hull of two quadrilaterals has at most their 8 corners as vertices). It is the
  support polygon of two flat feet itself — the set of ZMPs the two soles can produce — so
  the constraint is exact. A rectangle in the mean-yaw frame bounding both soles would be a
  superset: for staggered feet (any step forward) and for turned feet (a 0.3 rad step) its
  corners lie centimetres outside the hull, where the real robot would tip — margin the
  planner's 4.5 cm safety margin would be spent on.

The ZMP reference of an area is the centre of its feet: the support foot's centre in single
support, the two feet's midpoint in double support (both inside the polygon).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from sides.slave.walking.footsteps import Footprint, Side
from sides.slave.walking.preview import XY_DIM, FloatArray, _finite_array
from sides.slave.walking.stabilizer import check_positive

HRP2_SOLE_LENGTH_M: float = 0.2172
"""Length of HRP-2's sole rectangle (along the foot's x) [m]."""
HRP2_SOLE_WIDTH_M: float = 0.138
"""Width of HRP-2's sole rectangle (along the foot's y) [m]."""
RECTANGLE_EDGES: int = 4
"""Edges of a sole rectangle."""
MAX_SUPPORT_EDGES: int = 2 * RECTANGLE_EDGES
"""K, the most edges of a support polygon: the convex hull of two soles has at most their
8 corners as vertices."""
MIN_POLYGON_EDGES: int = 3
"""The fewest edges of a bounded polygon."""
HULL_COLLINEAR_TOL_M: float = 1e-9
"""ε of the MPC's hulls: a vertex this close to its neighbours' line is dropped [m] (module
docstring)."""
UNIT_NORMAL_TOL: float = 1e-9
"""Support polygons' normals must have a norm within this of 1 (and edge line pairs whose
normals' determinant is below it are parallel)."""
AREA_VERTEX_TOL_M: float = 1e-9
"""An edge lines' intersection this close outside a half-plane is a vertex of the polygon [m]."""
REGION_CACHE_SIZE: int = 256
"""Support polygons of footprints (and their areas) remembered (the planner asks every cycle
for the same)."""
HALF: float = 0.5
"""Half of a length (rectangle extents)."""


class DegenerateHullError(ValueError):
    """The points span no area: fewer than 3 of them, or all on a line (within roundoff)."""


def convex_hull(points_m: ArrayLike, collinear_tol_m: float = HULL_COLLINEAR_TOL_M) -> FloatArray:
    """The vertices (h, 2), h ≥ 3, of the convex hull of ``points_m`` (n, 2): input points,
    counter-clockwise from the lexicographically smallest, vertices closer than
    ``collinear_tol_m`` ε [m] to their neighbours' line dropped (module docstring).

    Raises :class:`DegenerateHullError` (a ValueError) if the points span no area, ValueError
    if they are not finite (n, 2)."""
    points = np.asarray(points_m, dtype=np.float64)
    if points.ndim != XY_DIM or points.shape[1] != XY_DIM or not np.isfinite(points).all():
        raise ValueError(f"points_m must be finite, of shape (n, 2), got {points_m!r}")
    if not (math.isfinite(collinear_tol_m) and collinear_tol_m >= 0.0):
        raise ValueError(f"collinear_tol_m must be finite and >= 0, got {collinear_tol_m!r}")
    if len(points) < MIN_POLYGON_EDGES:
        raise DegenerateHullError(f"points_m must span an area, got {points_m!r}")
    try:
        vertices = points[ConvexHull(points).vertices]  # counter-clockwise in 2-D
    except QhullError as error:  # flat: on a line within Qhull's roundoff
        raise DegenerateHullError(f"points_m must span an area, got {points_m!r}") from error
    start = int(np.lexsort((vertices[:, 1], vertices[:, 0]))[0])
    order = [*range(start, len(vertices)), *range(start)]
    xy = vertices.tolist()  # a handful of vertices: plain floats are quicker than arrays
    while len(order) > MIN_POLYGON_EDGES:
        for j, here in enumerate(order):
            (px, py), (hx, hy) = xy[order[j - 1]], xy[here]
            nx, ny = xy[order[(j + 1) % len(order)]]
            base = math.hypot(nx - px, ny - py)  # d_j = |chord × (v_j − v_{j−1})| / ‖chord‖
            if base > 0.0 and abs((nx - px) * (hy - py) - (ny - py) * (hx - px)) / base < (
                collinear_tol_m
            ):
                del order[j]
                break
        else:
            break
    return vertices[order]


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


class SupportRectangle(NamedTuple):
    """A world-axis-aligned support area over [t_start_s, t_end_s): centre ± half extents.

    Kept for hand-made schedules (:meth:`.mpc.CartTableMpc.set_supports` takes it and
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


Support = SupportRectangle | SupportPolygon
"""A support area :meth:`.mpc.CartTableMpc.set_supports` accepts."""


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


FootKey = tuple[float, float, float, Side]
"""A footprint without its time: (x_m, y_m, yaw_rad, side), :class:`Footprint`'s fields in
its order — two keys are equal exactly when the footprints with t_s = 0 are."""


@lru_cache(maxsize=REGION_CACHE_SIZE)
def _feet_region(
    keys: tuple[FootKey, ...], half_length_m: float, half_width_m: float
) -> SupportPolygon:
    """The support polygon of the feet ``keys`` (one: its rotated sole; two: the hull of
    both), over [0, 0) — the caller sets the times. Cached: the planner asks again every
    cycle (the area does not depend on the time: the key has none)."""
    feet = [Footprint(x, y, yaw, side, 0.0) for x, y, yaw, side in keys]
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
    key = tuple((f.x_m, f.y_m, f.yaw_rad, f.side) for f in feet)
    area = _feet_region(key, half_l, half_w)
    return SupportPolygon(t_start_s, t_end_s, *area[2:])  # ._replace of the two times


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
    # np.diff(times[1:]) is this difference of the shifted slices
    if (times[2:] - times[1:-1] < double_s).any() or times[1] < times[0]:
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
def cached_polygon_area_m2(
    normals: tuple[tuple[float, float], ...], offsets: tuple[float, ...]
) -> float:
    """:func:`polygon_area_m2`, remembered (the planner gives the same polygons every cycle)."""
    return polygon_area_m2(normals, offsets)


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
