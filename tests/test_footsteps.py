"""Tests of the footprints, step limits and queue (sides/slave/walking/footsteps.py)."""

from __future__ import annotations

import math

import pytest

from sides.slave.walking.footsteps import (
    Footprint,
    FootstepQueue,
    StepLimits,
    clip_step,
    footprint_after,
)

LIMITS = StepLimits()
PERIOD_S = 0.8


def _standing() -> FootstepQueue:
    right = Footprint(0.0, -0.095, 0.0, "right", 0.0)
    left = Footprint(0.0, 0.095, 0.0, "left", 0.0)
    return FootstepQueue(right, left, PERIOD_S, window_s=3.2, queue_length=4, limits=LIMITS)


def test_clip_step_keeps_the_swing_foot_on_its_side_within_the_limits() -> None:
    assert clip_step(0.5, 0.19, 1.0, "left", LIMITS) == (
        LIMITS.max_forward_m,
        0.19,
        LIMITS.max_turn_rad,
    )
    assert clip_step(-0.5, 0.0, 0.0, "left", LIMITS) == (-0.15, 0.16, 0.0)
    assert clip_step(0.1, 0.19, 0.0, "right", LIMITS) == (0.1, -0.16, 0.0)  # wrong side
    assert clip_step(0.1, -0.5, -1.0, "right", LIMITS) == (0.1, -0.30, -LIMITS.max_turn_rad)


def test_footprint_after_is_expressed_in_the_support_foot_frame() -> None:
    support = Footprint(1.0, 2.0, math.pi / 2, "right", 0.0)
    nxt = footprint_after(support, 0.2, 0.19, 0.1, t_s=0.8)
    assert nxt.side == "left" and nxt.t_s == 0.8
    assert nxt.x_m == pytest.approx(1.0 - 0.19) and nxt.y_m == pytest.approx(2.2)
    assert nxt.relative_to(support) == pytest.approx((0.2, 0.19, 0.1))


def test_the_queue_alternates_feet_one_period_apart_and_freezes_its_window() -> None:
    queue = _standing()
    assert queue.wants_step(0.0)
    while queue.wants_step(0.0):
        queue.propose(0.2, 0.19, 0.0)
    planned = queue.planned(0.0)
    assert len(planned) == 4
    assert [f.side for f in planned] == ["right", "left", "right", "left"]
    assert [f.t_s for f in planned] == pytest.approx([0.8, 1.6, 2.4, 3.2])
    assert len(queue.frozen(0.0)) == 4  # all inside the 3.2 s window
    queue.forget_before(1.0)
    assert len(queue.footprints) == 2 + 3  # the two support feet and three planned
    assert not queue.wants_step(0.5) and queue.wants_step(1.0)


def test_replanning_changes_only_the_footprints_beyond_the_window() -> None:
    queue = FootstepQueue(
        Footprint(0.0, -0.095, 0.0, "right", 0.0),
        Footprint(0.0, 0.095, 0.0, "left", 0.0),
        PERIOD_S,
        window_s=1.0,
        queue_length=4,
        limits=LIMITS,
    )
    for _ in range(4):
        queue.propose(0.2, 0.19, 0.0)
    kept = queue.frozen(0.0)
    queue.replace_unfrozen(0.0, [(0.0, 0.19, 0.0)] * 2)
    assert queue.frozen(0.0) == kept  # the window is untouched
    assert queue.last.relative_to(queue.footprints[-2])[0] == pytest.approx(0.0)


def test_bad_queue_parameters_are_refused() -> None:
    f = Footprint(0.0, 0.0, 0.0, "right", 0.0)
    with pytest.raises(ValueError, match="step_period_s"):
        FootstepQueue(f, f, 0.0, 3.2, 4, LIMITS)
