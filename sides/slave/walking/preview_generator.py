"""The planner mode's pattern generator (paper Sec. III-C): Kajita's preview control on a queue
of frozen footprints.

The ZMP reference follows the footprints (:mod:`.step_plan` for their timing): on f_{j−1}
from t_{j−1} + D, moving to f_j during [t_j, t_j + D]; before the first step it goes from
where the robot stands to the first support foot during the double support that ends at the
first lift-off; after the last step, to the middle of the two last footprints plus the CoM's
offset from the feet's centre when the robot started, so that a robot at rest stays at rest.
The preview control (:mod:`.preview`) gives the CoM that tracks it.

A walk's first footprint is planted ``preview_s`` + P after the first wish, so that the
preview sees the ZMP's first motion a whole horizon ahead (two horizons with the second
stage). While the wishes go on, a footprint is appended each time fewer than
``queue_length`` are planned (the paper: "a new footprint is then added each time one step
has been executed"); footprints inside ``window_s`` never change. When the wishes stop, one
closing step brings the feet side by side, and the walk ends.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.footsteps import SIDES, Footprint, Side
from sides.slave.walking.generator import WalkingReference, checked_lean
from sides.slave.walking.preview import (
    PreviewController,
    SupportPoint,
    ZmpReferenceWindow,
    preview_gains,
)
from sides.slave.walking.second_stage import LegMasses, SecondStage
from sides.slave.walking.step_plan import PlannedWalk, StepPlan

XY = slice(0, 2)


class PreviewGenerator(PlannedWalk):
    """Frozen footprints → the preview's CoM and the feet, one period at a time (module)."""

    def __init__(
        self,
        right: Footprint,
        left: Footprint,
        com_m: ArrayLike,
        feet_quats: Mapping[Side, ArrayLike],
        sole_height_m: float,
        dt_s: float,
        gravity_m_s2: float,
        config: WalkingConfig,
        leg_masses: LegMasses | None = None,
    ) -> None:
        """Standing on ``right`` and ``left`` with the CoM at ``com_m`` (3,); ``feet_quats``
        the soles' orientations then; ``leg_masses`` the robot's three-mass model (needed by
        ``config.preview.second_stage``)."""
        self.config = config
        settings = config.preview
        self.plan = StepPlan(
            right, left, feet_quats, sole_height_m, dt_s, config, settings.window_s
        )
        com = np.asarray(com_m, dtype=np.float64)
        self.com_height_m = float(com[2])
        gains = preview_gains(
            self.dt_s,
            self.com_height_m,
            gravity_m_s2,
            settings.preview_s,
            settings.q_zmp,
            settings.r_jerk,
        )
        self.preview = PreviewController(gains, com[XY])
        n_ref = self.preview.reference_length
        ratio = config.double_support_ratio
        self._zmp_now = ZmpReferenceWindow(self.dt_s, n_ref, ratio)
        self._zmp_ahead = ZmpReferenceWindow(self.dt_s, n_ref, ratio)  # the second stage's
        self.second: SecondStage | None = None
        if settings.second_stage:
            if leg_masses is None:
                raise ValueError("PreviewGenerator: preview.second_stage needs leg_masses")
            soles = {
                side: np.array([f.x_m, f.y_m, float(sole_height_m)])
                for side, f in zip(SIDES, (right, left), strict=True)
            }
            self.second = SecondStage(gains, com, soles, leg_masses, gravity_m_s2)
        centre = np.array([(right.x_m + left.x_m) / 2.0, (right.y_m + left.y_m) / 2.0])
        self.rest_offset_m = com[XY] - centre  # the CoM's offset from the feet at rest
        self._support: list[SupportPoint] = [SupportPoint(0.0, *com[XY])]

    @property
    def dt_s(self) -> float:
        """The control period, s (the step plan's)."""
        return self.plan.dt_s

    # -- the pattern generator's face ---------------------------------------------------------

    def feet_frame(self) -> tuple[np.ndarray, float]:
        """The frame of the last two footprints, planted or planned."""
        return self.plan.feet_frame()

    def request(
        self, forward_m: float, left_m: float, turn_rad: float, *, mark_time: bool = False
    ) -> None:
        """The step decision's wish (:meth:`.generator.PatternGenerator.request`): a walk
        starts with a wish while standing; a footprint is appended for each wish (or a step
        in place, ``mark_time``) while fewer than ``queue_length`` are planned; no wish then
        closes the walk."""
        plan = self.plan
        moving = any(v != 0.0 for v in (forward_m, left_m, turn_rad))
        if plan.over:
            self._restart()
        if plan.first_lift_s is None:
            if moving:
                self._start(forward_m, left_m, turn_rad)
            return
        if plan.end_s is not None:  # closing: the last step is planned
            return
        if not plan.queue.wants_step(plan.t_s):
            return
        if moving or mark_time:
            self._append(forward_m, left_m, turn_rad)
        else:
            self._close()

    # -- footprints and the ZMP reference -----------------------------------------------------

    def _append(self, forward_m: float, left_m: float, turn_rad: float) -> None:
        plan = self.plan
        foot = plan.append(forward_m, left_m, turn_rad)
        plan.decisions.append((plan.t_s, foot))
        self._support.append(SupportPoint(foot.t_s + plan.double_support_s, foot.x_m, foot.y_m))

    def _start(self, forward_m: float, left_m: float, turn_rad: float) -> None:
        plan, settings = self.plan, self.config.preview
        lead = settings.preview_s
        if self.second is not None:  # stage one runs a preview ahead: two previews
            lead += settings.preview_s
        now = plan.t_s
        lift, support = plan.start(lead, left_m)
        here = self.preview.zmp_m
        self._support = [
            SupportPoint(now, *here),
            SupportPoint(lift - self.config.step_period_s, *here),
            SupportPoint(lift, support.x_m, support.y_m),
        ]
        self._append(forward_m, left_m, turn_rad)

    def _close(self) -> None:
        """The closing step; the ZMP ends between the feet, plus the CoM's offset at rest
        turned by the closing footprint's yaw."""
        plan = self.plan
        foot, last = plan.close()
        plan.decisions.append((plan.t_s, foot))
        centre = np.array([(foot.x_m + last.x_m) / 2.0, (foot.y_m + last.y_m) / 2.0])
        c, s = math.cos(foot.yaw_rad), math.sin(foot.yaw_rad)
        offset = np.array([[c, -s], [s, c]]) @ self.rest_offset_m
        self._support.append(SupportPoint(foot.t_s + plan.double_support_s, *(centre + offset)))

    def _restart(self) -> None:
        """Standing again after a walk, the ZMP reference where it ended."""
        self.plan.restart()
        self._support = [SupportPoint(self.plan.t_s, *self._support[-1][1:])]

    # -- the references -----------------------------------------------------------------------

    def step(
        self,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        lean_xy_m: ArrayLike | None = None,
    ) -> WalkingReference:
        """Advance one period; the references at the new time. The preview control runs open
        loop (the paper's planner mode) and ignores the measured CoM.

        ``lean_xy_m`` (2,) [m], if given, is the static CoM shift Δc that keeps the robot's
        ZMP at the footprints' reference under the hands' wrenches
        (:func:`.stabilizer.wrench_com_offset`, filtered), held over the horizon. The
        wrenches move the robot's ZMP from the cart-table's by −Δc, so the preview tracks
        the shifted reference p_ref + Δc. The returned ``zmp_m`` stays the footprints'
        (where the feet are to feel the ZMP)."""
        lean = checked_lean(lean_xy_m)
        plan = self.plan
        ref = self._zmp_now.at(self._support, plan.ticks)
        if self.second is None:
            com, com_vel, _, _ = self.preview.step(ref + lean)
        else:
            com, com_vel = self._two_stages(ref, lean)
        plan.advance()
        feet = {side: plan.foot(side) for side in SIDES}
        return WalkingReference(
            np.array([com[0], com[1], self.com_height_m]),
            np.array([com_vel[0], com_vel[1], 0.0]),
            ref[1].copy(),
            feet,
            plan.walking,
        )

    def _two_stages(self, zmp_ref: np.ndarray, lean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The paper's two stages (:mod:`.second_stage`): stage one a preview ahead, on the
        reference from t + T (T = N dt, the preview's N samples); its CoM and the feet at
        t + T + dt into the buffer; stage two on p_ref − p_mb over [t, t + T]; the CoM at
        t + dt is c₁ + Δc. Both references are shifted by the ``lean`` (:meth:`step`)."""
        assert self.second is not None
        ahead = self.plan.ticks + self.preview.gains.n_preview
        ref_ahead = self._zmp_ahead.at(self._support, ahead)
        com1, _, acc1, _ = self.preview.step(ref_ahead + lean)
        after = (ahead + 1) * self.dt_s
        soles = {side: self.plan.foot(side, after).position for side in SIDES}
        height = self.com_height_m
        self.second.push(np.array([*com1, height]), np.array([*acc1, 0.0]), soles)
        delta, delta_vel = self.second.correction(zmp_ref + lean)
        com_next = self.second.next[0][XY]
        vel_next = self._stage_one_velocity()
        return com_next + delta, vel_next + delta_vel

    def _stage_one_velocity(self) -> np.ndarray:
        """Stage one's CoM velocity at t + dt, by the central difference in the buffer."""
        assert self.second is not None
        items = self.second.buffer
        return (items[3][0][XY] - items[1][0][XY]) / (2.0 * self.dt_s)
