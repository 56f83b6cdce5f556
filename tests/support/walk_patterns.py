"""Walking patterns in MuJoCo with both pattern generators: the harness that
``tests/benchmarks/bench_walk_patterns.py`` prints a table of and ``tests/test_walk_patterns.py``
holds to the bounds.

The robot site runs alone, in-process, with ``slave.walking: true`` and the CoM from Kajita's
preview control (``preview``) or the online MPC (``mpc``); the step decision is replaced by a
scripted wish, as in ``tests/test_slave_site.py`` (from ``WISH_FROM_S``; the wish is the
body's displacement, (forward m, left m, turn rad) in the feet frame). Each wish is the
displacement that remains from the planner's feet frame (its planned — with the MPC, frozen
— footprints, not the swaying waist) to the pattern's goal, clipped to the pattern's step
(:class:`ScriptedWalk`), so that the footprints cover the pattern exactly:

- ``forward-back``: ``FORWARD_STEP_M`` steps to ``FORWARD_DISTANCE_M`` ahead, then
  ``BACKWARD_STEP_M`` steps back to the start;
- ``sideways``: ``LATERAL_STEP_M`` to the left per step, to ``LATERAL_DISTANCE_M``;
- ``turn``: a quarter turn to the left on the spot, ``TURN_STEP_RAD`` per step;
- ``arc``: a quarter of a circle to the left, ``ARC_FORWARD_M`` forward and ``ARC_TURN_RAD``
  of turn per step.

Then the wish stops (the planner closes the walk with one step) and the robot stands
``SETTLE_S``. Each run's measures (:class:`PatternResult`, one row of the bench's table):
the pattern, the generator, whether the robot fell, the smallest margin of the measured ZMP
(ankle sensors) inside the support polygon (``site.zmp_margin_m``), the largest tilt of a
sole, the RMS distance (x, y) of the physics' CoM (the subtree of the root body, the waist) to
the walker's CoM reference (``walk_ref.com_m`` of ``site.controller.walking``, "the plan") and
to the CoM task's target (``site.controller.stack.com.target``: the plan plus the
stabilizer's offset) — the CoM taken in the controller's world, relative to the loaded sole
where the controller has it (``site.controller.sensed_to_controller``), as the plan is — the
soles' drift from the controller's at the end (they slip a few millimetres per step; it is
not a CoM tracking error), the MPC's infeasible QPs, what was achieved (the waist's
displacement and turn), simulated and wall seconds. The bounds: no fall, ZMP margin
≥ 1 cm, feet < 1°, CoM within 2 cm RMS of the plan (:attr:`PatternResult.bounds_met`;
``tests/test_walk_patterns.py`` asserts them).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sides.slave.config import CONFIG
from sides.slave.controller import StepRule
from sides.slave.site import SlaveHrp2
from sides.slave.soles import foot_tilt_rad
from sides.slave.walking import MpcGenerator, WalkingConfig, decide_step
from tests.conftest import site_context
from tests.support.robot_site import (
    FOOT_TILT_MAX_RAD,
    STEP_NS,
    STEP_S,
    ZMP_MARGIN_MIN_M,
    Generator,
    walking_of,
    walking_scenario,
)

Pattern = Literal["forward-back", "sideways", "turn", "arc"]
Wish = tuple[float, float, float]

PATTERNS: tuple[Pattern, ...] = ("forward-back", "sideways", "turn", "arc")

WISH_FROM_S = 0.5
"""The scripted wish starts here (the robot stands before), s."""
SETTLE_S = 2.0
"""The run ends this long after the walk has, s."""
MAX_SIM_S = 90.0
"""A run gives up here, s (the longest, forward-back, takes about 40 s)."""
STOP_TOLERANCE_M = 0.02
"""The wish stops when the feet frame is this close to the goal, m…"""
STOP_TOLERANCE_RAD = 0.01
"""…and its yaw this close, rad."""

FORWARD_DISTANCE_M = 3.0
FORWARD_STEP_M = 0.15
"""Forward steps, m: the planner mode's fastest stride within the balance bounds is about
0.15 m at 0.8 s (bench_push.py's speed table); with 0.2 m steps the 3 m walk and back kept
the ZMP only 0.2 cm inside the soles (measured; 2.7 cm with 0.15 m)."""
BACKWARD_STEP_M = 0.15
"""(the step limit backward, StepLimits.max_backward_m)"""
LATERAL_DISTANCE_M = 1.0
LATERAL_STEP_M = 0.1
QUARTER_TURN_RAD = math.pi / 2.0
TURN_STEP_RAD = 0.3
ARC_FORWARD_M = 0.15
ARC_TURN_RAD = 0.2

_STOP: Wish = (0.0, 0.0, 0.0)
COM_RMS_MAX_M = 0.02
"""The bound on the CoM's RMS distance to the plan, m (with ZMP_MARGIN_MIN_M and
FOOT_TILT_MAX_RAD from tests/support/robot_site.py)."""


def walking_site(
    generator: Generator,
    walking: WalkingConfig | None = None,
    step_rule: StepRule = decide_step,
) -> SlaveHrp2:
    """The robot site of the tests with walking on and ``generator`` (and the walking
    settings ``walking``; None: the product's), its steps decided by ``step_rule``."""
    ctx = site_context("slave", walking_scenario(generator))
    ctx.log.setLevel(logging.CRITICAL)  # a fall is an outcome here, not an error
    if walking is None:
        return SlaveHrp2(ctx, step_rule=step_rule)
    config = CONFIG.model_copy(update={"walking": walking})
    return SlaveHrp2(ctx, config=config, step_rule=step_rule)


def _clip(value: float, bound: float) -> float:
    """``value`` clipped to ± ``bound``."""
    return max(-bound, min(bound, value))


class ScriptedWalk:
    """A pattern's step wish: the displacement (forward, left, turn) that remains from the
    planner's feet frame to the pattern's goal, each part clipped to the pattern's step
    (module docstring).

    The planner reads the wish as one step's displacement with both generators (with the
    MPC: each replanned step beyond ``mpc.window_s`` is the wish), so the bound is one step.
    """

    def __init__(self, pattern: Pattern, site: SlaveHrp2) -> None:
        self.pattern = pattern
        self.walker = walking_of(site).walker
        self.steps_ahead = 1
        centre, yaw = self.walker.feet_frame()
        self.start = (centre.copy(), yaw)
        self.goal = self._first_goal()
        self.backward = False
        self.done = False

    def _pose(self, forward_m: float, left_m: float, turn_rad: float) -> tuple[np.ndarray, float]:
        """The pose (centre, yaw) ``(forward, left, turn)`` from the start pose."""
        (x, y), yaw = self.start
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * forward_m - s * left_m, y + s * forward_m + c * left_m]), (
            yaw + turn_rad
        )

    def _first_goal(self) -> tuple[np.ndarray, float]:
        if self.pattern == "forward-back":
            return self._pose(FORWARD_DISTANCE_M, 0.0, 0.0)
        if self.pattern == "sideways":
            return self._pose(0.0, LATERAL_DISTANCE_M, 0.0)
        if self.pattern == "turn":
            return self._pose(0.0, 0.0, QUARTER_TURN_RAD)
        radius = ARC_FORWARD_M / ARC_TURN_RAD
        return self._pose(radius, radius, QUARTER_TURN_RAD)

    def _remaining(self) -> tuple[float, float, float]:
        """The goal in the feet frame: (forward m, left m, turn rad)."""
        centre, yaw = self.walker.feet_frame()
        goal_xy, goal_yaw = self.goal
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = goal_xy - centre
        return c * dx + s * dy, -s * dx + c * dy, math.remainder(goal_yaw - yaw, 2.0 * math.pi)

    def wish(self) -> Wish:
        """The wish now; (0, 0, 0) once the pattern is covered (then for good)."""
        wish = _STOP if self.done else self._pattern_wish()
        self.done = self.done or wish == _STOP
        return wish

    def _pattern_wish(self) -> Wish:
        forward, left, turn = self._remaining()
        placed = math.hypot(forward, left) < STOP_TOLERANCE_M or self.pattern == "arc"
        arrived = placed and abs(turn) < STOP_TOLERANCE_RAD  # (an arc: by its turn)
        if arrived and self.pattern == "forward-back" and not self.backward:
            self.backward = True
            self.goal = self.start
            forward, left, turn = self._remaining()
            arrived = False
        if arrived:
            return _STOP
        n = self.steps_ahead
        if self.pattern == "arc":  # forward in proportion to the turn: a circle
            turn = _clip(turn, n * ARC_TURN_RAD)
            return (turn * ARC_FORWARD_M / ARC_TURN_RAD, 0.0, turn)
        step = BACKWARD_STEP_M if forward < 0.0 else FORWARD_STEP_M
        return (
            _clip(forward, n * step),
            _clip(left, n * LATERAL_STEP_M),
            _clip(turn, n * TURN_STEP_RAD),
        )


