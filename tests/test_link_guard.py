"""Tests of the master's guard of received hand poses (sides/master/link_guard.py;
DESIGN.md §2): jump rejection, rate limit, re-acceptance after a relocation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sides.bus import messages
from sides.geometry import Pose, quat_angle_between, quat_from_yaw, so3_exp
from sides.master.link_guard import (
    COUNTER_NAMES,
    REJECTION_NAMES,
    HandPoseGuard,
    HandPoseGuardConfig,
    make_guards,
    rejected_counts,
)

CONFIG = HandPoseGuardConfig()
PERIOD = CONFIG.link_period_s
TICK = 1e-3  # the master's control tick
Q0 = np.array([1.0, 0.0, 0.0, 0.0])
HOME = np.array([0.4, -0.2, 1.0])


def started(config: HandPoseGuardConfig = CONFIG) -> HandPoseGuard:
    guard = HandPoseGuard(config)
    assert guard.reference(0.0) is None
    assert guard.offer(0.0, HOME, Q0)
    assert guard.reference(0.0).isclose(Pose(HOME, Q0))
    return guard


def run_ticks(guard: HandPoseGuard, t0: float, t1: float) -> list[tuple[float, Pose]]:
    """Call ``reference`` every control tick in (t0, t1]."""
    out = []
    n = round((t1 - t0) / TICK)
    for k in range(1, n + 1):
        t = t0 + k * TICK
        out.append((t, guard.reference(t)))
    return out


def test_first_sample_is_accepted_as_is():
    guard = started()
    assert guard.counters == {**dict.fromkeys(COUNTER_NAMES, 0), "accepted": 1}
    assert guard.output.isclose(Pose(HOME, Q0))


def test_a_10_m_jump_is_rejected_counted_and_the_pose_held():
    guard = started()
    assert not guard.offer(PERIOD, HOME + np.array([10.0, 0.0, 0.0]), Q0)
    assert guard.rejected == {"invalid": 0, "stale": 0, "jump": 1}
    assert guard.target.isclose(Pose(HOME, Q0))
    for _, ref in run_ticks(guard, 0.0, 2 * PERIOD):
        assert ref.isclose(Pose(HOME, Q0))
    # the old location is back: accepted, and the glitch did not start a relocation
    assert guard.offer(2 * PERIOD, HOME + np.array([0.01, 0.0, 0.0]), Q0)
    assert guard.candidate_count == 0
    assert guard.counters["accepted"] == 2


def test_jump_threshold_per_link_period_and_its_growth_over_gaps():
    guard = started()
    assert not guard.offer(PERIOD, HOME + np.array([0.6, 0.0, 0.0]), Q0)  # > 0.5 m in one period
    assert guard.offer(2 * PERIOD, HOME + np.array([0.45, 0.0, 0.0]), Q0)  # within 0.5 m
    # three periods without a sample (lost): 3 × 0.5 m allowed
    assert guard.offer(5 * PERIOD, HOME + np.array([0.45 + 1.4, 0.0, 0.0]), Q0)
    # a long outage widens the window only up to max_gap_periods
    limit = CONFIG.max_jump_m * CONFIG.max_gap_periods
    assert not guard.offer(105 * PERIOD, HOME + np.array([0.45 + 1.4 + limit + 0.1, 0.0, 0.0]), Q0)


def test_an_orientation_jump_is_rejected_but_minus_q_is_the_same_rotation():
    guard = started()
    assert not guard.offer(PERIOD, HOME, so3_exp([0.0, 0.0, 3.0]))  # 3 rad in 20 ms
    assert guard.rejected["jump"] == 1
    assert guard.offer(2 * PERIOD, HOME, -Q0)  # the same orientation
    assert guard.offer(3 * PERIOD, HOME, so3_exp([0.0, 0.5, 0.0]))


@pytest.mark.parametrize(
    "position, quat",
    [
        ([math.nan, 0.0, 1.0], Q0),
        ([0.4, math.inf, 1.0], Q0),
        (HOME, [math.nan, 0.0, 0.0, 0.0]),
        (HOME, [1.0, 0.1, 0.0, 0.0]),  # norm 1.005
        (HOME, [0.0, 0.0, 0.0, 0.0]),
        (HOME, [2.0, 0.0, 0.0, 0.0]),
        ([0.0, 1.0], Q0),  # wrong shapes
        (HOME, [1.0, 0.0, 0.0]),
        ("nonsense", Q0),
    ],
)
def test_invalid_inputs_are_rejected(position, quat):
    guard = started()
    assert not guard.offer(PERIOD, position, quat)
    assert guard.rejected == {"invalid": 1, "stale": 0, "jump": 0}
    assert guard.target.isclose(Pose(HOME, Q0))
    assert guard.candidate_count == 0
    # and a later valid sample still goes through (the invalid one did not consume its time)
    assert guard.offer(PERIOD, HOME, Q0)


def test_invalid_time_and_stale_samples():
    guard = started()
    assert not guard.offer(math.nan, HOME, Q0)
    assert guard.offer(2 * PERIOD, HOME, Q0)
    assert not guard.offer(PERIOD, HOME, Q0)  # older than one already seen
    assert not guard.offer(2 * PERIOD, HOME, Q0)  # a duplicate
    assert guard.rejected == {"invalid": 1, "stale": 2, "jump": 0}


def test_nan_that_reaches_it_from_a_message():
    guard = started()
    msg = messages.Pose.model_construct(position=(math.nan, 0.0, 0.0), orientation=(1, 0, 0, 0))
    assert not guard.offer_message(PERIOD, msg)
    good = messages.Pose(position=(0.41, -0.2, 1.0))
    assert guard.offer_message(2 * PERIOD, good)


def test_the_reference_never_moves_faster_than_the_limits():
    guard = started()
    rng = np.random.default_rng(7)
    position, quat = HOME.copy(), Q0.copy()
    prev = guard.reference(0.0)
    max_step_m = CONFIG.max_speed_m_per_s * TICK
    max_step_rad = CONFIG.max_angular_speed_rad_per_s * TICK
    moved_m = moved_rad = 0.0
    for k in range(1, 50):
        # accepted samples that step 0.4 m and 0.8 rad each period: far faster than the limits
        direction = rng.normal(size=3)
        position = position + 0.4 * direction / np.linalg.norm(direction)
        quat = so3_exp(0.8 * np.array([0.0, 0.6, 0.8])) if k % 2 else Q0
        assert guard.offer(k * PERIOD, position, quat)
        for _, ref in run_ticks(guard, (k - 1) * PERIOD, k * PERIOD):
            step_m = float(np.linalg.norm(ref.position - prev.position))
            step_rad = quat_angle_between(ref.quat, prev.quat)
            assert step_m <= max_step_m * (1 + 1e-9)
            assert step_rad <= max_step_rad * (1 + 1e-9)
            moved_m, moved_rad = max(moved_m, step_m), max(moved_rad, step_rad)
            prev = ref
    # it did move, at the limit
    assert moved_m == pytest.approx(max_step_m)
    assert moved_rad == pytest.approx(max_step_rad)
    assert guard.rejected["jump"] == 0


def test_small_steps_pass_through_unchanged():
    guard = started()
    target = HOME + np.array([0.005, 0.0, 0.0])  # 5 mm in 20 ms = 0.25 m/s < 1 m/s
    assert guard.offer(PERIOD, target, quat_from_yaw(0.01))
    ref = run_ticks(guard, 0.0, PERIOD)[-1][1]
    assert ref.isclose(Pose(target, quat_from_yaw(0.01)), 1e-12, 1e-12)


def test_a_sustained_relocation_is_followed_at_the_limited_rate():
    guard = started()
    far = HOME + np.array([10.0, 0.0, 0.0])
    n = CONFIG.reaccept_after_samples
    rng = np.random.default_rng(3)
    t = 0.0
    for i in range(1, n):
        t = i * PERIOD
        noisy = far + rng.normal(scale=0.005, size=3)  # consistent: a few mm apart
        assert not guard.offer(t, noisy, Q0)
        assert guard.candidate_count == i
        assert guard.reference(t).isclose(Pose(HOME, Q0))
    assert guard.rejected["jump"] == n - 1
    t = n * PERIOD
    assert guard.offer(t, far, Q0)  # the n-th consistent sample: relocated
    assert guard.counters["relocated"] == 1
    assert guard.target.isclose(Pose(far, Q0))
    # the reference travels there at max_speed_m_per_s
    t_start = t
    start = guard.reference(t_start).position
    for k in range(1, 6):
        t = t_start + k * 0.5
        ref = guard.reference(t)
        travelled = float(np.linalg.norm(ref.position - start))
        assert travelled == pytest.approx(CONFIG.max_speed_m_per_s * (t - t_start))
        # new samples at the new location are accepted as usual
        assert guard.offer(t, far, Q0)
    t_arrive = t_start + 10.0 / CONFIG.max_speed_m_per_s
    assert guard.reference(t_arrive + 0.1).isclose(Pose(far, Q0), 1e-9, 1e-9)


def test_an_inconsistent_run_does_not_relocate():
    guard = started()
    n = CONFIG.reaccept_after_samples
    for i in range(1, 3 * n):
        # glitches that land somewhere else every time
        wild = HOME + np.array([10.0 * (1 + i % 2), 0.0, 5.0 * i])
        assert not guard.offer(i * PERIOD, wild, Q0)
        assert guard.candidate_count == 1
    assert guard.counters["relocated"] == 0
    assert guard.target.isclose(Pose(HOME, Q0))


def test_an_initial_pose_guards_the_first_sample():
    guard = HandPoseGuard(CONFIG, initial=Pose(HOME, Q0))
    assert guard.reference(0.0).isclose(Pose(HOME, Q0))
    assert not guard.offer(0.0, HOME + np.array([10.0, 0.0, 0.0]), Q0)
    assert guard.offer(PERIOD, HOME, Q0)


def test_config_knobs():
    guard = started(HandPoseGuardConfig(max_jump_m=0.05, reaccept_after_samples=2))
    far = HOME + np.array([0.2, 0.0, 0.0])
    assert not guard.offer(PERIOD, far, Q0)
    assert guard.offer(2 * PERIOD, far, Q0)  # the second consistent sample relocates
    with pytest.raises(ValueError):
        HandPoseGuardConfig(reaccept_after_samples=0)
    with pytest.raises(ValueError):
        HandPoseGuardConfig(max_speed_m_per_s=math.nan)


def test_guards_per_arm_and_rejected_counts():
    guards = make_guards(CONFIG, {"right": Pose(HOME, Q0)})
    assert set(guards) == {"right", "left"}
    assert guards["left"].target is None
    guards["right"].offer(PERIOD, HOME + np.array([10.0, 0.0, 0.0]), Q0)
    guards["left"].offer(PERIOD, [math.nan, 0.0, 0.0], Q0)
    counts = rejected_counts(guards)
    assert counts["hand_pose.right.jump"] == 1
    assert counts["hand_pose.left.invalid"] == 1
    assert set(counts) == {
        f"hand_pose.{arm}.{name}"
        for arm in ("right", "left")
        for name in (*REJECTION_NAMES, "relocated")
    }
    # the counters fit the Timing message's ``rejected``
    messages.Timing(t_ns=0, seq=0, site="master", rejected=counts)
