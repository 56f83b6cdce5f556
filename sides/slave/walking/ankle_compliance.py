"""Foot damping control: the ankle references comply with the measured ankle torques.

The robot's joints are stiff position servos (``sides/slave/model/hrp2.xml``): the whole-body
controller's joint references fix the feet's attitude, and what the ankles' torques are (so
where each sole's centre of pressure is) follows from the body's dynamics, the servos' lag
and the ground. The foot damping control of Kajita et al., "Biped walking stabilization
based on linear inverted pendulum tracking" (IROS 2010, Sec. III-C, eq. 22) gives each ankle
joint reference an offset Δθ that complies with the error of its measured torque,

    Δθ̇ = (τ_m − τ_d) / D − Δθ / T_c ,

D the damping (N·m·s/rad) and T_c the time constant that brings the offset back to zero
(the controller's posture) when the torque error is gone; Caron et al., "Stair climbing
stabilization of the HRP-4 humanoid robot using whole-body admittance control" (ICRA 2019,
Sec. IV-B) write the same with the admittance A = 1/D. Here τ is the ground's moment on the
foot about its sole point s, in the foot's frame (x forward, y left), so that a foot that
rotates as the excess moment pushes it moves its centre of pressure toward the desired one.
With the sole CoP p and the normal force f_z,

    τ_x = (p_y − s_y) f_z,     τ_y = −(p_x − s_x) f_z ,

so the torque error is set by the CoP error e = p_m − p_d (foot frame):

    τ_m,x − τ_d,x = e_y f_z,     τ_m,y − τ_d,y = −e_x f_z .

HRP-2's ankle pitch joint turns the foot about its y axis and the roll joint (distal) about
its x axis, so the pitch offset integrates the y row and the roll offset the x row. Check:
a CoP ahead of the desired one (e_x > 0) lowers the pitch reference (toe up), so the pitch
servo presses the toe less and the CoP moves back.

The desired CoP of each loaded foot is the point of its sole (kept ``cop_margin_m`` inside
the edges) nearest to the pattern generator's ZMP (Kajita 2010's ZMP distributor: in single
support the ZMP itself; in double support each foot's edge toward the other). A foot that
carries less than ``min_load_N`` only lets its offset return (leak term alone), so the swing
foot lands with the posture's attitude, and the offsets are clipped to ±``max_offset_rad``.

On a stiff plant where the ankle torque answers the offset with the stiffness K (N·m/rad),
the torque error decays at the rate K/D + 1/T_c (:meth:`AnkleCompliance.step` with the
unit tests' plant).

Foot force difference control (Kajita 2010, Sec. III-D, eq. 24): in double support the
feet's heights get the offsets ±Δz/2 (left +, right −) with

    Δż = K_f ((f_L − f_R)_m − (f_L − f_R)_d) − Δz / T_f ,

the desired normal forces f_R,d = α F, f_L,d = (1 − α) F of the measured total F, α the
ZMP reference's place between the soles (its projection on the segment from the left sole
point to the right one, clipped to [0, 1]). A foot that carries less than it should is
lowered: a late-landing front foot is pressed on the floor within the short double support.
Outside double support Δz only returns.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import FloatArray
from sides.slave.walking.footsteps import Side

SIDES: tuple[Side, Side] = ("right", "left")
ROLL, PITCH = 0, 1
"""The rows of an ankle's offset: (roll about the foot's x, pitch about its y), rad."""


class AnkleComplianceConfig(BaseModel):
    """The foot damping control (Kajita 2010, eq. 22; module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(
        False,
        description="Offsets on the ankle servo references and the feet's heights (off: the "
        "posture's). Off by default: measured with tests/benchmarks/bench_push.py "
        "--variant ankle-compliance, MPC, it takes 0.15 m strides every 0.5 s within the "
        "bounds (ZMP margin 1.9 cm, tilt 0.69°; without: −0.03 cm / 0.72°) — the best speed "
        "0.259 (0.2 m at 0.8 s) → 0.295 m/s — but 0.2 m strides every 0.5 s stay outside "
        "(−0.27 cm, 1.15°) and the result swings with K_f (0.5–1.9 cm for 2.5e-4–3.5e-4): "
        "not the issue's twice the planner mode.",
    )
    admittance_rad_per_Nms: float = Field(
        5e-4,
        gt=0,
        description="A = 1/D: the ankle's rate per N·m of torque error, rad/(N·m·s). The "
        "ankle servo (kp 20000 N·m/rad) answers a reference offset at once, so the loop's "
        "rate is up to kp·A. Measured, MPC, 0.2 m strides every 0.5 s (force difference "
        "off): 5e-4 took the foot tilt from 2.76° to 1.09° (margin −0.56 → −0.39 cm), "
        "2e-3 gave 1.57°; with 5e-3 and 1e-2 (Caron 2019's value on HRP-4) the robot fell.",
    )
    return_time_s: float = Field(
        0.2,
        gt=0,
        description="T_c: the offsets return to zero with this time constant, s (0.1 s: "
        "0.2 m every 0.5 s, margin −0.26 cm against −0.03 cm with 0.2 s).",
    )
    max_offset_rad: float = Field(
        0.1, gt=0, description="Each offset is clipped to ± this, rad (5.7°)."
    )
    min_load_N: float = Field(
        30.0,
        gt=0,
        description="A foot carries load above this normal force, N (below: the offset only "
        "returns; 5 % of the robot's weight, above the swing foot's sensor noise).",
    )
    force_difference_gain_m_per_ns: float = Field(
        2.5e-4,
        ge=0,
        description="K_f of the foot force difference control, m/(N·s) (0: off). Measured, "
        "MPC, 0.15 m strides every 0.5 s (ZMP margin / foot tilt): 1.9 cm / 0.69° with "
        "2.5e-4, 0.98 cm with 3e-4, 0.5 cm with 3.5e-4, −0.02 cm with 1e-4; the robot fell "
        "with 1e-3 (and 0.2 m strides: 1e-3 and 3e-3 fell, 2e-4 to 5e-4 gave −0.9 to 0.07 "
        "cm); without either control −0.03 cm / 0.72°.",
    )
    force_difference_return_s: float = Field(
        0.2, gt=0, description="T_f: the feet's height offset returns with this, s."
    )
    max_height_offset_m: float = Field(
        0.02, gt=0, description="|Δz| of the force difference control is clipped to this, m."
    )
    cop_margin_m: float = Field(
        0.02,
        ge=0,
        description="The desired CoP is kept this far inside the sole's edges, m (the "
        "issue's 1 cm bound on the ZMP, and 1 cm for the servos' lag).",
    )


def desired_cop_m(
    zmp_foot_m: npt.ArrayLike, half_size_m: npt.ArrayLike, margin_m: float
) -> FloatArray:
    """The sole's point nearest to the ZMP reference, both in the foot frame (x, y about
    the sole point, m), with the sole a rectangle of half sizes ``half_size_m`` shrunk by
    ``margin_m`` (never below zero)."""
    half = np.maximum(np.asarray(half_size_m, dtype=float)[:2] - margin_m, 0.0)
    return np.clip(np.asarray(zmp_foot_m, dtype=float)[:2], -half, half)


def torque_error_nm(cop_error_m: npt.ArrayLike, normal_force_n: float) -> FloatArray:
    """τ_m − τ_d of the ground's moment about the sole point, foot frame (x, y), from the
    CoP error e = p_m − p_d: (e_y f_z, −e_x f_z) (module docstring)."""
    e = np.asarray(cop_error_m, dtype=float)
    return np.array([e[1] * normal_force_n, -e[0] * normal_force_n])


class AnkleCompliance:
    """Both ankles' reference offsets (roll, pitch), rad, by the foot damping control."""

    def __init__(self, config: AnkleComplianceConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = dt_s
        self.offsets_rad: dict[Side, FloatArray] = {side: np.zeros(2) for side in SIDES}
        #: Δz = the left foot's height offset less the right's, m (force difference control).
        self.height_difference_m = 0.0

    def reset(self) -> None:
        """All offsets back to zero."""
        for offset in self.offsets_rad.values():
            offset[:] = 0.0
        self.height_difference_m = 0.0

    def height_offsets_m(self) -> dict[Side, float]:
        """The feet's height offsets: left +Δz/2, right −Δz/2, m."""
        half = self.height_difference_m / 2.0
        return {"right": -half, "left": half}

    def step_force_difference(self, error_n: float | None) -> float:
        """One control period of Δż = K_f e − Δz / T_f with e = (f_L − f_R)_m − (f_L − f_R)_d
        (None: not in double support, the leak alone), clipped; returns Δz, m."""
        cfg = self.config
        decay = math.exp(-self.dt_s / cfg.force_difference_return_s)
        drive = 0.0
        if error_n is not None:
            drive = cfg.force_difference_gain_m_per_ns * error_n
            drive *= cfg.force_difference_return_s * (1.0 - decay)
        self.height_difference_m = float(
            np.clip(
                self.height_difference_m * decay + drive,
                -cfg.max_height_offset_m,
                cfg.max_height_offset_m,
            )
        )
        return self.height_difference_m

    def step(self, side: Side, torque_error_nm: npt.ArrayLike | None) -> FloatArray:
        """One control period of ``side``'s ankle: Δθ̇ = A (τ_m − τ_d) − Δθ / T_c, with the
        leak term integrated exactly, then clipped (``torque_error_nm`` None: the foot
        carries no load, only the leak). Returns the offset (roll, pitch), rad."""
        cfg = self.config
        offset = self.offsets_rad[side]
        decay = math.exp(-self.dt_s / cfg.return_time_s)
        drive = np.zeros(2)
        if torque_error_nm is not None:
            # The constant input's exact contribution over dt: A u T_c (1 − e^(−dt/T_c)).
            drive = cfg.admittance_rad_per_Nms * np.asarray(torque_error_nm, dtype=float)
            drive = drive * cfg.return_time_s * (1.0 - decay)
        offset[:] = np.clip(offset * decay + drive, -cfg.max_offset_rad, cfg.max_offset_rad)
        return offset.copy()

    def update(
        self,
        zmp_ref_m: npt.ArrayLike,
        feet: dict[Side, tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]],
        double_support: bool = False,
    ) -> dict[Side, FloatArray]:
        """Both ankles' offsets for one control period.

        Args:
            zmp_ref_m: the pattern generator's ZMP (world x, y, m).
            feet: per side (sole point s (3,), sole rotation R (3×3, world ← foot), sole
                half sizes (3,), measured CoP (world x, y; NaN when unloaded), f_z (N)).

            double_support: both feet are to be on the floor (the plan's): the force
                difference control acts (module docstring).

        Returns the offsets (roll, pitch) per side, rad (the height offsets:
        :meth:`height_offsets_m`).
        """
        cfg = self.config
        out: dict[Side, FloatArray] = {}
        zmp = np.asarray(zmp_ref_m, dtype=float)
        for side, (sole, rot, half, cop, fz) in feet.items():
            error: FloatArray | None = None
            if fz >= cfg.min_load_N and np.isfinite(cop).all():
                to_foot = rot[:2, :2].T  # a flat foot: its horizontal axes
                wanted = desired_cop_m(to_foot @ (zmp[:2] - sole[:2]), half, cfg.cop_margin_m)
                measured = to_foot @ (np.asarray(cop, dtype=float)[:2] - sole[:2])
                error = torque_error_nm(measured - wanted, fz)
            out[side] = self.step(side, error)
        force_error: float | None = None
        if double_support and cfg.force_difference_gain_m_per_ns > 0.0:
            right, left = feet["right"], feet["left"]
            f_right, f_left = max(right[4], 0.0), max(left[4], 0.0)
            alpha = right_share(zmp[:2], right[0][:2], left[0][:2])
            total = f_right + f_left
            desired = (1.0 - alpha) * total - alpha * total
            force_error = (f_left - f_right) - desired
        self.step_force_difference(force_error)
        return out


def right_share(zmp_m: npt.ArrayLike, right_m: npt.ArrayLike, left_m: npt.ArrayLike) -> float:
    """α: the right foot's share of the normal force for the ZMP ``zmp_m`` between the sole
    points (x, y): its projection on the segment left → right, 0 at the left, 1 at the
    right, clipped to [0, 1] (Kajita 2010's ZMP distributor)."""
    right, left = np.asarray(right_m, dtype=float), np.asarray(left_m, dtype=float)
    span = right - left
    length2 = float(span @ span)
    if length2 <= 0.0:
        return 0.5
    return float(np.clip((np.asarray(zmp_m, dtype=float) - left) @ span / length2, 0.0, 1.0))
