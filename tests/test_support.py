"""Tests of the walking's support geometry (sides/slave/walking/support.py): the convex hull
against a brute-force reference, its collinear rule and degenerate inputs, the soles' hulls,
the half-plane form, the support schedule and the polygons' areas; the schedule padded to
the QP's rows (sides/slave/walking/mpc_model.py); and the robot's support polygon
(sides/slave/soles.py), which uses the same hull."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sides.slave.soles import support_hull as robot_hull
from sides.slave.soles import support_margin_m
from sides.slave.walking.footsteps import Footprint, footprint_after
from sides.slave.walking.mpc_model import PolygonRowsCache, padded_schedule
from sides.slave.walking.support import (
    HRP2_SOLE_LENGTH_M,
    HRP2_SOLE_WIDTH_M,
    HULL_COLLINEAR_TOL_M,
    MAX_SUPPORT_EDGES,
    DegenerateHullError,
    SupportPolygon,
    SupportRectangle,
    _feet_region,
    cached_polygon_area_m2,
    convex_hull,
    hull_polygon,
    polygon_area_m2,
    rectangle_polygon,
    sole_corners,
    support_schedule,
)

PERIOD, RATIO, WIDTH, STRIDE = 0.8, 0.2, 0.19, 0.2
INITIAL_DS = 1.6
HALF_L, HALF_W = HRP2_SOLE_LENGTH_M / 2, HRP2_SOLE_WIDTH_M / 2
N_RANDOM_SETS = 200
ROBOT_TOL_M = 1e-6
BACK_RIGHT, FRONT_RIGHT, FRONT_LEFT, BACK_LEFT = 2, 3, 0, 1  # sole_corners' rows (foot frame)


def walk_footprints() -> list[Footprint]:
    """Initial stance (double support until 1.6 s) and 6 steps of 0.2 m, the last closing."""
    double = RATIO * PERIOD
    prints = [
        Footprint(0.0, -WIDTH / 2, 0.0, "right", 0.0),
        Footprint(0.0, WIDTH / 2, 0.0, "left", INITIAL_DS - double),
    ]
    t, side = prints[-1].t_s, "right"
    for x in (STRIDE, 2 * STRIDE, 3 * STRIDE, 4 * STRIDE, 5 * STRIDE, 5 * STRIDE):
        t += PERIOD
        prints.append(Footprint(x, WIDTH / 2 if side == "left" else -WIDTH / 2, 0.0, side, t))
        side = "left" if side == "right" else "right"
    return prints


def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of (a − o) × (b − o)."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def reference_hull(points: np.ndarray) -> np.ndarray:
    """The hull by brute force: a → b is a counter-clockwise edge if every point is on its
    left or on the segment [a, b]; followed from the lexicographically smallest vertex."""
    pts = np.unique(points, axis=0)
    nxt = {}
    for a, b in itertools.permutations(pts, 2):
        d = b - a
        on_left = all(
            cross(a, b, p) > 0.0 or (cross(a, b, p) == 0.0 and 0.0 <= (p - a) @ d <= d @ d)
            for p in pts
        )
        if on_left:
            nxt[tuple(a)] = b
    start = min(nxt)
    hull, here = [np.array(start)], nxt[start]
    while tuple(here) != start:
        hull.append(here)
        here = nxt[tuple(here)]
    return np.array(hull)


def inside_margin_m(hull: np.ndarray, points: np.ndarray) -> float:
    """The least distance of ``points`` inside the CCW polygon ``hull`` (< 0: one outside)."""
    polygon = hull_polygon(0.0, 1.0, hull[0], hull)
    return min(polygon.margin_m(p) for p in points)


def check_hull(hull: np.ndarray, points: np.ndarray, tol_m: float = HULL_COLLINEAR_TOL_M) -> None:
    """Every vertex an input point, every input point inside or on the hull (within the
    collinear tolerance ``tol_m``: a dropped vertex is that close), strictly counter-clockwise
    turns, starting at the lexicographically smallest vertex."""
    assert len(hull) >= 3
    rows = {tuple(p) for p in points}
    assert all(tuple(v) in rows for v in hull)
    assert inside_margin_m(hull, points) >= -tol_m
    turns = [cross(hull[j - 1], hull[j], hull[(j + 1) % len(hull)]) for j in range(len(hull))]
    assert min(turns) > 0.0
    assert tuple(hull[0]) == min(tuple(v) for v in hull)


def random_point_sets() -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    sets = []
    for k in range(N_RANDOM_SETS):
        n = int(rng.integers(3, 30))
        if k % 3 == 0:
            sets.append(rng.uniform(-1.0, 1.0, (n, 2)))
        elif k % 3 == 1:
            sets.append(rng.normal(0.3, 0.2, (n, 2)) * 10.0 ** rng.uniform(-2, 2))
        else:  # on a grid: collinear and repeated points, exact arithmetic
            sets.append(rng.integers(0, 5, (n + 3, 2)).astype(float))
    return sets


def test_the_hull_equals_the_brute_force_reference_on_random_points():
    compared = 0
    for points in random_point_sets():
        try:
            expected = reference_hull(points)
        except ValueError:  # no edge found: all on a line
            expected = np.zeros((0, 2))
        if len(expected) < 3:
            with pytest.raises(DegenerateHullError, match="points_m"):
                convex_hull(points)
            continue
        for hull, tol_m in (
            (convex_hull(points), HULL_COLLINEAR_TOL_M),
            (robot_hull(points), ROBOT_TOL_M),
        ):
            np.testing.assert_array_equal(hull, expected)
            check_hull(hull, points, tol_m)
        compared += 1
    assert compared > 0.9 * N_RANDOM_SETS


def test_collinear_points_are_dropped():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    on_edges = np.array([[0.5, 0.0], [1.0, 0.25], [1.0, 0.75], [0.3, 1.0], [0.0, 0.5]])
    points = np.vstack([on_edges, square, [[0.5, 0.5]]])
    for hull in (convex_hull(points), robot_hull(points)):
        np.testing.assert_array_equal(hull, square)
    # a point 0.1 nm or 0.1 µm outside an edge: dropped by the tolerance only
    for off_m, tol_m in ((1e-10, 1e-9), (1e-7, ROBOT_TOL_M)):
        bumped = np.vstack([square, [[0.5, -off_m]]])
        np.testing.assert_array_equal(convex_hull(bumped, collinear_tol_m=tol_m), square)
        kept = convex_hull(bumped, collinear_tol_m=off_m / 10)
        np.testing.assert_array_equal(kept, [[0.0, 0.0], [0.5, -off_m], *square[1:]])
    np.testing.assert_array_equal(robot_hull(np.vstack([square, [[0.5, -1e-7]]])), square)
    # the smallest vertex dropped: the next one counter-clockwise starts
    np.testing.assert_array_equal(
        robot_hull(np.array([[-1e-7, 0.5], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])),
        square,
    )


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((0, 2)),
        [[0.3, 0.1]],
        [[0.3, 0.1], [0.3, 0.1], [0.3, 0.1]],
        [[0.0, 0.0], [1.0, 0.0]],
        [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.5, 0.5]],
        [[0.0, 0.0], [1.0, 0.0], [2.0, 1e-17]],  # flat within roundoff
    ],
)
def test_points_spanning_no_area(points):
    with pytest.raises(DegenerateHullError, match="must span an area"):
        convex_hull(points)
    # the robot: the smallest and largest points (fewer than 3), so no margin
    unique = np.unique(np.reshape(points, (-1, 2)), axis=0)
    hull = robot_hull(np.asarray(points, dtype=float).reshape(-1, 2))
    np.testing.assert_array_equal(hull, unique[[0, -1]] if len(unique) > 2 else unique)
    assert support_margin_m(hull, [0.0, 0.0]) == -math.inf


def test_a_polygon_of_no_area_has_area_zero():
    strip = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]  # x = 0, |y| <= 1: collinear
    assert polygon_area_m2(strip, (0.0, 0.0, 1.0, 1.0)) == 0.0
    assert polygon_area_m2(strip, (-0.1, 0.0, 1.0, 1.0)) == 0.0  # empty


@pytest.mark.parametrize(
    ("points", "collinear_tol_m"),
    [([0.0, 1.0], 1e-9), ([[0.0, 0.0], [1.0, 0.0], [0.0, math.nan]], 1e-9), ([[0, 0]] * 3, -1.0)],
)
def test_bad_hull_inputs_raise(points, collinear_tol_m):
    with pytest.raises(ValueError, match=r"points_m|collinear_tol_m") as raised:
        convex_hull(points, collinear_tol_m=collinear_tol_m)
    assert not isinstance(raised.value, DegenerateHullError)


def soles(*feet: Footprint) -> np.ndarray:
    return np.vstack([sole_corners(f, HALF_L, HALF_W) for f in feet])


def test_the_hull_of_two_soles_side_by_side_is_their_bounding_box():
    right = Footprint(0.0, -WIDTH / 2, 0.0, "right", 0.0)
    left = Footprint(0.0, WIDTH / 2, 0.0, "left", 0.0)
    corners = soles(right, left)
    box = corners[[BACK_RIGHT, FRONT_RIGHT, 4 + FRONT_LEFT, 4 + BACK_LEFT]]
    np.testing.assert_array_equal(
        box, [[-HALF_L, -0.164], [HALF_L, -0.164], [HALF_L, 0.164], [-HALF_L, 0.164]]
    )
    for hull in (convex_hull(corners), robot_hull(corners)):
        np.testing.assert_array_equal(hull, box)
    # turned alike (the inner corners collinear up to rounding): still 4 vertices
    for yaw in (0.3, -1.2, math.pi / 2, 2.5):
        turned = Footprint(0.4, -0.2, yaw, "right", 0.0)
        beside = footprint_after(turned, 0.0, WIDTH, 0.0, 1.0)
        corners = soles(turned, beside)
        for hull, tol_m in (
            (convex_hull(corners), HULL_COLLINEAR_TOL_M),
            (robot_hull(corners), ROBOT_TOL_M),
        ):
            assert len(hull) == 4
            check_hull(hull, corners, tol_m)
    # staggered by a step: a hexagon, without the box's far corners
    ahead = Footprint(STRIDE, WIDTH / 2, 0.0, "left", 0.0)
    corners = soles(right, ahead)
    hull = convex_hull(corners)
    np.testing.assert_array_equal(
        hull,
        corners[
            [BACK_RIGHT, FRONT_RIGHT, 4 + FRONT_RIGHT, 4 + FRONT_LEFT, 4 + BACK_LEFT, BACK_LEFT]
        ],
    )
    np.testing.assert_array_equal(robot_hull(corners), hull)


def test_two_soles_off_by_rounding_keep_every_corner():
    """The left sole 1e-15 m behind the right one (its back edge on the same line up to
    rounding): the hull is still the bounding box. (The monotone chain this replaces dropped
    the right sole's back corner here: its cross-product tolerance popped it.)"""
    for eps in (1e-15, -1e-15, 1e-13, 3e-12):
        right = Footprint(0.3, -WIDTH / 2, 0.0, "right", 0.0)
        left = Footprint(0.3 + eps, WIDTH / 2, 0.0, "left", 0.0)
        corners = soles(right, left)
        hull = convex_hull(corners)
        assert len(hull) == 4
        check_hull(hull, corners)
        polygon = hull_polygon(0.0, 1.0, (0.3, 0.0), corners)
        area = polygon_area_m2(polygon.normals, polygon.offsets_m)
        assert area == pytest.approx(2 * HALF_L * (WIDTH + 2 * HALF_W))


def test_the_hull_of_turned_soles_matches_the_reference():
    rng = np.random.default_rng(5)
    for _ in range(40):
        right = Footprint(
            *rng.uniform(-0.3, 0.3, 2), float(rng.uniform(-math.pi, math.pi)), "right", 0
        )
        left = footprint_after(
            right,
            float(rng.uniform(-0.3, 0.3)),
            float(rng.uniform(0.14, 0.3)),
            float(rng.uniform(-0.5, 0.5)),
            1.0,
        )
        corners = soles(right, left)
        hull = convex_hull(corners)
        assert len(hull) <= MAX_SUPPORT_EDGES
        check_hull(hull, corners)
        np.testing.assert_array_equal(hull, reference_hull(corners))


def test_convex_hull_of_two_turned_soles():
    right = Footprint(0.0, -WIDTH / 2, -0.35, "right", 0.0)
    left = Footprint(0.05, WIDTH / 2, 0.35, "left", 1.0)
    sched = support_schedule([right, left], 0.0, PERIOD, RATIO, 2.0)
    (hull,) = sched
    assert len(hull.offsets_m) <= MAX_SUPPORT_EDGES
    rng = np.random.default_rng(1)
    # every point of either sole is inside, and the hull is convex and counter-clockwise
    for foot in (right, left):
        sole = rectangle_polygon(0.0, 1.0, (foot.x_m, foot.y_m), foot.yaw_rad, HALF_L, HALF_W)
        c, s = math.cos(foot.yaw_rad), math.sin(foot.yaw_rad)
        rot = np.array([[c, -s], [s, c]])
        for local in rng.uniform(-1.0, 1.0, size=(50, 2)) * [HALF_L, HALF_W]:
            point = np.array([foot.x_m, foot.y_m]) + rot @ local
            assert sole.contains(point, tol_m=1e-12) and hull.contains(point, tol_m=1e-12)
    vertices = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0.0]]))
    assert vertices.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]  # inner and collinear out
    square = hull_polygon(0.0, 1.0, (0.5, 0.5), vertices)
    assert square.margin_m((0.5, 0.5)) == pytest.approx(0.5)
    assert square.margin_m((1.5, 0.5)) == pytest.approx(-0.5)


