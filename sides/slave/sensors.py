"""What the robot's force/torque sensors measure: the hands' and the feet's wrenches, the
feet's centres of pressure and the ZMP.

Wrenches are (f [N], τ [N·m]) in the world frame, with the point the torque is taken about
stated per function.

MuJoCo's ``force``/``torque`` sensors on a site report the force f_s and the torque τ_s (about
the site) that the site's body receives from its parent body, in the site frame R. A body with
subtree mass m and subtree centre of mass c, at rest, that the environment pushes with the
wrench (f_e, τ_e,o about the site o) balances as

    R f_s + f_e + m g = 0,        R τ_s + τ_e,o + (c − o) × m g = 0,

so the sensor gives the environment's wrench with the body's own weight tared:

    f_e = −R f_s − m g,           τ_e,o = −R τ_s − (c − o) × m g.            (T)

:func:`hand_wrench` and :func:`zmp_from_ankle_sensors` both use (T); it neglects the body's
acceleration (the hand and the foot are light, and the foot in support is still).
"""

from __future__ import annotations

import math
from typing import Final

import mujoco
import numpy as np

from sides.geometry import FloatArray, cross3
from sides.slave.robot import FEET, HumanoidModel, Side

_SPATIAL_DIM: Final[int] = 3
_PLANE_DIM: Final[int] = 2
_Z: Final[int] = 2

MIN_FOOT_LOAD_N: Final[float] = 5.0
"""A foot whose normal ground force is below this carries no load: it gives no CoP."""


Wrench = tuple[FloatArray, FloatArray]
"""(f [N], τ [N·m]), world frame; the point τ is taken about is stated where it is used."""


def _tared_wrench(
    model: HumanoidModel,
    data: mujoco.MjData,
    body_id: int,
    site_id: int,
    force_adr: int,
    torque_adr: int,
) -> Wrench:
    """Eq. (T) of the module docstring: (f_e, τ_e,o) about the sensor site o, world frame."""
    m = model.model
    rot = data.site_xmat[site_id].reshape(_SPATIAL_DIM, _SPATIAL_DIM)
    f_s = data.sensordata[force_adr : force_adr + _SPATIAL_DIM]
    tau_s = data.sensordata[torque_adr : torque_adr + _SPATIAL_DIM]
    weight = m.body_subtreemass[body_id] * m.opt.gravity
    lever = data.subtree_com[body_id] - data.site_xpos[site_id]
    f_e = -rot @ f_s - weight
    tau_o = -rot @ tau_s - cross3(lever, weight)
    return f_e, tau_o


def hand_wrench(model: HumanoidModel, data: mujoco.MjData, hand: Side) -> Wrench:
    """The wrench the environment (a person, a held object) applies to the hand, world frame,
    about the grasp point h (site r/lhand): (f [N], τ [N·m]).

    From the wrist sensor (site o = r/lwrist_ft) with the hand's own weight tared by (T), using
    the subtree of the palm body (palm and gripper finger: mass m, centre c), then moved to h:

        f = −R f_s − m g,     τ_h = −R τ_s − (c − o) × m g − (h − o) × f.

    Like ``sides.master.kinematics.handle_wrench``; the hand's acceleration is neglected.
    """
    idx = model.hands[hand]
    f, tau_o = _tared_wrench(
        model, data, idx.body_id, idx.ft_site_id, idx.force_adr, idx.torque_adr
    )
    lever = data.site_xpos[idx.grasp_site_id] - data.site_xpos[idx.ft_site_id]
    return f, tau_o - cross3(lever, f)


def foot_ground_wrench(model: HumanoidModel, data: mujoco.MjData, foot: Side) -> Wrench:
    """The ground's wrench on the foot from the ankle sensor, world frame, about the sensor
    site o (r/lankle_ft): (f [N], τ_o [N·m]) by (T), with the foot body's weight tared."""
    idx = model.feet[foot]
    return _tared_wrench(model, data, idx.body_id, idx.ft_site_id, idx.force_adr, idx.torque_adr)


def ankle_wrenches(model: HumanoidModel, data: mujoco.MjData) -> dict[Side, Wrench]:
    """Both feet's :func:`foot_ground_wrench`: read once per control period and handed to
    :func:`foot_cop`, :func:`zmp_from_ankle_sensors` and the loaded-foot test, which would
    otherwise each tare the same sensors again."""
    return {foot: foot_ground_wrench(model, data, foot) for foot in FEET}


def foot_cop(
    model: HumanoidModel, data: mujoco.MjData, foot: Side, wrench: Wrench | None = None
) -> tuple[FloatArray, float]:
    """The centre of pressure of one foot on the horizontal plane through its sole site.

    With the ground's wrench (f, τ about the sensor o) of :func:`foot_ground_wrench` (or
    ``wrench``, that function's result read already) and the sensor height d = o_z − s_z
    above the sole site s, the point p on that plane about which the ground's moment has no
    horizontal part is (Kajita et al., "Introduction to Humanoid Robotics", eq. 3.26–3.27)

        p_x = o_x + (−τ_y − d f_x) / f_z,     p_y = o_y + (τ_x − d f_y) / f_z.

    Returns (p (x, y) in m, f_z in N); p is NaN when f_z < :data:`MIN_FOOT_LOAD_N`.
    """
    idx = model.feet[foot]
    f, tau = foot_ground_wrench(model, data, foot) if wrench is None else wrench
    o = data.site_xpos[idx.ft_site_id]
    d = float(o[_Z] - data.site_xpos[idx.sole_site_id][_Z])
    fz = float(f[_Z])
    if fz < MIN_FOOT_LOAD_N:
        return np.full(_PLANE_DIM, np.nan), fz
    p = np.array([o[0] + (-tau[1] - d * f[0]) / fz, o[1] + (tau[0] - d * f[1]) / fz])
    return p, fz


def zmp_from_ankle_sensors(
    model: HumanoidModel, data: mujoco.MjData, wrenches: dict[Side, Wrench] | None = None
) -> tuple[float, float]:
    """The ZMP (world x, y in m) from both ankle F/T sensors (Kajita et al., eq. 3.28;
    ``wrenches``: :func:`ankle_wrenches`, if read already):

        p = (f_z,R p_R + f_z,L p_L) / (f_z,R + f_z,L),

    p_R, p_L the feet's centres of pressure (:func:`foot_cop`), summed over the feet that
    carry at least :data:`MIN_FOOT_LOAD_N`. Exact for soles on one horizontal plane (the flat
    floor). (NaN, NaN) when no foot is loaded.
    """
    total = 0.0
    moment = np.zeros(_PLANE_DIM)
    for foot in FEET:
        p, fz = foot_cop(model, data, foot, None if wrenches is None else wrenches[foot])
        if fz >= MIN_FOOT_LOAD_N:
            moment += fz * p
            total += fz
    if total <= 0.0:
        return (math.nan, math.nan)
    zmp = moment / total
    return (float(zmp[0]), float(zmp[1]))
