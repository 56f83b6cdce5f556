"""The robot's soles on the floor: their corners, their contacts, the support polygon and the
ZMP's margin in it, and how far a sole tilts."""

from __future__ import annotations

import math
from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt

from sides.geometry import FloatArray
from sides.slave.robot import FEET, HumanoidModel, Side
from sides.slave.walking.support import DegenerateHullError, convex_hull

_SPATIAL_DIM: Final[int] = 3
_PLANE_DIM: Final[int] = 2
_Z: Final[int] = 2
_COLLINEAR_TOL_M: Final[float] = 1e-6
"""A hull vertex this close to its neighbours' line is dropped, m."""


def sole_corners(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> FloatArray:
    """The four corners of the sole's bottom face (world, m), shape (4, 3), counter-clockwise
    seen from above when the foot is flat: p_k = x_g + R_g (±a, ±b, −h) with the sole box's
    centre x_g, orientation R_g and half sizes (a, b, h)."""
    idx = model.feet[foot]
    a, b, h = idx.sole_half_size_m
    local = np.array([[a, b, -h], [-a, b, -h], [-a, -b, -h], [a, -b, -h]])
    rot = data.geom_xmat[idx.sole_geom_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    return data.geom_xpos[idx.sole_geom_id] + local @ rot.T


def sole_in_contact(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> bool:
    """True when MuJoCo holds at least one active contact of the sole box (with any geom)."""
    geom = model.feet[foot].sole_geom_id
    n = data.ncon
    if n == 0:
        return False
    pairs = data.contact.geom[:n]
    return bool(np.any((pairs[:, 0] == geom) | (pairs[:, 1] == geom)))


def support_hull(points: FloatArray) -> FloatArray:
    """The convex hull of 2D points, counter-clockwise from the lexicographically smallest
    vertex (:func:`sides.slave.walking.support.convex_hull`), vertices closer than
    :data:`_COLLINEAR_TOL_M` to the line through their two neighbours (the corners of two soles
    side by side, off by rounding) dropped. Points spanning no area give the smallest and the
    largest of them (one if all are equal, none if there are none): fewer than 3 vertices.
    """
    try:
        return convex_hull(points, collinear_tol_m=_COLLINEAR_TOL_M)
    except DegenerateHullError:
        pts = np.unique(np.reshape(points, (-1, _PLANE_DIM)), axis=0)
        return pts[[0, -1]] if len(pts) > _PLANE_DIM else pts


def support_polygon(model: HumanoidModel, data: mujoco.MjData) -> FloatArray:
    """The support polygon (world x, y in m), shape (k, 2), counter-clockwise.

    It is the convex hull of the bottom-face corners (:func:`sole_corners`, projected on the
    floor) of every sole that is in contact (:func:`sole_in_contact`): one sole's rectangle in
    single support, the hull of both in double support, and an empty (0, 2) array in flight.
    """
    corners = [
        sole_corners(model, data, foot)[:, :_PLANE_DIM]
        for foot in FEET
        if sole_in_contact(model, data, foot)
    ]
    if not corners:
        return np.zeros((0, _PLANE_DIM))
    return support_hull(np.concatenate(corners))


def support_margin_m(vertices: FloatArray, point: npt.ArrayLike) -> float:
    """Signed distance (m) of a 2D point from the boundary of a convex CCW polygon.

    margin = min over edges (a → b) of ((b − a) × (p − a)) / |b − a|: positive inside (then it
    is the distance to the nearest edge), negative outside; −inf for a polygon with fewer than
    three vertices.
    """
    v = np.asarray(vertices, dtype=float)
    if len(v) < _SPATIAL_DIM:
        return -math.inf
    p = np.asarray(point, dtype=float)[:_PLANE_DIM]
    a = v
    b = np.roll(v, -1, axis=0)
    edge = b - a
    rel = p - a
    cross = edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]
    return float(np.min(cross / np.linalg.norm(edge, axis=1)))


def foot_tilt_rad(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> float:
    """The angle (rad) between the sole's normal (z axis of site r/lsole) and the world's z:
    θ = acos(n · e_z) = acos(R[2, 2])."""
    rot = data.site_xmat[model.feet[foot].sole_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    return float(math.acos(float(np.clip(rot[_Z, _Z], -1.0, 1.0))))
