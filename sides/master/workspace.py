"""The reach of an MHI arm and the radius r_opt of Fig. 4.

Where a handle can be for a base pose (:func:`workspace_contains`, from the planar
geometry of :mod:`sides.master.device` in closed form), and the circle of best
translational manipulability around each shoulder on which the base placement keeps
the handles (:func:`r_opt`, found numerically from the arm's kinematics).
"""

from __future__ import annotations

import math
import weakref
from typing import Final

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize_scalar

from sides.geometry import FloatArray
from sides.master.device import HOME_KEYFRAME, Arm, MhiModel
from sides.master.ik import solve_ik
from sides.master.kinematics import (
    handle_jacobian,
    translational_manipulability,
    update_kinematics,
)

__all__ = [
    "r_opt",
    "radial_manipulability",
    "shoulder_pose_world",
    "workspace_contains",
]

_SPATIAL_DIM: Final[int] = 3

# r_opt search: a coarse grid over the reach brackets the maximum, then Brent's
# bounded method refines it.
_R_OPT_GRID_POINTS: Final[int] = 41
_R_OPT_EDGE_MARGIN_M: Final[float] = 1e-3  # keep off the stretched singularity
_R_OPT_TOLERANCE_M: Final[float] = 1e-6

#: r_opt per model and arm, computed once (weak keys: an entry goes with its model).
_R_OPT_CACHE: Final[weakref.WeakKeyDictionary[MhiModel, dict[Arm, float]]] = (
    weakref.WeakKeyDictionary()
)


def shoulder_pose_world(
    model: MhiModel, arm: Arm, base_pose: npt.ArrayLike
) -> tuple[FloatArray, float]:
    """The shoulder site in the world for a base pose (x_m, y_m, yaw_rad): (p [m], yaw [rad]).

    p = (x, y, 0) + R_z(yaw)·p_shoulder^base and yaw_shoulder = yaw + yaw_shoulder^base,
    with p_shoulder^base from the model (:class:`~sides.master.device.ArmGeometry`). The
    base pose is the values of the joints ``base_x, base_y, base_yaw``, i.e. the pose of
    ``base_center`` in the world frame (the body ``base`` sits at the world origin when
    they are 0).
    """
    x, y, yaw = (float(v) for v in np.asarray(base_pose, dtype=float))
    geo = model.geometry[arm]
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by, bz = geo.shoulder_pos_base_m
    p = np.array([x + c * bx - s * by, y + s * bx + c * by, bz])
    return p, yaw + geo.shoulder_yaw_base_rad


def workspace_contains(
    model: MhiModel,
    arm: Arm,
    p_world_m: npt.ArrayLike,
    base_pose: npt.ArrayLike,
    *,
    margin_m: float = 0.0,
) -> bool:
    """Whether the grip centre of ``arm`` can reach ``p_world_m`` with the base at ``base_pose``.

    In the shoulder frame (see :func:`shoulder_pose_world`) the point is at horizontal
    distance ρ and azimuth φ from the j1 axis and at height Δz above the shoulder. It is
    reachable iff

    - z_min + margin ≤ Δz ≤ z_max − margin (the j3 stage range),
    - r_min + margin ≤ ρ ≤ r_max − margin (the j2 range; r_max: stretched arm), and
    - one elbow branch θ2 = ±acos((ρ² − l1² − l2²)/(2 l1 l2)) has q2 = θ2 − α2 within the
      j2 limits and q1 = φ − α1 − atan2(l2 sin θ2, l1 + l2 cos θ2) within the j1 limits.

    All numbers come from the model (:class:`~sides.master.device.ArmGeometry`).
    Orientations are not checked: the redundant wrist turns the handle about the grip
    centre.
    """
    geo = model.geometry[arm]
    p_sh, yaw_sh = shoulder_pose_world(model, arm, base_pose)
    delta = np.asarray(p_world_m, dtype=float) - p_sh
    c, s = math.cos(yaw_sh), math.sin(yaw_sh)
    u, v = c * delta[0] + s * delta[1], -s * delta[0] + c * delta[1]
    if not geo.z_min_m + margin_m <= float(delta[2]) <= geo.z_max_m - margin_m:
        return False
    rho = math.hypot(u, v)
    if not geo.r_min_m + margin_m <= rho <= geo.r_max_m - margin_m:
        return False
    l1, l2 = geo.l1_m, geo.l2_m
    cos_t = float(np.clip((rho**2 - l1**2 - l2**2) / (2.0 * l1 * l2), -1.0, 1.0))
    phi = math.atan2(v, u)
    for branch in (1.0, -1.0):
        theta2 = branch * math.acos(cos_t)
        q2 = theta2 - geo.alpha2_rad
        if not geo.q2_range_rad[0] <= q2 <= geo.q2_range_rad[1]:
            continue
        q1 = phi - geo.alpha1_rad - math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2))
        q1 = math.remainder(q1, 2.0 * math.pi)
        if geo.q1_range_rad[0] <= q1 <= geo.q1_range_rad[1]:
            return True
    return False


