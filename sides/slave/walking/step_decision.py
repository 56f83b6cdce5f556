"""The step decision of the paper (Sec. III-D): walk so that the hands stay in a good part of
the workspace.

"To decide on the next step to be provided to the pattern generator, we considered the
distance of the current position to a reference position of the hands given in the waist
coordinate system. Steps are planned to regulate this error to zero."

With the hands' midpoint h (world) expressed in the waist's horizontal frame (position w,
yaw ψ_w), h_w = R(ψ_w)ᵀ (h − w), and its reference h*_w (where the hands are held
comfortably: where they are at the start, in the robot's ``hold_hands`` posture 0.05 m ahead
of the feet's centre, amid the arms' reach of about ±0.3 m at that height), the error e =
h_w − h*_w (x forward, y left) asks the body to move by e. The hands' heading — the
direction normal to the right-to-left hand axis, in the waist frame — gives the turn error
e_ψ. Each of them has a dead band: below it the robot does not step for it (it stands still
when the person and the operator are still); above it the step covers ``gain`` × (the error
minus the dead band), so that a step never overshoots, clipped by the step limits afterwards
(:func:`sides.slave.walking.footsteps.clip_step`). The turning rule: the robot turns only
when the hands' heading is off by more than ``turn_dead_band_rad``, at most by the turn
limit per step, and the lateral correction of a step is expressed in the frame the turn
leads to.

The frame is the planned feet's (the last two footprints planned: where the body will be
when the queue has been walked), so that the steps already planned count (a Smith predictor:
the planner mode plans 3.2 s ahead, and an error taken from the present body would be
corrected once per queued step, overshooting fourfold). With that frame alone, the robot
cannot keep pace with hands that move: in steady walking at speed v the hands' error in the
planned frame must stay at v · P / gain beyond the dead band, and the body lags the hands by
that plus v · 3.2 s, more than the arms reach at the operator's pace. Hence the velocity
feed-forward (``keep_pace``): the hands' mean velocity over a step period, taken in the same
frame, beyond its own dead band, times the step period P is added to the step — hands moving
at v ask for steps of v · P, the pace that keeps up with them, and the position error only
corrects the offset. A step with the feed-forward never goes farther than the error itself, so
the planned body never passes the hands: when they stop (a hand at the end of its reach stops
too), nothing planned overshoots them, and the robot stops after the queue without stepping
back.

The site adds two rules about the walk's way (how the planned feet moved over the last two
step periods; :mod:`sides.slave.controller.walking`): hands moved *against* it set no pace
(a reversal is asked for by where the hands are, beyond the dead band, not by the person
springing the hands back when a pull ends), and while they are moved *along* it a zero step
marks time instead of ending the walk (:meth:`.generator.PatternGenerator.request`): at
the start of a walk the first footprints, decided in consecutive periods, cover where the
hands are but not where they are going, and closing the walk there froze the closing step at
once — a 20 N pull then stood still for 4 s until the next walk.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import wrap_angle
from sides.slave.walking.footsteps import in_heading_frame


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
    min_step_m: float = Field(
        0.01,
        ge=0,
        description="A step shorter than this (and no turn) is no step: the walk closes "
        "rather than step in place by millimetres, m.",
    )
    min_start_step_m: float = Field(
        0.05,
        ge=0,
        description="A walk starts only for a step at least this long (or a turn of at "
        "least the turn dead band): the first footprints are frozen in the planner's window, "
        "and a wish that has only just crossed the dead band would freeze tiny steps, m.",
    )
    keep_pace: bool = Field(
        True,
        description="Add the hands' velocity times the step period to the step (the velocity "
        "feed-forward of the module docstring).",
    )
    blocked_lead_m: float = Field(
        0.05,
        ge=0,
        description="How far the feed-forward may plan the body past the hands while they are "
        "held back at the end of their reach (their position then understates the pull), m. "
        "No more than the dead band: when the pull ends, the body the lead planned past the "
        "hands must not read as a wish to step back (with 0.1 m it did: "
        "docs/walking-experiments.md#the-lead-past-blocked-hands).",
    )
    velocity_dead_band_m_s: float = Field(
        0.02,
        ge=0,
        description="Below this speed of the hands (mean over a step period) no step is asked "
        "for to keep pace: the body's sway and the hands' noise are no walking, m/s.",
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


def pace_step(
    hands_velocity_m_s: ArrayLike,
    waist_yaw_rad: float,
    step_period_s: float,
    config: StepDecisionConfig,
) -> np.ndarray:
    """The feed-forward (forward m, left m): the hands' velocity (x, y, world) in the waist's
    frame times ``step_period_s`` — the step that keeps pace with them (module docstring);
    zeros if the speed is under ``velocity_dead_band_m_s`` or ``config.keep_pace`` is off."""
    vx, vy = np.asarray(hands_velocity_m_s, dtype=float)[:2]
    if not config.keep_pace or math.hypot(vx, vy) < config.velocity_dead_band_m_s:
        return np.zeros(2)
    return in_heading_frame((vx, vy), waist_yaw_rad) * float(step_period_s)


def decide_step(
    right_m: ArrayLike,
    left_m: ArrayLike,
    waist_xy_m: ArrayLike,
    waist_yaw_rad: float,
    config: StepDecisionConfig,
    pace_m: ArrayLike | None = None,
    lead_m: float = 0.0,
) -> tuple[float, float, float]:
    """The body displacement the next step should make, (forward m, left m, turn rad), in
    the waist's frame (module docstring); (0, 0, 0) inside the dead bands or for a step
    under ``min_step_m``.

    ``pace_m`` (forward, left; :func:`pace_step`), if given, is added, and the step then goes
    no farther than the hands' error itself plus ``lead_m`` (m; the site allows
    ``StepDecisionConfig.blocked_lead_m`` while the hands are held back at the end of their
    reach, where their position understates where they are pulled)."""
    mid, heading = hands_in_waist_frame(right_m, left_m, waist_xy_m, waist_yaw_rad)
    if config.hands_reference_m is None:
        raise ValueError("decide_step: config.hands_reference_m is not set")
    error = mid - np.asarray(config.hands_reference_m)
    forward = config.gain * _beyond(float(error[0]), config.dead_band_m)
    lateral = config.gain * _beyond(float(error[1]), config.dead_band_m)
    turn = config.gain * _beyond(heading, config.turn_dead_band_rad)
    if pace_m is not None:
        pace = np.asarray(pace_m, dtype=float)
        forward = _capped(forward + float(pace[0]), error[0], lead_m)
        lateral = _capped(lateral + float(pace[1]), error[1], lead_m)
    if turn == 0.0 and math.hypot(forward, lateral) < config.min_step_m:
        return 0.0, 0.0, 0.0
    return forward, lateral, turn


def _capped(step: float, error: float, lead_m: float) -> float:
    """``step`` no farther than ``error`` + ``lead_m`` in its own direction (none against the
    error): the feed-forward never carries the planned body past the hands by more than
    ``lead_m`` (no overshoot to undo)."""
    if step > 0.0:
        return min(step, max(float(error) + lead_m, 0.0))
    return max(step, min(float(error) - lead_m, 0.0))


def wants_to_walk(step: tuple[float, float, float]) -> bool:
    """True if the decided step moves or turns the body at all."""
    return any(v != 0.0 for v in step)


def worth_starting(step: tuple[float, float, float], config: StepDecisionConfig) -> bool:
    """True if ``step`` is large enough to start a walk from standing (``min_start_step_m``)."""
    forward, lateral, turn = step
    return math.hypot(forward, lateral) >= config.min_start_step_m or turn != 0.0


def worth_taking(
    step: tuple[float, float, float],
    way_m: ArrayLike,
    idle: bool,
    config: StepDecisionConfig,
) -> bool:
    """True if ``step`` should be requested: a step that starts a walk (``idle``) or goes on
    with a walk that has stalled (its way ``way_m``, forward and left m, is zero: the planned
    feet moved less than a step over the last two periods) must be :func:`worth_starting`; a
    step of a walk under way is always taken.

    Stalled, the walk starts anew as far as the hands are concerned, and a step below the start
    threshold freezes the same tiny steps: when a pull on hands held at the end of their reach
    ends, the arms relax and the hands' midpoint swings sideways and back, which asks for
    centimetre side steps and a step back after the pull. A walk under way is left alone: the
    threshold on every step would refuse a short turning step and stop the walk
    (docs/walk-together.md#the-fix-the-robot-holds-the-hands)."""
    if idle or not np.asarray(way_m, dtype=float).any():
        return worth_starting(step, config)
    return True
