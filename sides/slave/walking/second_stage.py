"""The second stage of the preview control (Kajita et al., "Biped walking pattern generation
by using preview control of zero-moment point", ICRA 2003, Sec. IV; the paper's Sec. III-C).

The cart-table puts the whole mass at the CoM, at a constant height. The robot's legs do not
move with it: the swing leg (its shank and foot, about 10 kg per leg including the thigh on
HRP-2) swings forward low and fast, and rises and falls. Stage one gives the CoM c₁(t) that
makes the *cart-table* ZMP follow p_ref; the ZMP of the multibody motion (c₁ and the feet)
differs by Δp = p_ref − p_mb. Stage two is a second preview controller, with the same gains,
whose reference is that error: its CoM offset Δc makes the cart-table ZMP move by Δp, and
the multibody ZMP of c₁ + Δc follows p_ref to first order.

The multibody ZMP, here of a three-mass model: each leg's shank-and-foot subtree (mass m_s,
rigidly with its sole, its CoM at the offset it has in half-sitting) and the rest of the body
(m_b = M − 2 m_s) placed so that the total CoM is c:

    x_b = (M c − m_s Σ x_s,i) / m_b,   ẍ_b = (M c̈ − m_s Σ ẍ_s,i) / m_b,
    p_mb = Σ_k m_k (x_k (z̈_k + g) − z_k ẍ_k) / Σ_k m_k (z̈_k + g)   (horizontal parts).

The thighs move with the body (about half the leg's mass moves with the hip, half with the
foot; the split is the model's: the subtree below the knee).

Causality: stage two at t needs Δp over [t, t + T] (T the preview), which needs c₁ over
[t, t + T]: stage one runs T ahead of the robot, on the ZMP reference up to t + 2T — which is
why the paper's planner freezes 3.2 s = 2 × 1.6 s of footprints. :class:`SecondStage` holds
the buffer of stage one's output and the feet over [t, t + T].
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from sides.slave.robot import HumanoidModel, Side
from sides.slave.walking.preview import PreviewController, PreviewGains

XY = slice(0, 2)
Z = 2
#: The body below the knee (the shank and the foot), per side, in the model.
SHANK_BODIES = {"right": "RLEG_LINK3", "left": "LLEG_LINK3"}
SIDES: tuple[Side, Side] = ("right", "left")


@dataclass(frozen=True)
class LegMasses:
    """The three-mass model's masses: each shank-and-foot subtree (kg) and its CoM's offset
    from its sole (3,) m, world axes at half-sitting; the robot's mass (kg)."""

    shank_mass_kg: float
    shank_offset_m: dict[Side, np.ndarray]
    total_mass_kg: float


def leg_masses(robot: HumanoidModel) -> LegMasses:
    """The three-mass model of ``robot`` in half-sitting (module docstring)."""
    data = robot.make_data()
    m = robot.model
    offsets: dict[Side, np.ndarray] = {}
    masses = []
    for side in SIDES:
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, SHANK_BODIES[side])
        masses.append(float(m.body_subtreemass[body]))
        sole = data.site_xpos[robot.feet[side].sole_site_id]
        offsets[side] = data.subtree_com[body] - sole
    return LegMasses(float(np.mean(masses)), offsets, robot.total_mass_kg)


def multibody_zmp(
    com_m: ArrayLike,
    com_acc_m_s2: ArrayLike,
    soles_m: Mapping[Side, ArrayLike],
    soles_acc_m_s2: Mapping[Side, ArrayLike],
    masses: LegMasses,
    gravity_m_s2: float,
) -> np.ndarray:
    """p_mb (2,) m of the three-mass model (module docstring) for the CoM ``com_m`` (3,) and
    its acceleration, and the soles' positions and accelerations (3,) each."""
    m_s, total = masses.shank_mass_kg, masses.total_mass_kg
    m_b = total - 2.0 * m_s
    com = np.asarray(com_m, dtype=np.float64)
    acc = np.asarray(com_acc_m_s2, dtype=np.float64)
    points = [np.asarray(soles_m[s], dtype=np.float64) + masses.shank_offset_m[s] for s in SIDES]
    accs = [np.asarray(soles_acc_m_s2[s], dtype=np.float64) for s in SIDES]
    body = (total * com - m_s * sum(points)) / m_b
    body_acc = (total * acc - m_s * sum(accs)) / m_b
    numerator = np.zeros(2)
    denominator = 0.0
    for mass, x, a in ((m_b, body, body_acc), (m_s, points[0], accs[0]), (m_s, points[1], accs[1])):
        weight = mass * (a[Z] + gravity_m_s2)
        numerator += weight * x[XY] - mass * x[Z] * a[XY]
        denominator += weight
    return numerator / denominator