class ScriptedDecision:
    """A step rule (the site's ``step_rule``) that wishes :attr:`decide`'s wish: set it once
    what it reads (the site's walker) exists; until then no step."""

    def __init__(self) -> None:
        self.decide: Callable[[], Wish] = lambda: _STOP

    def __call__(self, *_args: object, **_kwargs: object) -> Wish:
        return self.decide()


def _waist_pose(site: SlaveHrp2) -> tuple[np.ndarray, float]:
    """The waist's (x, y) and yaw (rad) in the physics."""
    rot = site.sim.site_xmat[site.robot.waist_site_id].reshape(3, 3)
    xy = site.sim.site_xpos[site.robot.waist_site_id][:2].copy()
    return xy, math.atan2(rot[1, 0], rot[0, 0])


@dataclass(frozen=True)
class PatternResult:
    """One run's measures (module docstring)."""

    pattern: Pattern
    generator: Generator
    fell: bool
    zmp_margin_min_m: float
    foot_tilt_max_rad: float
    com_rms_plan_m: float
    com_rms_target_m: float
    feet_drift_m: float
    """At the end, the soles' mean distance (x, y) from where the controller has them, m."""
    infeasible_qps: int
    reach_m: float
    """The waist's largest distance from its start, m."""
    end_offset_m: tuple[float, float]
    """The waist's final (x, y) from its start, in the start's frame, m."""
    turn_rad: float
    """The waist's final yaw from its start, rad."""
    sim_s: float
    wall_s: float

    @property
    def bounds_met(self) -> bool:
        """The bounds: no fall, ZMP ≥ 1 cm inside, feet < 1°, CoM ≤ 2 cm RMS."""
        return (
            not self.fell
            and self.zmp_margin_min_m >= ZMP_MARGIN_MIN_M
            and self.foot_tilt_max_rad < FOOT_TILT_MAX_RAD
            and self.com_rms_plan_m <= COM_RMS_MAX_M
        )

    def achieved(self) -> str:
        """What the pattern achieved, in words."""
        x, y = self.end_offset_m
        turn = math.degrees(self.turn_rad)
        if self.pattern == "forward-back":
            return f"reach {self.reach_m:.2f} m, back to {x:+.2f} m"
        if self.pattern == "sideways":
            return f"left {y:+.2f} m (x {x:+.2f} m)"
        if self.pattern == "turn":
            return f"turn {turn:+.1f}° (moved {math.hypot(x, y):.2f} m)"
        return f"turn {turn:+.1f}°, at ({x:+.2f}, {y:+.2f}) m"


