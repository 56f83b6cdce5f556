"""Push recovery and walking speed of the two pattern generators, in MuJoCo (slow).

The harness is ``tests/benchmarks/bench_push.py`` (its module docstring: a 0.1 s horizontal
push on the ``WAIST`` body at mid single support of the third step of a 0.1 m-stride walk,
survived when the robot has not fallen 3 s after it; walks within the issue's balance
bounds; both generators walk the same 0.1 m strides, the wish being each step).

The issue's first comparative claim holds forward and is asserted: walking, the online
generator survives a larger forward push than the planner mode (measured with the model's
elliptic friction: mpc 356 N, fell at 366 N; preview 338 N, fell at 347 N), and sideways
since the MPC adapts its footsteps (sides/slave/walking/capture.py: mpc 319 N, fell at 328 N;
preview 291 N, fell at 300 N; scanned, mpc survives 290, 300, 305 and 310 N, the preview none
of 300–330 N; with the footprints fixed: mpc 253 N, fell at 262 N). The second claim, twice
the planner mode's speed
within the bounds (``bench_push.py --skip-push``: mpc 0.259 m/s, 0.2 m strides every 0.8 s;
preview 0.194 m/s, 0.15 m every 0.8 s (its 0.2 m strides keep the ZMP only 0.8 cm inside):
1.34×; with 0.5 s steps the MPC stays within the bounds for 0.1 m strides only (0.198 m/s):
0.15 m leave it (ZMP 0.04 cm, feet 2.1°; 1.1 cm and 0.7° before the friction was made
stiff) — the servos, kv / kp = 50 ms behind their references, make the swing foot lag its
plan, and the ZMP reaches the toe mid-swing and the rear heel in the double support), so
those are not asserted; what both do now is, so that a regression of either shows.

Why the faster walks leave the bounds (measured, 0.2 m strides every 0.5 s, MPC): in single
support the measured ZMP swings from the support sole's toe (+10 cm from its centre, the
swing leg accelerating forward) to its heel (−10 cm, decelerating), against ±5 cm at 0.8 s:
the swing leg's pitch momentum, which the cart-table leaves out (min-jerk swing: peak
acceleration 5.77 × 0.4 m / (0.4 s)² = 14 m/s²). The landing foot then bears no load during
the whole 0.1 s double support (it touches down late, behind its servos), so the ZMP stays
at the rear heel. The three-mass ZMP in the MPC (``mpc_multibody_zmp``) cuts the sagittal
swing to about ±2 cm but moves the lateral ZMP to the sole's inner edge, and falls; its
sagittal part alone with a 0.1 double-support share walks 0.15 m every 0.5 s within the
bounds (1.8 cm) but not at neighbouring settings (0.5× or 1.5× the offsets: 0.8 and 0.7 cm),
and not 0.2 m (−0.3 cm). Velocity feed-forward in the servo references (ctrl = q + (kv/kp) q̇,
a PD on the reference's velocity) made every walk worse (preview, 0.15 m every 0.8 s: 3.6 →
0.0 cm, with the legs alone 0.2 cm): the stabilizer is tuned on the lagging servos. On the
swing leg alone, from the foot's planned twist (ctrl += (kv/kp) J_leg⁻¹ ν_foot, zero at
lift-off and touchdown) it does what it should: the swing foot, 9 cm behind its plan at
0.5 s steps (50 ms × its 1.9 m/s peak), stays within 1 cm and lands on time, the CoM trails
the plan by 1.3 cm instead of 3.5 and the feet tilt 0.99° instead of 2.76° — yet the margin
stays at −0.1 cm (with the joint inertia's acceleration term too: −0.45 cm), and the planner
mode's 0.15 m @ 0.8 s loses margin (3.6 → 1.5 cm). The rest is the double support: the
landing sole, 1–1.5 mm above its plan and tilted 0.5°, carries 50–90 N of 570 N, so the
weight moves over only at lift-off and the ZMP sits on the new support's heel.

Why no setting found reaches the bound (0.2 m strides every 0.5 s, MPC): the ZMP's offset from
the cart-table's, measured (the ankle sensors' ZMP less c − (z_c/g) c̈ of the measured CoM and
the hands' wrenches), spans −8.4 … +11.1 cm along the feet through single support, about the
whole 19.7 cm the 1 cm bound leaves of the sole. Cancelling it takes a CoM that sways with it
at the single support's 2.5 Hz, and the stance legs' servos (50 ms) lose 62 % of such a
correction (|1 − 1/(1 + 2πf τ_s j)|). Fed that measured offset back, as the MPC's known ZMP
offsets on the same walk (iterated twice, the swing feed-forward on), the margin goes from
−0.44 to −0.32 cm; with the hands' part in it too, to −1.5 cm. Every change that makes the legs
follow their references sooner lowers the margins, at 0.8 s as well (MPC, 0.2 m @ 0.8 s, 2.26
cm in the product): leg servos 4× stiffer (kp 80000, kv 2000): −0.77 cm (the preview's 0.15 m:
3.58 → 0.89 cm), with the foot damping control at three gains no better; the CoM task's
reference led by 25 ms (c + 0.025 ċ): 0.58 cm; the stance legs' servo feed-forward blended with
the swing feed-forward by the planned load share: the robot fell — the legs' 50 ms lag is the
compliance the position-controlled robot's contacts rely on. A random search of 40 settings of
the foot damping and force difference gains, the swing feed-forward and the double support
share (0.1–0.25) gave at best 0.03 cm at 0.5 s: in every one the ZMP reaches a sole's edge.
Longer strides instead of shorter steps do not help: 0.25 m strides fall at 0.6–0.8 s. Nor can
the upper body take the swing legs' pitch momentum (Kajita's resolved momentum control: the CoM
level given a fourth row, the centroidal angular momentum about the lateral axis held at zero,
the legs, waist and chest free): at 0.2 m @ 0.8 s the chest pitched −1.5 … +12° each step and
then stayed on its −5° limit, and the robot fell.
"""