class SecondStage:
    """Stage one's output and the feet over [t, t + T], and the stage-two controller."""

    def __init__(
        self,
        gains: PreviewGains,
        com_m: ArrayLike,
        soles_m: Mapping[Side, ArrayLike],
        masses: LegMasses,
        gravity_m_s2: float,
    ) -> None:
        """At rest: the CoM ``com_m`` (3,) and the soles where they stand, for the whole
        buffer (stage one is the caller's, T = the gains' preview ahead)."""
        self.masses = masses
        self.gravity_m_s2 = float(gravity_m_s2)
        self.dt_s = float(gains.dt_s)
        n = gains.n_preview + 1
        com = np.asarray(com_m, dtype=np.float64)
        rest = (com.copy(), np.zeros(3), {s: np.asarray(soles_m[s], float) for s in SIDES})
        #: (CoM (3,), CoM acceleration (3,), soles) at t, t + dt, …, t + T.
        self.buffer: deque[tuple[np.ndarray, np.ndarray, dict[Side, np.ndarray]]] = deque(
            [rest] * (n + 2), maxlen=n + 2
        )
        #: p_mb (2,) of the buffer's inner samples, t … t + T: each is computed once, when the
        #: sample after it arrives (the soles' accelerations need both neighbours); at rest,
        #: the CoM's ground point.
        self.zmp_mb: deque[np.ndarray] = deque([com[XY].copy()] * n, maxlen=n)
        self.stage_two = PreviewController(gains, (0.0, 0.0))
        self.last_error_m = np.zeros(2)

    def push(
        self, com_m: ArrayLike, com_acc_m_s2: ArrayLike, soles_m: Mapping[Side, ArrayLike]
    ) -> None:
        """Stage one's CoM and acceleration, and the soles, at t + T + dt (the next sample;
        the oldest, at t − 2 dt, drops out)."""
        soles = {s: np.asarray(soles_m[s], dtype=np.float64).copy() for s in SIDES}
        self.buffer.append(
            (np.asarray(com_m, float).copy(), np.asarray(com_acc_m_s2, float).copy(), soles)
        )
        before, (com, acc, here), after = self.buffer[-3], self.buffer[-2], self.buffer[-1][2]
        h2 = self.dt_s**2
        soles_acc = {s: (after[s] - 2.0 * here[s] + before[2][s]) / h2 for s in SIDES}
        self.zmp_mb.append(multibody_zmp(com, acc, here, soles_acc, self.masses, self.gravity_m_s2))

    def _zmp_error(self, zmp_ref: np.ndarray) -> np.ndarray:
        """Δp = p_ref − p_mb over [t, t + T] (n, 2); the soles' accelerations by central
        differences (the buffer holds one sample more on each side)."""
        return zmp_ref - np.array(self.zmp_mb)

    def correction(self, zmp_ref: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """One period of stage two on ``zmp_ref`` (N + 1, 2), p_ref over [t, t + T]: the CoM
        offset Δc and its velocity (2,) each, to add to stage one's c₁(t)."""
        error = self._zmp_error(np.asarray(zmp_ref, dtype=np.float64))
        self.last_error_m = error[0].copy()
        delta, delta_vel, _, _ = self.stage_two.step(error)
        return delta, delta_vel

    @property
    def next(self) -> tuple[np.ndarray, np.ndarray, dict[Side, np.ndarray]]:
        """Stage one's CoM, acceleration and the soles at t + dt (after :meth:`push` of the
        sample at t + T + dt: the buffer then spans [t − dt, t + T + dt])."""
        return self.buffer[2]
