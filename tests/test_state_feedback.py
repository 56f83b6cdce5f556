"""Tests of the measured state's feedback (sides/slave/walking/state_feedback.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.slave.walking.state_feedback import StateFeedback

DT = 0.005


def test_state_feedback_learns_a_bias_and_resets_by_the_excess_only():
    feedback = StateFeedback(0.02, 1.0, DT)
    model = np.zeros(2)
    steps = round(8.0 / DT)
    for k in range(steps):  # a lag growing to 3 cm over 3 s, then steady: learnt, no reset
        lag = 0.03 * min(k * DT / 3.0, 1.0)
        assert feedback.reset_value([-lag, 0.0], model) is None
    assert feedback.bias == pytest.approx([-0.03, 0.0], abs=1e-3)
    reset = feedback.reset_value([0.03, 0.0], model, hold_bias=True)  # 6 cm off the bias
    assert reset == pytest.approx([0.04, 0.0], abs=1e-3)  # by what exceeds the 2 cm
    assert feedback.bias == pytest.approx([-0.03, 0.0], abs=1e-3)
    assert StateFeedback(0.02, 0.0, DT).reset_value(None, model) is None


def test_state_feedback_gains_act_in_the_heading_frame():
    forward_only = StateFeedback(0.0, 0.0, DT, gains=(1.0, 0.0))
    heading = math.pi / 2  # walking along world +y: lateral is world x
    reset = forward_only.reset_value([0.05, 0.04], np.zeros(2), heading_rad=heading)
    assert reset == pytest.approx([0.0, 0.04])
    with pytest.raises(ValueError, match="gains"):
        StateFeedback(0.0, 0.0, DT, gains=(1.0, 2.0))
    with pytest.raises(ValueError, match="dead_zone"):
        StateFeedback(-1.0, 0.0, DT)
