"""The footstep logic both pattern generators share: the walk's footprints in time, and where
each foot is at any instant.

Timing of a step j (footprint f_j touches down at t_j; P the step period, D =
``double_support_ratio`` · P the double support, S = P − D the single support): the foot
that goes to f_j lifts off f_{j−2} at t_{j−1} + D = t_j − S and touches down at t_j
(:func:`~.swing.swing_pose`), while the other foot, on f_{j−1}, supports.

A walk starts with the first wish while standing: the first footprint is planted a lead
(the generator's: a preview horizon, or a double support's worth for the MPC) plus P later,
by the foot on the side of the lateral wish (or the right), the queue's last footprint being
the support foot planted one period before the first lift-off. Footprints are appended from
the wishes (each (forward, left, turn) from the last footprint, clipped to the step limits:
:class:`~.footsteps.FootstepQueue`); one closing step brings the feet side by side, and the
walk ends a double support after it touches down. The generator decides which footprints may
still change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from sides.geometry import quat_from_yaw, quat_multiply
from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.footsteps import Footprint, FootstepQueue, Side, other, wrap_angle
from sides.slave.walking.generator import FootTarget
from sides.slave.walking.swing import swing_pose


class StepPlan:
    """The walk's footprints, its timing and the feet's targets (module docstring)."""

    def __init__(
        self,
        right: Footprint,
        left: Footprint,
        feet_quats: Mapping[Side, ArrayLike],
        sole_height_m: float,
        dt_s: float,
        config: WalkingConfig,
        window_s: float,
    ) -> None:
        """Standing on ``right`` and ``left``; ``feet_quats`` the soles' orientations then
        (the footprints' yaws turn them about z); time advances by ``dt_s`` per period;
        ``window_s`` the generator's frozen window (the queue's)."""
        self.config = config
        self.dt_s = float(dt_s)
        self.window_s = float(window_s)
        self.queue = self._queue(right, left)
        self.width_m = math.hypot(left.x_m - right.x_m, left.y_m - right.y_m)
        self.sole_height_m = float(sole_height_m)
        self._quat0 = {s: np.asarray(q, dtype=np.float64) for s, q in feet_quats.items()}
        self._yaw0 = {"right": right.yaw_rad, "left": left.yaw_rad}
        self.standing: dict[Side, Footprint] = {"right": right, "left": left}
        """Where each foot stands between walks."""
        self.ticks = 0
        """k, the control periods since the start: t = k dt."""
        self.first_lift_s: float | None = None
        """The walk's first lift-off (None: no walk)."""
        self.end_s: float | None = None
        """When the walk ends (None: not closing)."""
        self.steps: list[Footprint] = []
        """The footprints of this walk's steps."""
        self._steps_before = 0  # the steps of the walks before this one
        self.decisions: list[tuple[float, Footprint]] = []
        """Every footprint decided, with the time it was decided (s): the walk's log."""

    def _queue(self, right: Footprint, left: Footprint) -> FootstepQueue:
        cfg = self.config
        return FootstepQueue(
            right, left, cfg.step_period_s, self.window_s, cfg.queue_length, cfg.limits
        )

    # -- time ---------------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """The time t = k dt, s, k the periods stepped (an integer). A running sum t += dt
        drifts from k dt by round-off (~2e-10 s after 5 minutes), and sample i + 1 of one
        period's ZMP reference would then not be sample i of the next
        (:class:`~.preview.ZmpReferenceWindow`)."""
        return self.ticks * self.dt_s

    def advance(self) -> None:
        """One control period on."""
        self.ticks += 1

    @property
    def double_support_s(self) -> float:
        """D, s."""
        return self.config.double_support_ratio * self.config.step_period_s

    @property
    def walking(self) -> bool:
        """True from the first weight shift to the end of the last step."""
        if self.first_lift_s is None:
            return False
        started = self.t_s >= self.first_lift_s - self.config.step_period_s
        return started and (self.end_s is None or self.t_s < self.end_s)

    @property
    def idle(self) -> bool:
        """True while no walk is planned or under way (the robot just stands)."""
        over = self.end_s is not None and self.t_s >= self.end_s
        return self.first_lift_s is None or over

    @property
    def over(self) -> bool:
        """True once the walk that was closed has ended."""
        return self.end_s is not None and self.t_s >= self.end_s

    @property
    def steps_taken(self) -> int:
        """The steps completed (touched down) since the robot started, over all walks."""
        return self._steps_before + sum(1 for f in self.steps if f.t_s <= self.t_s)

    # -- footprints ---------------------------------------------------------------------------

    def lateral(self, side: Side, left_m: float) -> float:
        """The swing foot's lateral placement from the support foot for a body shift."""
        sign = 1.0 if side == "left" else -1.0
        return sign * self.width_m + left_m

    def append(
        self,
        forward_m: float,
        left_m: float,
        turn_rad: float,
        offset_m: np.ndarray | None = None,
    ) -> Footprint:
        """The next footprint for the wish, moved by ``offset_m`` (forward, lateral) m in the
        last footprint's frame (the capture step, :mod:`.capture`) before the step limits
        clip it; appended to the steps."""
        side = other(self.queue.last.side)
        forward, lateral = forward_m, self.lateral(side, left_m)
        if offset_m is not None:
            forward, lateral = forward + float(offset_m[0]), lateral + float(offset_m[1])
        foot = self.queue.propose(forward, lateral, turn_rad)
        self.steps.append(foot)
        return foot

    def start(self, lead_s: float, left_m: float) -> tuple[float, Footprint]:
        """A walk from standing: the first footprint to be planted ``lead_s`` + P from now,
        by the foot on the side of ``left_m`` (or the right); the queue holds the standing
        feet, the support foot last, planted D before the first lift-off. Returns the lift-off
        time and the support foot (the first step is the caller's to append)."""
        cfg = self.config
        first_touchdown = self.t_s + lead_s + cfg.step_period_s
        lift = first_touchdown - (cfg.step_period_s - self.double_support_s)
        stepping: Side = "left" if left_m > 0.0 else "right"
        support = self.standing[other(stepping)]
        self.queue = self._queue(self.standing["right"], self.standing["left"])
        # The queue's last footprint must be the support foot, planted one period before.
        others = self.standing[stepping]
        self.queue.footprints = [
            replace(others, t_s=lift - 2 * cfg.step_period_s),
            replace(support, t_s=lift - self.double_support_s),
        ]
        self.first_lift_s = lift
        self.end_s = None
        return lift, support

    def close(self) -> tuple[Footprint, Footprint]:
        """One step that brings the swing foot beside the support foot; the walk ends a double
        support after it touches down. Returns the closing footprint and the support's."""
        last = self.queue.last
        side = other(last.side)
        foot = self.queue.propose(0.0, self.lateral(side, 0.0), 0.0)
        self.steps.append(foot)
        self.end_s = foot.t_s + self.double_support_s
        return foot, last

    def call_off(self) -> None:
        """No walk after all (no step has frozen): standing as before it."""
        self.first_lift_s = None
        self.steps = []

    def restart(self) -> None:
        """Standing again after a walk: the last two footprints are the standing feet."""
        for f in self.queue.footprints[-2:]:
            self.standing[f.side] = f
        self._steps_before += len(self.steps)
        self.first_lift_s = None
        self.end_s = None
        self.steps = []

    def feet_frame(self, steps: list[Footprint] | None = None) -> tuple[np.ndarray, float]:
        """The horizontal frame of the last two of ``steps`` (default: every step of the walk)
        or, with fewer, of the standing feet: their centre (x, y) and mean yaw — where the
        walk is heading, steadier than the swaying waist."""
        steps = self.steps if steps is None else steps
        prints = steps[-2:] if len(steps) >= 2 else None
        if prints is None:
            ordered = [self.standing["right"], self.standing["left"]]
            prints = ordered if not steps else [self.standing[other(steps[-1].side)], steps[-1]]
        a, b = prints
        centre = np.array([(a.x_m + b.x_m) / 2.0, (a.y_m + b.y_m) / 2.0])
        yaw = a.yaw_rad + wrap_angle(b.yaw_rad - a.yaw_rad) / 2.0
        return centre, wrap_angle(yaw)

    # -- the feet -----------------------------------------------------------------------------

    def foot(self, side: Side, t_s: float | None = None) -> FootTarget:
        """Where the ``side`` foot is at ``t_s`` (default: now): on its footprint (the last of
        its side planted by t, or where it stands), or swinging to the next one of its side,
        from lift-off (touchdown − single support) on. One pass over the steps, which are in
        time order."""
        t = self.t_s if t_s is None else t_s
        current = self.standing[side]
        target = None
        for f in self.steps:
            if f.side != side:
                continue
            if f.t_s <= t:
                current = f
            else:
                target = f
                break
        if target is not None:
            single = self.config.step_period_s - self.double_support_s
            lift = target.t_s - single
            if t >= lift:
                p, yaw, v, yaw_rate = swing_pose(
                    current, target, t, lift, single, self.config.swing_height_m, self.sole_height_m
                )
                twist = np.array([v[0], v[1], v[2], 0.0, 0.0, yaw_rate])
                return FootTarget(p, self._quat(side, yaw), twist, False)
        p = np.array([current.x_m, current.y_m, self.sole_height_m])
        return FootTarget(p, self._quat(side, current.yaw_rad), np.zeros(6), True)

    def _quat(self, side: Side, yaw_rad: float) -> np.ndarray:
        """The sole's orientation: its standing orientation turned by the footprint's yaw."""
        return quat_multiply(quat_from_yaw(yaw_rad - self._yaw0[side]), self._quat0[side])


class PlannedWalk:
    """What of a pattern generator's face its :class:`StepPlan` answers: the time, whether
    it walks, the steps taken and the footprints decided (the generators inherit it)."""

    plan: StepPlan

    @property
    def t_s(self) -> float:
        """The generator's time t = k dt, s (:attr:`StepPlan.t_s`)."""
        return self.plan.t_s

    @property
    def walking(self) -> bool:
        """True from the first weight shift to the end of the last step."""
        return self.plan.walking

    @property
    def idle(self) -> bool:
        """True while no walk is planned or under way (the robot just stands)."""
        return self.plan.idle

    @property
    def steps_taken(self) -> int:
        """The steps completed (touched down) since the robot started, over all walks."""
        return self.plan.steps_taken

    @property
    def decisions(self) -> list[tuple[float, Footprint]]:
        """Every footprint decided, with the time it was decided (s): the walk's log."""
        return self.plan.decisions
