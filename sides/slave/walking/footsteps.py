"""Footprints, the step limits and the planner mode's footprint queue (paper Sec. III-C).

A footprint is where a foot will stand: the sole's centre (x, y) on the floor and its yaw,
world frame, the side, and the time it becomes a support foot. The walk alternates sides;
each step lasts ``step_period_s`` (single support, then the double-support share of it).

The paper's planner mode: "four footprints had to be provided to the algorithm. A new
footprint is then added each time one step has been executed by the robot", and the
pattern generator "plans within a fixed window" in which footprints can no longer change.
:class:`FootstepQueue` is that queue: it holds the footprints ahead (``queue_length``), the
window of ``window_s`` from now is frozen, and :meth:`FootstepQueue.propose` clips a new
footprint to the robot's limits relative to the foot it follows (:func:`clip_step`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import wrap_angle

Side = Literal["right", "left"]
#: Both feet, right first.
SIDES: tuple[Side, Side] = ("right", "left")


def other(side: Side) -> Side:
    """The other foot."""
    return "left" if side == "right" else "right"


def in_heading_frame(xy: ArrayLike, heading_rad: float) -> np.ndarray:
    """A horizontal vector (x, y, world) in the frame turned by ``heading_rad``: R(ψ)ᵀ v,
    (forward, left)."""
    x, y = np.asarray(xy, dtype=np.float64)[:2]
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([c * x + s * y, -s * x + c * y])


@dataclass(frozen=True)
class Footprint:
    """Where a foot stands: sole centre (x_m, y_m) and yaw_rad (world), its side, and the
    time t_s it is planted (the start of the double support that makes it a support)."""

    x_m: float
    y_m: float
    yaw_rad: float
    side: Side
    t_s: float

    def relative_to(self, ref: Footprint) -> tuple[float, float, float]:
        """(forward m, left m, turn rad) of this footprint in ``ref``'s frame."""
        dx, dy = self.x_m - ref.x_m, self.y_m - ref.y_m
        c, s = math.cos(ref.yaw_rad), math.sin(ref.yaw_rad)
        return c * dx + s * dy, -s * dx + c * dy, wrap_angle(self.yaw_rad - ref.yaw_rad)


class StepLimits(BaseModel):
    """The robot's step limits, in the frame of the foot the step follows (paper Sec. III-C:
    footprints are clipped to what HRP-2 can do)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    min_width_m: float = Field(0.16, gt=0, description="Least lateral spacing of the feet, m.")
    max_width_m: float = Field(0.30, gt=0, description="Largest lateral spacing, m.")
    max_forward_m: float = Field(
        0.20,
        gt=0,
        description="Longest step forward, m: the longest with which the planner mode keeps "
        "its balance bounds at 0.8 s steps (0.25 m does not: "
        "docs/walking-experiments.md#the-longest-step-forward).",
    )
    max_backward_m: float = Field(0.15, gt=0, description="Longest step backward, m.")
    max_turn_rad: float = Field(
        0.35, gt=0, description="Largest yaw change of one step, rad (about 20°)."
    )


def clip_step(
    forward_m: float, left_m: float, turn_rad: float, side: Side, limits: StepLimits
) -> tuple[float, float, float]:
    """A step (in the frame of the support foot, for the ``side`` foot) within ``limits``.

    The swing foot must land on its own side of the support foot: ``left_m`` in
    [min_width, max_width] for a left step, in [−max_width, −min_width] for a right one.
    """
    forward = min(max(forward_m, -limits.max_backward_m), limits.max_forward_m)
    sign = 1.0 if side == "left" else -1.0
    width = min(max(sign * left_m, limits.min_width_m), limits.max_width_m)
    turn = min(max(turn_rad, -limits.max_turn_rad), limits.max_turn_rad)
    return forward, sign * width, turn


def footprint_after(
    support: Footprint, forward_m: float, left_m: float, turn_rad: float, t_s: float
) -> Footprint:
    """The other foot's footprint ``(forward, left, turn)`` from ``support``, planted at
    ``t_s`` (no clipping: see :func:`clip_step`)."""
    c, s = math.cos(support.yaw_rad), math.sin(support.yaw_rad)
    return Footprint(
        support.x_m + c * forward_m - s * left_m,
        support.y_m + s * forward_m + c * left_m,
        wrap_angle(support.yaw_rad + turn_rad),
        other(support.side),
        t_s,
    )


class FootstepQueue:
    """The planner mode's queue: the footprints planted and to come, the frozen window.

    Attributes:
        footprints: planted and planned footprints, in time order (the last two planted are
            kept: the current support feet).
        step_period_s: time between two plantings.
        window_s: footprints planted less than this ahead of now are frozen.
        queue_length: how many planned footprints the generator is given ahead.
        limits: the step limits.
    """

    def __init__(
        self,
        right: Footprint,
        left: Footprint,
        step_period_s: float,
        window_s: float,
        queue_length: int,
        limits: StepLimits,
    ) -> None:
        """Standing on ``right`` and ``left`` (both planted at their ``t_s``)."""
        if not (step_period_s > 0.0 and window_s >= 0.0 and queue_length >= 1):
            raise ValueError(
                "FootstepQueue: need step_period_s > 0, window_s ≥ 0 and queue_length ≥ 1"
            )
        first, second = sorted((right, left), key=lambda f: f.t_s)
        self.footprints: list[Footprint] = [first, second]
        self.step_period_s = float(step_period_s)
        self.window_s = float(window_s)
        self.queue_length = int(queue_length)
        self.limits = limits

    @property
    def last(self) -> Footprint:
        """The latest footprint (planted or planned)."""
        return self.footprints[-1]

    def planned(self, t_s: float) -> list[Footprint]:
        """The footprints planted after ``t_s``."""
        return [f for f in self.footprints if f.t_s > t_s]

    def frozen(self, t_s: float) -> list[Footprint]:
        """The planned footprints inside the window: no longer changeable at ``t_s``."""
        return [f for f in self.planned(t_s) if f.t_s <= t_s + self.window_s]

    def wants_step(self, t_s: float) -> bool:
        """True if fewer than ``queue_length`` footprints are planned ahead of ``t_s``."""
        return len(self.planned(t_s)) < self.queue_length

    def propose(self, forward_m: float, left_m: float, turn_rad: float) -> Footprint:
        """Append the next footprint, ``(forward, left, turn)`` from the last one, clipped to
        the limits, planted one step period after it; returns it."""
        support = self.last
        side = other(support.side)
        step = clip_step(forward_m, left_m, turn_rad, side, self.limits)
        footprint = footprint_after(support, *step, t_s=support.t_s + self.step_period_s)
        self.footprints.append(footprint)
        return footprint

    def replace_unfrozen(self, t_s: float, steps: Sequence[tuple[float, float, float]]) -> None:
        """Replan: drop the planned footprints beyond the window and append ``steps``
        (each ``(forward, left, turn)`` from the previous footprint)."""
        horizon = t_s + self.window_s
        self.footprints = [f for f in self.footprints if f.t_s <= horizon]
        for step in steps:
            self.propose(*step)

    def forget_before(self, t_s: float) -> None:
        """Drop the footprints no longer needed: all but the last two planted by ``t_s``."""
        planted = [f for f in self.footprints if f.t_s <= t_s]
        keep = planted[-2:] + self.planned(t_s)
        self.footprints = keep