def run_pattern(
    pattern: Pattern,
    generator: Generator,
    max_sim_s: float = MAX_SIM_S,
    walking: WalkingConfig | None = None,
) -> PatternResult:
    """Walk ``pattern`` with ``generator`` (and the walking settings ``walking``; None: the
    product's) in MuJoCo; its measures (module docstring)."""
    rule = ScriptedDecision()
    site = walking_site(generator, walking, rule)
    walker = walking_of(site)
    script = ScriptedWalk(pattern, site)
    clock = {"t": 0.0}
    waist0, yaw0 = _waist_pose(site)
    c0, s0 = math.cos(yaw0), math.sin(yaw0)
    margin, tilt, reach = math.inf, 0.0, 0.0
    plan_errors: list[float] = []
    target_errors: list[float] = []
    ended_s: float | None = None
    began = time.perf_counter()
    k = 0

    def decide() -> Wish:
        return script.wish() if clock["t"] >= WISH_FROM_S else _STOP

    rule.decide = decide
    while clock["t"] < max_sim_s:
        site.step(k * STEP_NS, STEP_NS, [])
        site.ctx.outbox.take()
        k += 1
        clock["t"] = k * STEP_S
        margin = min(margin, site.zmp_margin_m)
        tilt = max(tilt, *(foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")))
        # In the controller's world, where the plan is (the feet slip: feet_drift_m)
        com = site.controller.sensed_to_controller.transform_point(
            site.sim.subtree_com[site.robot.waist_body_id]
        )[:2]
        if walker.walk_ref is not None:
            plan_errors.append(float(np.linalg.norm(com - walker.walk_ref.com_m[:2])))
            target_errors.append(float(np.linalg.norm(com - site.controller.stack.com.target[:2])))
        reach = max(reach, float(np.linalg.norm(_waist_pose(site)[0] - waist0)))
        if site.fell:
            break
        if ended_s is None and script.done and walker.walker.idle:
            ended_s = clock["t"]
        if ended_s is not None and clock["t"] >= ended_s + SETTLE_S:
            break
    waist, yaw = _waist_pose(site)
    dx, dy = waist - waist0
    pg = walker.walker
    mpc = pg.mpc if isinstance(pg, MpcGenerator) else None
    return PatternResult(
        pattern=pattern,
        generator=generator,
        fell=site.fell,
        zmp_margin_min_m=margin,
        foot_tilt_max_rad=tilt,
        com_rms_plan_m=_rms(plan_errors),
        com_rms_target_m=_rms(target_errors),
        feet_drift_m=_feet_drift_m(site),
        infeasible_qps=0 if mpc is None else mpc.infeasible_count,
        reach_m=reach,
        end_offset_m=(c0 * dx + s0 * dy, -s0 * dx + c0 * dy),
        turn_rad=math.remainder(yaw - yaw0, 2.0 * math.pi),
        sim_s=clock["t"],
        wall_s=time.perf_counter() - began,
    )


def _feet_drift_m(site: SlaveHrp2) -> float:
    """The soles' mean horizontal distance between the physics and the controller's model."""
    ids = [site.robot.feet[f].sole_site_id for f in ("right", "left")]
    gaps = [site.sim.site_xpos[i][:2] - site.controller.state.data.site_xpos[i][:2] for i in ids]
    return float(np.mean([np.linalg.norm(g) for g in gaps]))


def _rms(values: list[float]) -> float:
    """The root mean square of ``values`` (nan if none)."""
    return float(np.sqrt(np.mean(np.square(values)))) if values else math.nan