def test_the_half_planes_have_outward_unit_normals_through_the_vertices():
    rng = np.random.default_rng(2)
    for _ in range(20):
        points = rng.uniform(-1.0, 1.0, (12, 2))
        vertices = convex_hull(points)
        polygon = hull_polygon(0.0, 1.0, (0.0, 0.0), points)
        normals, offsets = np.array(polygon.normals), np.array(polygon.offsets_m)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-15)
        # edge j runs from vertex j to vertex j + 1: both on its line
        for v in (vertices, np.roll(vertices, -1, axis=0)):
            np.testing.assert_allclose(np.einsum("ij,ij->i", normals, v), offsets, atol=1e-15)
        centroid = vertices.mean(axis=0)
        assert np.all(offsets - normals @ centroid > 0.0)  # outward: the inside below b
        assert polygon_area_m2(normals, offsets) == pytest.approx(
            0.5 * sum(cross(vertices[0], a, b) for a, b in itertools.pairwise(vertices[1:]))
        )


def test_a_turned_sole_constrains_along_its_own_axes():
    """By hand: the single support on a right sole at (1, 2) turned 0.3 rad; points given
    in the sole's frame."""
    yaw, centre = 0.3, np.array([1.0, 2.0])
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    left = centre + rot @ [0.0, WIDTH]
    prints = [
        Footprint(*left, yaw, "left", 0.0),
        Footprint(*centre, yaw, "right", 0.5),
        Footprint(*(left + rot @ [STRIDE, 0.0]), yaw, "left", 1.5),
    ]
    sole = support_schedule(prints, 0.0, 1.0, 0.2, 2.0)[1]
    assert (sole.t_start_s, sole.t_end_s) == pytest.approx((0.7, 1.5))
    assert len(sole.offsets_m) == 4 and (sole.centre_x_m, sole.centre_y_m) == pytest.approx(centre)
    timed = sole._replace(t_start_s=0.7, t_end_s=1.5)
    assert timed == rectangle_polygon(0.7, 1.5, centre, yaw, HALF_L, HALF_W)
    inside = centre + rot @ [0.1, 0.06]  # 8.6 mm from the toe edge, 9 mm from the side
    assert sole.margin_m(inside) == pytest.approx(HALF_L - 0.1)
    assert sole.contains(inside) and not sole.contains(inside, margin_m=0.01)
    outside = centre + rot @ [0.1, 0.075]  # 6 mm beyond the side edge
    assert sole.margin_m(outside) == pytest.approx(HALF_W - 0.075)
    # (0.1, 0.06) along the world axes is 0.1133 m along the sole: inside the unturned
    # rectangle, outside the turned one
    world = centre + np.array([0.1, 0.06])
    assert SupportRectangle(0.0, 1.0, *centre, HALF_L, HALF_W).contains(world)
    assert sole.margin_m(world) == pytest.approx(HALF_L - (0.1 * c + 0.06 * s))
    assert not sole.contains(world)


