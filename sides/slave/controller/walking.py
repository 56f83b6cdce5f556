"""Walking: the step decision from the hands (Sec. III-D) and the pattern generator's period.

Every control period the hands (the grasp points, as the physics has them) are taken in the
frame of the planned feet's centre (the last two footprints), averaged over the last step
period: the body's sway carries them ±5 cm sideways at the step frequency, which must not
read as a wish to step sideways. The pace to keep is the hands' admittance velocity B⁻¹ f
(where the operator's and the person's forces move them), averaged likewise: unlike the
hands' own motion it holds while a hand is at the end of its reach, and it is gone one period
after a pull ends. Two rules about the walk's way (how the planned feet's centre moved over
the last two step periods): hands moved against it set no pace (a reversal is asked for by
where the hands are, beyond the dead band, not by a brief motion), and while they are moved
along it a wish the planned steps have covered already marks time instead of ending the walk.

The step rule, :func:`~sides.slave.walking.step_decision.decide_step` by default, is the
public seam: a test or a benchmark gives its own (a scripted wish) to walk a known pattern.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from sides.geometry import quat_yaw
from sides.slave.config import SlaveSiteConfig
from sides.slave.controller.stack import HANDS, RobotStack
from sides.slave.robot import FEET, HumanoidModel
from sides.slave.walking import (
    Footprint,
    MpcGenerator,
    PatternGenerator,
    PreviewGenerator,
    StepDecisionConfig,
    WalkingReference,
    decide_step,
)
from sides.slave.walking.footsteps import in_heading_frame
from sides.slave.walking.second_stage import leg_masses
from sides.slave.walking.step_decision import hands_in_waist_frame, pace_step, worth_taking
from sides.slave.walking.window import SlidingWindow

Wish = tuple[float, float, float]
"""A step wish: the body's displacement (forward m, left m, turn rad) in the feet's frame."""


class StepRule(Protocol):
    """The step decision's rule, as :func:`~sides.slave.walking.step_decision.decide_step`:
    the hands (right, left, world m), the feet's centre and heading, the settings, the pace
    (forward, left) m and the lead m give the wish."""

    def __call__(
        self,
        right_m: ArrayLike,
        left_m: ArrayLike,
        waist_xy_m: ArrayLike,
        waist_yaw_rad: float,
        config: StepDecisionConfig,
        pace_m: ArrayLike | None = None,
        lead_m: float = 0.0,
    ) -> Wish: ...


class BlockedHands(Protocol):
    """Whether a hand is held back at the end of its reach along a pace (forward, left) m."""

    def __call__(self, pace_m: np.ndarray) -> bool: ...


class WalkingControl:
    """The pattern generator and the step decision that feeds it (module docstring)."""

    def __init__(
        self,
        robot: HumanoidModel,
        stack: RobotStack,
        com_start_m: np.ndarray,
        config: SlaveSiteConfig,
        pattern_generator: str,
        control_dt_s: float,
        grasp_positions_m: list[np.ndarray],
        step_rule: StepRule = decide_step,
        log: logging.Logger | logging.LoggerAdapter[logging.Logger] | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        """Standing where the controller's model ``stack`` stands, the CoM at ``com_start_m``;
        ``pattern_generator`` is the scenario's (``preview``: :class:`PreviewGenerator`, or
        ``mpc``: :class:`MpcGenerator`); the hands' reference
        of the step decision is where ``grasp_positions_m`` (right, left) are now unless the
        config sets it; ``clock`` (s) times the pattern generator's periods."""
        self.config = config
        self.clock = clock
        self.control_dt_s = control_dt_s
        self.step_rule = step_rule
        self.log = log if log is not None else logging.getLogger(__name__)
        soles = {side: stack.site_pose(f"{side[0]}sole") for side in FEET}
        prints = {
            side: Footprint(float(p.position[0]), float(p.position[1]), quat_yaw(p.quat), side, 0.0)
            for side, p in soles.items()
        }
        standing = (
            prints["right"],
            prints["left"],
            com_start_m,
            {side: p.quat for side, p in soles.items()},
            float(soles["right"].position[2]),
            control_dt_s,
            float(-robot.model.opt.gravity[2]),
            config.walking,
        )
        self.walker: PatternGenerator
        if pattern_generator == "mpc":
            self.walker = MpcGenerator(*standing)
        else:
            second = config.walking.preview.second_stage  # it needs the three-mass model
            self.walker = PreviewGenerator(
                *standing, leg_masses=leg_masses(robot) if second else None
            )
        self.step_decision = self._with_hands_reference(config.step_decision, grasp_positions_m)
        step_samples = round(config.walking.step_period_s / control_dt_s)
        self._hands_history = SlidingWindow(step_samples, (len(HANDS), 3))
        self._intent_history = SlidingWindow(step_samples, (3,))
        #: The planned feet's centre over the last two step periods (the walk's way: one
        #: footprint is appended per period, so one period may hold no change).
        self._frame_history: deque[np.ndarray] = deque(maxlen=2 * step_samples)
        self.step_wish: Wish = (0.0, 0.0, 0.0)
        """The last wish the pattern generator was given."""
        self.walk_ref: WalkingReference | None = None
        """The pattern generator's last reference (None before the first period)."""
        self.pg_ms = 0.0
        """The time of the last pattern-generator period by :attr:`clock`, ms."""

    def _with_hands_reference(
        self, decision: StepDecisionConfig, grasp_positions_m: list[np.ndarray]
    ) -> StepDecisionConfig:
        """The step decision's settings, its hands' reference where the hands are now."""
        if decision.hands_reference_m is not None:
            return decision
        centre, yaw = self.walker.feet_frame()
        mid, _ = hands_in_waist_frame(grasp_positions_m[0], grasp_positions_m[1], centre, yaw)
        return decision.model_copy(update={"hands_reference_m": (float(mid[0]), float(mid[1]))})

    def step(
        self,
        grasp_positions_m: list[np.ndarray],
        intent_m_s: np.ndarray,
        hands_blocked: BlockedHands,
        com_xy_m: np.ndarray,
        com_velocity_xy_m_s: np.ndarray,
        lean_xy_m: np.ndarray,
    ) -> tuple[WalkingReference, bool]:
        """One period: the wish from the hands (``grasp_positions_m`` right and left, world;
        ``intent_m_s`` their mean admittance velocity), the pattern generator's period from
        the measured CoM and the lean the hands ask for. Returns the reference and whether
        the robot was walking before this period."""
        walker = self.walker
        centre, yaw = walker.feet_frame()
        self._hands_history.append(grasp_positions_m)
        self._intent_history.append(intent_m_s)
        right, left = self._hands_history.mean()
        velocity = self._intent_history.mean()
        pace = pace_step(velocity, yaw, self.config.walking.step_period_s, self.step_decision)
        way = self._walk_way(centre, yaw)
        if float(pace @ way) < 0.0:
            pace = np.zeros(2)
        lead = self.step_decision.blocked_lead_m if hands_blocked(pace) else 0.0
        wish = self.step_rule(right, left, centre, yaw, self.step_decision, pace, lead)
        if not worth_taking(wish, way, walker.idle, self.step_decision):
            wish = (0.0, 0.0, 0.0)
        was_walking = walker.walking
        decided = len(walker.decisions)
        began = self.clock()
        # While the hands are moved on the walk's way, a wish that the planned steps have
        # already covered marks time rather than ending the walk.
        walker.request(*wish, mark_time=float(pace @ way) > 0.0)
        ref = walker.step(com_xy_m, com_velocity_xy_m_s, lean_xy_m=lean_xy_m)
        self.pg_ms = (self.clock() - began) * 1e3
        self.step_wish = wish
        for t_s, foot in walker.decisions[decided:]:
            self.log.info(
                "step decided at %.2f s: %s foot to (%.3f, %.3f) m, yaw %.3f rad, down at %.2f s",
                t_s,
                foot.side,
                foot.x_m,
                foot.y_m,
                foot.yaw_rad,
                foot.t_s,
            )
        self.walk_ref = ref
        return ref, was_walking

    def _walk_way(self, centre_xy_m: np.ndarray, yaw_rad: float) -> np.ndarray:
        """The walk's way (forward, left) m in the feet's frame: how far the planned feet's
        centre moved over the last two step periods; zeros while standing or below a step."""
        self._frame_history.append(centre_xy_m)
        way = centre_xy_m - self._frame_history[0]
        if self.walker.idle or float(np.hypot(*way)) < self.step_decision.min_step_m:
            return np.zeros(2)
        return in_heading_frame(way, yaw_rad)