from __future__ import annotations

import pytest

from tests.benchmarks.bench_push import Generator, run_push, run_walk

#: A forward push both generators survive walking (measured: preview 338 N, mpc 356 N, for
#: 0.1 s), and one neither does (preview fell at 347 N, mpc at 366 N).
SURVIVED_FORWARD_PUSH_N = 200.0
FATAL_FORWARD_PUSH_N = 450.0
#: A forward push the online generator survives walking and the planner mode does not (measured
#: limits: mpc 356 N, preview 338 N, fell at 347 N).
MPC_ONLY_FORWARD_PUSH_N = 350.0
#: A sideways push (to the left) the online generator survives walking and the planner mode
#: does not (measured limits: mpc 319 N, fell at 328 N; preview 291 N, fell at 300 N; mpc
#: survives 300, 305 and 310 N, the preview none of them).
MPC_ONLY_SIDEWAYS_PUSH_N = 305.0
#: A sideways push both survive standing (measured: 506 N both).
SURVIVED_SIDEWAYS_STANDING_PUSH_N = 300.0
#: The walk both do within the bounds: 0.8 s steps (the paper's), the measured waist speed at
#: least this (0.1 m strides: 0.125 m/s nominal).
PAPER_STEP_PERIOD_S = 0.8
STRIDE_M = 0.1
MIN_SPEED_M_S = 0.1
#: The online generator's fastest walk within the bounds: 0.2 m strides every 0.8 s (measured:
#: 0.259 m/s, ZMP margin 2.45 cm, feet 0.74°), which the planner mode walks with the ZMP 0.81 cm
#: inside only; and its walk at 0.5 s steps: 0.1 m strides (0.198 m/s, 2.95 cm, 0.55°).
MPC_LONG_STRIDE_M = 0.2
MPC_LONG_MIN_SPEED_M_S = 0.24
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
def test_the_online_generator_survives_a_larger_forward_push_than_the_planner_mode() -> None:
    """The issue's claim, forward: a 350 N, 0.1 s (35 N·s) push at mid single support of
    the same walk, with the same stabilizer — the MPC walks on, the preview falls."""
    assert run_push("mpc", "x", MPC_ONLY_FORWARD_PUSH_N, "walking").survived
    assert not run_push("preview", "x", MPC_ONLY_FORWARD_PUSH_N, "walking").survived


@pytest.mark.slow
def test_the_online_generator_survives_a_larger_sideways_push_than_the_planner_mode() -> None:
    """The issue's claim, sideways: a 305 N, 0.1 s push to the left at mid single support
    of the right swing (the left foot supports) — the MPC steps its feet toward the push
    (the capture step) and walks on, the preview, on its fixed footprints, falls."""
    assert run_push("mpc", "y", MPC_ONLY_SIDEWAYS_PUSH_N, "walking").survived
    assert not run_push("preview", "y", MPC_ONLY_SIDEWAYS_PUSH_N, "walking").survived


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
def test_the_online_generator_walks_strides_the_planner_mode_cannot_within_the_bounds() -> None:
    """0.2 m strides every 0.8 s for 8 steps: the MPC within the bounds at ≥ 0.24 m/s, the
    planner mode (open loop) not (its ZMP under 1 cm from the soles' edges)."""
    mpc = run_walk("mpc", PAPER_STEP_PERIOD_S, MPC_LONG_STRIDE_M)
    assert mpc.counts, mpc
    assert mpc.waist_speed_m_s >= MPC_LONG_MIN_SPEED_M_S
    assert not run_walk("preview", PAPER_STEP_PERIOD_S, MPC_LONG_STRIDE_M).counts


@pytest.mark.slow
def test_the_online_generator_walks_half_second_steps_within_the_bounds() -> None:
    """0.1 m strides every 0.5 s for 8 steps with the MPC (the swing height and the MPC's
    samples scaled to the period): no fall, ZMP ≥ 1 cm inside, feet < 1°, ≥ 0.18 m/s."""
    outcome = run_walk("mpc", MPC_FAST_PERIOD_S, STRIDE_M)
    assert outcome.counts, outcome
    assert outcome.waist_speed_m_s >= MPC_FAST_MIN_SPEED_M_S
