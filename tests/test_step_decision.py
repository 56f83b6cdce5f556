"""Tests of the step decision (sides/slave/walking/step_decision.py, paper Sec. III-D)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from sides.slave.walking.step_decision import (
    StepDecisionConfig,
    decide_step,
    hands_in_waist_frame,
    pace_step,
    wants_to_walk,
    worth_taking,
)
from sides.slave.walking.window import SlidingWindow

CONFIG = StepDecisionConfig(hands_reference_m=(0.30, 0.0))
RIGHT = np.array([0.30, -0.2, 0.9])
LEFT = np.array([0.30, 0.2, 0.9])


def test_hands_at_their_reference_ask_for_no_step() -> None:
    step = decide_step(RIGHT, LEFT, (0.0, 0.0), 0.0, CONFIG)
    assert step == (0.0, 0.0, 0.0) and not wants_to_walk(step)


def test_hands_pulled_forward_ask_for_a_forward_step_of_the_excess() -> None:
    pull = np.array([0.25, 0.0, 0.0])
    step = decide_step(RIGHT + pull, LEFT + pull, (0.0, 0.0), 0.0, CONFIG)
    assert step[0] == pytest.approx(CONFIG.gain * (0.25 - CONFIG.dead_band_m))
    assert step[1] == pytest.approx(0.0) and step[2] == pytest.approx(0.0)
    small = np.array([0.04, 0.0, 0.0])  # inside the dead band
    assert decide_step(RIGHT + small, LEFT + small, (0.0, 0.0), 0.0, CONFIG) == (0.0, 0.0, 0.0)


def test_the_error_is_taken_in_the_waist_frame() -> None:
    """A waist turned 90° left (facing +y): its left is world −x. Hands held in front of it
    and 0.3 m to its left ask for a step to the left and no turn."""
    yaw = math.pi / 2
    right, left = np.array([0.2 - 0.3, 0.3, 0.9]), np.array([-0.2 - 0.3, 0.3, 0.9])
    mid, heading = hands_in_waist_frame(right, left, (0.0, 0.0), yaw)
    assert mid == pytest.approx([0.3, 0.3]) and heading == pytest.approx(0.0, abs=1e-12)
    forward, lateral, turn = decide_step(right, left, (0.0, 0.0), yaw, CONFIG)
    assert forward == pytest.approx(0.0, abs=1e-12) and turn == pytest.approx(0.0, abs=1e-12)
    assert lateral == pytest.approx(CONFIG.gain * (0.3 - CONFIG.dead_band_m))


def test_turned_hands_ask_for_a_turn_beyond_the_dead_band() -> None:
    angle = 0.5
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    step = decide_step(rot @ RIGHT, rot @ LEFT, (0.0, 0.0), 0.0, CONFIG)
    assert step[2] == pytest.approx(CONFIG.gain * (angle - CONFIG.turn_dead_band_rad))


def test_moving_hands_ask_for_steps_that_keep_pace_never_past_them() -> None:
    """The feed-forward: hands 0.2 m ahead and moving at 0.1 m/s forward ask for the
    position step plus v · P (none under the velocity dead band); the step is capped at the error
    itself (the planned body never passes the hands), plus the blocked lead while the hands
    are held back at their reach; keep_pace off disables it."""
    ahead = np.array([0.2, 0.0, 0.0])
    r, lf, period_s = RIGHT + ahead, LEFT + ahead, 0.8
    position_step = CONFIG.gain * (0.2 - CONFIG.dead_band_m)
    pace = pace_step((0.1, 0.0), 0.0, period_s, CONFIG)
    assert pace == pytest.approx([0.1 * period_s, 0.0])
    step = decide_step(r, lf, (0.0, 0.0), 0.0, CONFIG, pace)
    assert step[0] == pytest.approx(position_step + pace[0])
    fast = decide_step(r, lf, (0.0, 0.0), 0.0, CONFIG, pace_step((1.0, 0.0), 0.0, 0.8, CONFIG))
    assert fast[0] == pytest.approx(0.2)  # capped at the error
    fast_pace = pace_step((1.0, 0.0), 0.0, 0.8, CONFIG)
    blocked = decide_step(r, lf, (0.0, 0.0), 0.0, CONFIG, fast_pace, CONFIG.blocked_lead_m)
    assert blocked[0] == pytest.approx(0.2 + CONFIG.blocked_lead_m)  # hands held back: a lead
    assert pace_step((0.01, 0.0), 0.0, period_s, CONFIG) == pytest.approx([0.0, 0.0])
    off = CONFIG.model_copy(update={"keep_pace": False})
    assert pace_step((0.1, 0.0), 0.0, period_s, off) == pytest.approx([0.0, 0.0])
    # a waist turned 90° left: a world +y velocity is forward
    assert pace_step((0.0, 0.1), math.pi / 2, period_s, CONFIG)[0] == pytest.approx(pace[0])
    # hands at their reference pulled backward: nothing to catch up yet
    back = pace_step((-0.1, 0.0), 0.0, period_s, CONFIG)
    assert decide_step(RIGHT, LEFT, (0.0, 0.0), 0.0, CONFIG, back) == (0.0, 0.0, 0.0)


def test_a_walk_started_or_stalled_needs_a_step_worth_starting() -> None:
    """worth_taking: a walk under way takes any step, back or sideways too; from standing or on
    a stalled walk (no way) only a step of at least min_start_step_m (or a turn)."""
    way = np.array([0.09, 0.0])  # walking forward
    small = CONFIG.min_start_step_m / 2.0
    big = 2.0 * CONFIG.min_start_step_m
    assert worth_taking((small, 0.0, 0.0), way, False, CONFIG)  # along the walk
    assert worth_taking((-small, 0.0, 0.0), way, False, CONFIG)  # a turning step
    assert worth_taking((0.0, -small, 0.0), way, False, CONFIG)  # sideways
    assert not worth_taking((0.0, small, 0.0), np.zeros(2), False, CONFIG)  # stalled
    assert worth_taking((0.0, big, 0.0), np.zeros(2), False, CONFIG)
    assert not worth_taking((small, 0.0, 0.0), way, True, CONFIG)  # idle: a start
    assert worth_taking((0.0, 0.0, 0.2), np.zeros(2), True, CONFIG)  # a turn starts one


def test_the_sliding_window_mean_is_the_deques_bit_for_bit():
    """The step decision's averages (sides.slave.walking.window): the mean of the last N
    samples equals np.mean of a deque of them, bit for bit, while filling and once full."""
    rng = np.random.default_rng(7)
    for shape in ((2, 3), (3,)):
        history: deque[np.ndarray] = deque(maxlen=40)
        window = SlidingWindow(40, shape)
        for _ in range(120):
            sample = rng.normal(size=shape) * 10.0 ** rng.uniform(-3.0, 3.0)
            history.append(sample)
            window.append(sample)
            assert len(window) == len(history)
            assert np.array_equal(window.mean(), np.mean(history, axis=0))
    with pytest.raises(ValueError):
        SlidingWindow(3, (2,)).mean()
