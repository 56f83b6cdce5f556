"""Push recovery and walking within the balance bounds, both pattern generators, in MuJoCo
(slow).

The harness is ``tests/support/push.py`` (its module docstring): the robot walks
0.1 m strides holding hands with the follower collaborator; a push is a 0.1 s horizontal
force on the ``WAIST`` body at mid single support of the third step, survived when the
robot has not fallen 3 s after it; a walk is within the bounds when the robot does not fall,
the ZMP measured at the ankles stays at least 1 cm inside the support polygon and the feet
under 1°.

Each force sits on the side of the limits ``tests/benchmarks/bench_push.py`` measures that
its test asserts (the sideways 290 N between the MPC's limit with the capture step and its
limit on fixed footprints); the limits and the walks' speeds are in
docs/walking-experiments.md#push-limits-holding-the-hands.
"""

from __future__ import annotations

import pytest

from tests.support.push import VARIANTS, run_push, run_walk
from tests.support.robot_site import Generator

#: A forward push both generators survive walking, and one neither does.
SURVIVED_FORWARD_PUSH_N = 200.0
FATAL_FORWARD_PUSH_N = 450.0
#: A sideways push (to the left) the MPC survives walking with its capture step and not on
#: fixed footprints.
CAPTURED_SIDEWAYS_PUSH_N = 290.0
#: A sideways push both survive standing.
SURVIVED_SIDEWAYS_STANDING_PUSH_N = 300.0
#: The walk both do within the bounds: 0.8 s steps (the paper's), the measured waist speed at
#: least this (0.1 m strides: 0.125 m/s nominal).
PAPER_STEP_PERIOD_S = 0.8
STRIDE_M = 0.1
MIN_SPEED_M_S = 0.1
#: The MPC's walk at 0.5 s steps: 0.1 m strides (its measured speed and margins: the docs
#: section of the module docstring).
MPC_FAST_PERIOD_S = 0.5
MPC_FAST_MIN_SPEED_M_S = 0.18


@pytest.mark.slow
@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_both_generators_survive_the_same_forward_push_while_walking(
    generator: Generator,
) -> None:
    """A 200 N, 0.1 s (20 N·s) forward push at mid single support: no fall 3 s later."""
    outcome = run_push(generator, "x", SURVIVED_FORWARD_PUSH_N, "walking")
    assert outcome.survived, f"{generator} fell after a {SURVIVED_FORWARD_PUSH_N} N push"


@pytest.mark.slow
def test_the_capture_step_survives_a_sideways_push_that_fixed_footprints_do_not() -> None:
    """A 290 N, 0.1 s push to the left at mid single support of the right swing: the MPC
    moves its next footprints by the measured divergent-component error and walks on; with
    the footprints fixed (``fixed-footprints``) it falls."""
    assert run_push("mpc", "y", CAPTURED_SIDEWAYS_PUSH_N, "walking").survived
    fixed = VARIANTS["fixed-footprints"]
    assert not run_push("mpc", "y", CAPTURED_SIDEWAYS_PUSH_N, "walking", fixed).survived


@pytest.mark.slow
@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_a_push_beyond_both_limits_fells_the_robot(generator: Generator) -> None:
    """The harness can tell: a 450 N, 0.1 s forward push while walking is fatal to both."""
    assert not run_push(generator, "x", FATAL_FORWARD_PUSH_N, "walking").survived


@pytest.mark.slow
@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_both_generators_survive_a_sideways_push_while_standing(generator: Generator) -> None:
    """Walking on, no wish: a 300 N, 0.1 s push to the left at 2 s, no fall 3 s later."""
    assert run_push(generator, "y", SURVIVED_SIDEWAYS_STANDING_PUSH_N, "standing").survived


@pytest.mark.slow
@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_both_generators_walk_within_the_bounds_at_the_papers_period(
    generator: Generator,
) -> None:
    """0.1 m strides every 0.8 s for 8 steps: no fall, ZMP ≥ 1 cm inside, feet < 1°."""
    outcome = run_walk(generator, PAPER_STEP_PERIOD_S, STRIDE_M)
    assert outcome.counts, outcome
    assert outcome.waist_speed_m_s >= MIN_SPEED_M_S


@pytest.mark.slow
def test_the_online_generator_walks_half_second_steps_within_the_bounds() -> None:
    """0.1 m strides every 0.5 s for 8 steps with the MPC (the swing height and the MPC's
    samples scaled to the period): no fall, ZMP ≥ 1 cm inside, feet < 1°, ≥ 0.18 m/s."""
    outcome = run_walk("mpc", MPC_FAST_PERIOD_S, STRIDE_M)
    assert outcome.counts, outcome
    assert outcome.waist_speed_m_s >= MPC_FAST_MIN_SPEED_M_S