def test_support_schedule_polygons():
    prints = walk_footprints()
    sched = support_schedule(prints, 0.0, PERIOD, RATIO, 1.6)
    assert len(sched) == 1 and sched[0].t_end_s == pytest.approx(INITIAL_DS)
    stance = sched[0]  # feet side by side: the hull is their bounding box
    assert len(stance.offsets_m) == 4
    assert stance.margin_m((0.0, WIDTH / 2 + HALF_W - 0.01)) == pytest.approx(0.01)
    assert stance.margin_m((0.0, -WIDTH / 2 - HALF_W - 0.01)) == pytest.approx(-0.01)
    sched = support_schedule(prints, 1.7, PERIOD, RATIO, 1.0)
    single = sched[0]
    assert (single.centre_x_m, single.centre_y_m) == pytest.approx((0.0, WIDTH / 2))
    assert single.margin_m((0.0, WIDTH / 2)) == pytest.approx(HALF_W)
    assert single.contains((HALF_L - 1e-3, WIDTH / 2)) and not single.contains((HALF_L + 1e-3, 0.1))
    double = sched[1]
    assert double.t_start_s == pytest.approx(INITIAL_DS + PERIOD - RATIO * PERIOD)
    assert double.centre_x_m == pytest.approx(STRIDE / 2)
    assert double.t_end_s - double.t_start_s == pytest.approx(RATIO * PERIOD)
    # staggered feet: a hexagon, without the bounding box's far corners
    assert len(double.offsets_m) == 6
    assert double.contains((STRIDE + HALF_L - 1e-3, -WIDTH / 2)) and double.contains(
        (-HALF_L + 1e-3, WIDTH / 2)
    )
    assert not double.contains((-HALF_L + 1e-3, -WIDTH / 2 - HALF_W + 1e-3))
    assert sched[-1].t_end_s >= 2.7 - 1e-12