def radial_manipulability(
    model: MhiModel, arm: Arm, radius_m: float, height_m: float = 0.0
) -> float:
    """w_t of the arm with its grip centre at ``radius_m`` straight ahead of the shoulder.

    The target is p = p_shoulder + radius·x_shoulder + height·z (base at the origin,
    x_shoulder the arm's natural forward direction, the base's +x). The redundancy is
    resolved by :func:`solve_ik` (position only) from the comfortable posture ``home``,
    with the null-space pull toward it; w_t is :func:`translational_manipulability` of
    the handle Jacobian there. Raises ``ValueError`` if the point is out of reach.
    """
    geo = model.geometry[arm]
    if not geo.r_min_m <= radius_m <= geo.r_max_m:
        raise ValueError(
            f"radius {radius_m:.4f} m outside the reach [{geo.r_min_m:.4f}, {geo.r_max_m:.4f}] m"
        )
    data = model.make_data(HOME_KEYFRAME)
    p_sh = data.site_xpos[model.arms[arm].shoulder_site_id].copy()
    r_sh = data.site_xmat[model.arms[arm].shoulder_site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    target = p_sh + radius_m * r_sh[:, 0] + height_m * r_sh[:, 2]
    result = solve_ik(model, data, arm, target, None, model.arms[arm].q_home)
    data.qpos[model.arms[arm].qpos_adr] = result.q
    update_kinematics(model, data)
    return translational_manipulability(handle_jacobian(model, data, arm))


def r_opt(model: MhiModel, arm: Arm) -> float:
    """The radius r_opt of the circle of best manipulability around the shoulder (Fig. 4).

    Procedure (numerical, from this arm's kinematics; cached per model and arm):
    w_t(r) = :func:`radial_manipulability` (grip centre at shoulder height, straight
    ahead at horizontal distance r from the j1 axis, redundancy resolved by IK from the
    comfortable posture) is evaluated on a grid of radii spanning the reach
    [r_min, r_max] (1 mm inside the ends); the best grid point and its two neighbours
    bracket the maximum, which Brent's bounded method refines to 1 µm.

    Because j1 turns the whole arm about a vertical axis, w_t does not depend on the
    azimuth; and because j3 is a vertical slide it does not depend on the height: the
    optimum is the same circle of radius r_opt around every point of the j1 axis, as
    the paper states. For this model w_t = l1·l2·|sin q2|, so r_opt should come out as
    √(l1² + l2²) (the elbow at 90°), which the tests check.
    """
    cache = _R_OPT_CACHE.setdefault(model, {})
    if arm in cache:
        return cache[arm]
    geo = model.geometry[arm]
    radii = np.linspace(
        geo.r_min_m + _R_OPT_EDGE_MARGIN_M, geo.r_max_m - _R_OPT_EDGE_MARGIN_M, _R_OPT_GRID_POINTS
    )
    values = np.array([radial_manipulability(model, arm, float(r)) for r in radii])
    best = int(np.argmax(values))
    lo, hi = float(radii[max(best - 1, 0)]), float(radii[min(best + 1, radii.size - 1)])
    found = minimize_scalar(
        lambda r: -radial_manipulability(model, arm, float(r)),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": _R_OPT_TOLERANCE_M},
    )
    value = float(found.x)
    cache[arm] = value
    return value
