"""The step decision of the paper (Sec. III-D): walk so that the hands stay in a good part of
the workspace.

"To decide on the next step to be provided to the pattern generator, we considered the
distance of the current position to a reference position of the hands given in the waist
coordinate system. Steps are planned to regulate this error to zero."

With the hands' midpoint h (world) expressed in the waist's horizontal frame (position w,
yaw ψ_w), h_w = R(ψ_w)ᵀ (h − w), and its reference h*_w (where the hands are held
comfortably, in half-sitting: about 0.3 m ahead of the waist), the error e = h_w − h*_w
(x forward, y left) asks the body to move by e. The hands' heading — the direction normal to
the right-to-left hand axis, in the waist frame — gives the turn error e_ψ. Each of them has
a dead band: below it the robot does not step for it (it stands still when the person and
the operator are still); above it the step covers ``gain`` × (the error minus the dead band),
so that a step never overshoots, clipped by the step limits afterwards
(:func:`sides.slave.walking.footsteps.clip_step`). The turning rule: the robot turns only
when the hands' heading is off by more than ``turn_dead_band_rad``, at most by the turn limit
per step, and the lateral correction of a step is expressed in the frame the turn leads to.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.slave.walking.footsteps import wrap_angle


class StepDecisionConfig(BaseModel):
    """The reference of the hands in the waist frame, the dead bands and the gain."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    hands_reference_m: tuple[float, float] | None = Field(
        None,
        description="Where the hands' midpoint should be in the waist's horizontal frame "
        "(x forward, y left), m; None: where it is when the robot starts (the site sets it).",
    )
    dead_band_m: float = Field(
        0.05, ge=0, description="Below this offset of the hands no step is asked for, m."
    )
    turn_dead_band_rad: float = Field(
        0.12, ge=0, description="Below this heading error of the hands no turn, rad (7°)."
    )
    min_start_step_m: float = Field(
        0.05,
        ge=0,
        description="A walk starts only for a step at least this long (or a turn of at "
        "least the turn dead band): the first footprints are frozen in the planner's window, "
        "and a wish that has only just crossed the dead band would freeze tiny steps, m.",
    )
    gain: float = Field(
        0.8,
        gt=0,
        le=1,
        description="Fraction of the error beyond the dead band one step covers (≤ 1: no "
        "overshoot).",
    )


def _beyond(value: float, band: float) -> float:
    """``value`` shrunk toward 0 by ``band`` (0 inside the band)."""
    return math.copysign(max(abs(value) - band, 0.0), value)


def hands_in_waist_frame(
    right_m: ArrayLike, left_m: ArrayLike, waist_xy_m: ArrayLike, waist_yaw_rad: float
) -> tuple[np.ndarray, float]:
    """(midpoint (x, y) in the waist's horizontal frame, the hands' heading in it, rad).

    The heading is the direction normal to the right-to-left hand axis, pointing forward:
    0 when the hands are side by side in front of the waist."""
    r = np.asarray(right_m, dtype=float)[:2]
    left = np.asarray(left_m, dtype=float)[:2]
    c, s = math.cos(waist_yaw_rad), math.sin(waist_yaw_rad)
    rot_t = np.array([[c, s], [-s, c]])
    mid = rot_t @ ((r + left) / 2.0 - np.asarray(waist_xy_m, dtype=float)[:2])
    axis = rot_t @ (left - r)  # right → left, ideally +y
    heading = wrap_angle(math.atan2(axis[1], axis[0]) - math.pi / 2.0)
    return mid, heading


def decide_step(
    right_m: ArrayLike,
    left_m: ArrayLike,
    waist_xy_m: ArrayLike,
    waist_yaw_rad: float,
    config: StepDecisionConfig,
) -> tuple[float, float, float]:
    """The body displacement the next step should make, (forward m, left m, turn rad), in
    the waist's frame (module docstring); (0, 0, 0) inside the dead bands."""
    mid, heading = hands_in_waist_frame(right_m, left_m, waist_xy_m, waist_yaw_rad)
    if config.hands_reference_m is None:
        raise ValueError("decide_step: config.hands_reference_m is not set")
    error = mid - np.asarray(config.hands_reference_m)
    forward = config.gain * _beyond(float(error[0]), config.dead_band_m)
    lateral = config.gain * _beyond(float(error[1]), config.dead_band_m)
    turn = config.gain * _beyond(heading, config.turn_dead_band_rad)
    return forward, lateral, turn


def wants_to_walk(step: tuple[float, float, float]) -> bool:
    """True if the decided step moves or turns the body at all."""
    return any(v != 0.0 for v in step)


def worth_starting(step: tuple[float, float, float], config: StepDecisionConfig) -> bool:
    """True if ``step`` is large enough to start a walk from standing (``min_start_step_m``)."""
    forward, lateral, turn = step
    return math.hypot(forward, lateral) >= config.min_start_step_m or turn != 0.0