def test_the_whole_walk_alternates_soles_and_hulls():
    sched = support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 10.0)
    edges = [len(r.offsets_m) for r in sched]
    # stance, then (single sole, staggered hull) per step; the closing step ends side by side
    assert edges == [4] + [4, 6] * 5 + [4, 4]
    starts = [r.t_start_s for r in sched]
    assert starts == sorted(starts)
    for before, after in itertools.pairwise(sched):
        assert after.t_start_s == pytest.approx(before.t_end_s)


def test_polygon_area_of_a_turned_sole_and_of_a_hull():
    sole = rectangle_polygon(0.0, 1.0, (0.3, -0.2), 0.4, HALF_L, HALF_W)
    assert polygon_area_m2(sole.normals, sole.offsets_m) == pytest.approx(4 * HALF_L * HALF_W)
    stance = support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 1.0)[0]
    area = polygon_area_m2(stance.normals, stance.offsets_m)
    assert area == pytest.approx(2 * HALF_L * (WIDTH + 2 * HALF_W))
    assert cached_polygon_area_m2(stance.normals, stance.offsets_m) == area


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: support_schedule(walk_footprints()[:1], 0.0, PERIOD, RATIO, 1.0), "footprints"),
        (lambda: support_schedule(walk_footprints(), 0.0, -PERIOD, RATIO, 1.0), "step_period_s"),
        (
            lambda: support_schedule(walk_footprints(), 0.0, PERIOD, 1.5, 1.0),
            "double_support_ratio",
        ),
        (lambda: support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 0.0), "horizon_s"),
        (
            lambda: support_schedule(
                [Footprint(0, 0, math.nan, "right", 0), Footprint(0, 0.2, 0, "left", 1)],
                0.0,
                PERIOD,
                RATIO,
                1.0,
            ),
            "footprints",
        ),
        (lambda: rectangle_polygon(0.0, 1.0, (0.0, 0.0), 0.0, -0.1, 0.1), "half_length_m"),
        (lambda: rectangle_polygon(0.0, 1.0, (0.0, 0.0), math.inf, 0.1, 0.1), "yaw_rad"),
        (lambda: rectangle_polygon(0.0, 1.0, (0.0,), 0.0, 0.1, 0.1), "centre_xy_m"),
        (lambda: convex_hull([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), "points_m"),
        (lambda: convex_hull([0.0, 1.0]), "points_m"),
        (lambda: SupportRectangle(0.0, 1.0, 0.0, 0.0, -0.1, 0.1).to_polygon(), "extents"),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def _padded_reference(polygons: list[SupportPolygon]) -> tuple[np.ndarray, ...]:
    """The (n, K, 2) normals, (n, K) offsets and (n,) areas the way :func:`padded_schedule`
    first built them: one array filled polygon by polygon."""
    n = len(polygons)
    normals = np.zeros((n, MAX_SUPPORT_EDGES, 2))
    offsets = np.full((n, MAX_SUPPORT_EDGES), np.inf)
    for j, polygon in enumerate(polygons):
        normals[j, : len(polygon.offsets_m)] = polygon.normals
        offsets[j, : len(polygon.offsets_m)] = polygon.offsets_m
    areas = np.array([cached_polygon_area_m2(p.normals, p.offsets_m) for p in polygons])
    return normals, offsets, areas


def _random_footprints(rng: np.random.Generator) -> list[Footprint]:
    """A random walk's footprints: the stance, then turned steps, as the planner places them."""
    prints = [
        Footprint(0.0, -WIDTH / 2, 0.0, "right", 0.0),
        Footprint(0.0, WIDTH / 2, 0.0, "left", INITIAL_DS - RATIO * PERIOD),
    ]
    for _ in range(8):
        last = prints[-1]
        prints.append(
            footprint_after(
                last,
                float(rng.uniform(-0.05, 0.25)),
                (-1.0 if last.side == "left" else 1.0) * WIDTH,
                float(rng.uniform(-0.3, 0.3)),
                t_s=last.t_s + PERIOD,
            )
        )
    return prints


def test_the_padded_schedule_is_the_filled_arrays_to_the_bit():
    """On random walks' schedules (each asked again, as the planner does every cycle: the
    rows then come from the cache) and on hand-made rectangles, the padded normals, offsets
    and areas equal the arrays filled polygon by polygon to the bit."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        prints = _random_footprints(rng)
        for t in (0.0, 2.0, 2.0, 3.3):
            schedule = support_schedule(prints, t, PERIOD, RATIO, 1.6)
            padded = padded_schedule(schedule)
            normals, offsets, areas = _padded_reference(padded.polygons)
            assert padded.normals.tobytes() == normals.tobytes()
            assert padded.offsets_m.tobytes() == offsets.tobytes()
            assert padded.areas_m2.tobytes() == areas.tobytes()
    boxes = [
        SupportRectangle(0.0, 1.0, 0.0, 0.0, 0.1, 0.05),
        SupportRectangle(1.0, 2.0, 0.1, 0, 0.1, 0.2),
    ]
    padded = padded_schedule(boxes)
    normals, offsets, areas = _padded_reference(padded.polygons)
    assert padded.normals.tobytes() == normals.tobytes()
    assert padded.areas_m2.tobytes() == areas.tobytes()
    padded.normals[0, 0, 0] = 5.0  # the schedule's arrays are its own, not the cache's
    assert padded_schedule(boxes).normals[0, 0, 0] == 1.0


def test_the_rows_cache_tells_equal_tuples_with_other_zeros_apart():
    """(−0.0, 1.0) == (0.0, 1.0), but the rows of each polygon keep its own zeros: the cache
    is keyed by the tuples' identity, a hit is the same objects."""
    square = rectangle_polygon(0.0, 1.0, (0.0, 0.0), 0.0, 0.1, 0.1)  # normals hold ±0.0
    flipped = tuple((-x if x == 0.0 else x, y) for x, y in square.normals)
    twin = square._replace(normals=flipped)
    assert twin.normals == square.normals  # equal by value
    cache = PolygonRowsCache(size=4)
    for polygon in (square, twin, square, twin):
        rows = cache.rows(polygon)
        expected = np.zeros((MAX_SUPPORT_EDGES, 2))
        expected[:4] = polygon.normals
        assert rows.normals.tobytes() == expected.tobytes()
        assert not rows.normals.flags.writeable and not rows.offsets_m.flags.writeable
    assert cache.rows(square) is cache.rows(square)
    for k in range(6):  # full: cleared, still right
        other_box = rectangle_polygon(0.0, 1.0, (k, 0.0), 0.0, 0.1, 0.1)
        assert cache.rows(other_box).offsets_m[0] == other_box.offsets_m[0]


def test_the_padded_schedule_names_a_bad_edge_count_before_a_non_finite_polygon():
    """As when one loop checked every polygon's edges before any finiteness: a schedule with
    a NaN polygon first and a two-edged one after names the edges."""
    square = rectangle_polygon(0.0, 1.0, (0.0, 0.0), 0.0, 0.1, 0.1)
    nan = square._replace(offsets_m=(math.nan, *square.offsets_m[1:]))
    flat = square._replace(
        t_start_s=1.0, t_end_s=2.0, normals=square.normals[:2], offsets_m=(0.1, 0.1)
    )
    with pytest.raises(ValueError, match="normals \\(x, y\\) and as many offsets"):
        padded_schedule([nan, flat])
    with pytest.raises(ValueError, match="finite centres, normals and offsets"):
        padded_schedule([nan, square._replace(t_start_s=1.0, t_end_s=2.0)])
    skew = square._replace(normals=((2.0, 0.0), *square.normals[1:]))
    with pytest.raises(ValueError, match="unit vectors"):
        padded_schedule([skew])


def test_the_feet_regions_cache_is_the_uncached_polygon():
    """The support polygons keyed by the feet without their times are the polygons computed
    afresh (the cache's function unwrapped) for the same feet."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        prints = _random_footprints(rng)
        support_schedule(prints, 2.0, PERIOD, RATIO, 4.0)  # fills the cache
        keys = [((f.x_m, f.y_m, f.yaw_rad, f.side),) for f in prints]
        keys += [
            tuple((f.x_m, f.y_m, f.yaw_rad, f.side) for f in pair)
            for pair in itertools.pairwise(prints)
        ]
        for key in keys:
            cached = _feet_region(key, HALF_L, HALF_W)
            fresh = _feet_region.__wrapped__(key, HALF_L, HALF_W)
            assert cached == fresh
            assert np.array(cached.normals).tobytes() == np.array(fresh.normals).tobytes()
