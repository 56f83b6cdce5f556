"""Tests of the planner mode's pattern generator (sides/slave/walking/planner.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sides.slave.walking.planner import PlannerPatternGenerator, WalkingConfig
from tests.support.planner import COM0, CONFIG, DT_S, G, planner_generator


def _run(pg: PlannerPatternGenerator, duration_s: float, wish, until_s: float):
    out = []
    for k in range(round(duration_s / DT_S)):
        t = k * DT_S
        pg.request(*(wish if t < until_s else (0.0, 0.0, 0.0)))
        out.append(pg.step())
    return out


def test_standing_without_a_request_nothing_moves() -> None:
    refs = _run(planner_generator(), 3.0, (0.0, 0.0, 0.0), 0.0)
    com = np.array([r.com_m for r in refs])
    assert np.abs(com - COM0).max() < 1e-9
    assert not any(r.walking for r in refs)
    assert all(r.feet["right"].in_contact and r.feet["left"].in_contact for r in refs)


def test_a_walk_forward_steps_alternately_and_ends_at_rest_on_the_last_footprints() -> None:
    stride = 0.2
    refs = _run(planner_generator(), 12.0, (stride, 0.0, 0.0), 4.5)
    right = np.array([r.feet["right"].position for r in refs])
    left = np.array([r.feet["left"].position for r in refs])
    com = np.array([r.com_m for r in refs])
    # the feet move smoothly: at most the minimum-jerk peak speed (1.875 Δ/S) per period
    single_s = CONFIG.step_period_s * (1 - CONFIG.double_support_ratio)
    peak = 1.875 * 2 * stride / single_s * DT_S
    assert np.abs(np.diff(right, axis=0)).max() <= peak * 1.01
    assert np.abs(np.diff(left, axis=0)).max() <= peak * 1.01
    # never both feet in the air; the swing foot rises to the step height
    assert all(r.feet["right"].in_contact or r.feet["left"].in_contact for r in refs)
    assert max(right[:, 2].max(), left[:, 2].max()) == pytest.approx(CONFIG.step_height_m)
    # at rest at the end: side by side, the CoM over them (plus its offset at the start)
    assert right[-1][:2] == pytest.approx([left[-1][0], -0.095], abs=1e-9)
    assert left[-1][1] == pytest.approx(0.095)
    assert right[-1][0] > 1.0  # walked
    centre = (right[-1][:2] + left[-1][:2]) / 2 + np.array(COM0[:2])
    assert com[-1][:2] == pytest.approx(centre, abs=1e-3)
    assert not refs[-1].walking
    # the CoM's model ZMP (cart-table) follows the reference within 2 cm
    acc = np.gradient(np.gradient(com[:, :2], DT_S, axis=0), DT_S, axis=0)
    zmp_model = com[:, :2] - COM0[2] / G * acc
    zmp_ref = np.array([r.zmp_m for r in refs])
    assert np.abs(zmp_model[5:-5] - zmp_ref[5:-5]).max() < 0.02


def test_the_first_step_comes_a_whole_preview_after_the_request() -> None:
    refs = _run(planner_generator(), 4.0, (0.2, 0.0, 0.0), 4.0)
    lifted = [
        i
        for i, r in enumerate(refs)
        if not (r.feet["right"].in_contact and r.feet["left"].in_contact)
    ]
    assert lifted and lifted[0] * DT_S >= CONFIG.preview_s


MPC = WalkingConfig(generator="mpc")


def test_the_online_generator_replans_its_footprints_and_stops_within_two_periods() -> None:
    """With the MPC, the footprints beyond ``mpc_window_s`` are replanned every period from
    the wish (each step by it, from the frozen feet): a wish of 0.3 m (clipped to the limit) for
    3 s walks alternately forward; when it stops, no footprint is decided (frozen) later than
    two step periods after, and the walk ends with the feet side by side."""
    pg = planner_generator(MPC)
    refs = _run(pg, 8.0, (0.3, 0.0, 0.0), 3.0)
    assert pg.idle and not refs[-1].walking
    decided = pg.decisions
    sides = [f.side for _, f in decided]
    assert all(a != b for a, b in itertools.pairwise(sides))  # alternate feet
    assert len(decided) >= 3
    assert max(t for t, _ in decided) <= 3.0 + 2 * MPC.step_period_s
    xs = [f.x_m for _, f in decided]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(xs))  # forward only
    last, before = decided[-1][1], decided[-2][1]
    assert last.x_m == pytest.approx(before.x_m) and abs(last.y_m - before.y_m) > 0.15
    assert pg.steps_taken == len(decided)
    # nothing decided is ever changed: the footprints walked are those decided
    assert [f for _, f in decided] == pg.queue.footprints[-len(decided) :]


def test_the_online_generator_calls_a_walk_off_before_any_step_froze() -> None:
    """A wish that vanishes before the first footprint enters the window leaves the robot
    standing: no footprint decided, no step."""
    pg = planner_generator(MPC)
    refs = _run(pg, 2.0, (0.2, 0.0, 0.0), 0.2)
    assert pg.idle and pg.decisions == [] and pg.steps_taken == 0
    assert all(r.feet["right"].in_contact and r.feet["left"].in_contact for r in refs)


@pytest.mark.parametrize(
    ("period_s", "height_m"),
    [(0.8, 0.05), (1.2, 0.05), (0.5, 0.05 * (0.4 / 0.64) ** 2), (0.25, 0.01)],
)
def test_the_swing_height_shrinks_as_the_single_support_squared_below_the_papers(
    period_s: float, height_m: float
) -> None:
    """h = max(h_min, h₀ min(1, (S / S₀)²)): the paper's 5 cm at 0.8 s steps and longer,
    less for shorter steps (the peak vertical acceleration h / S² held), never under 1 cm."""
    config = CONFIG.model_copy(update={"step_period_s": period_s})
    assert config.swing_height_m == pytest.approx(height_m)


def test_a_short_walk_lifts_the_swing_foot_to_the_scaled_height() -> None:
    """0.5 s steps: the swing foot's peak is the scaled height, not the paper's 5 cm."""
    config = CONFIG.model_copy(update={"step_period_s": 0.5})
    refs = _run(planner_generator(config), 6.0, (0.1, 0.0, 0.0), 3.0)
    peak = max(max(r.feet[s].position[2] for s in ("right", "left")) for r in refs)
    assert peak == pytest.approx(config.swing_height_m, abs=1e-4)
    assert peak < 0.5 * CONFIG.step_height_m


@pytest.mark.parametrize(
    ("period_s", "mpc_period_s", "n_samples"),
    [(0.8, 0.1, 16), (1.6, 0.1, 16), (0.6, 0.075, 22), (0.5, 0.06, 27), (0.4, 0.05, 32)],
)
def test_the_online_generators_samples_shrink_with_the_step_period(
    period_s: float, mpc_period_s: float, n_samples: int
) -> None:
    """T_mpc = min(0.1 s, dt ⌊P / (8 dt)⌋), the horizon (1.6 s) kept: at the paper's 0.8 s
    the QP is the configured one; shorter steps get finer samples (more of them)."""
    config = CONFIG.model_copy(update={"step_period_s": period_s})
    mpc = config.mpc_sampling(DT_S)
    assert mpc.mpc_period_s == pytest.approx(mpc_period_s)
    assert mpc.n_samples == n_samples
    assert mpc.n_samples * mpc.mpc_period_s >= 1.6 - 1e-9
    assert mpc.control_period_s == DT_S
    assert mpc.safety_margin_m == CONFIG.mpc.safety_margin_m


def test_the_online_generator_is_built_with_the_step_periods_sampling() -> None:
    config = CONFIG.model_copy(update={"step_period_s": 0.4, "generator": "mpc"})
    pg = planner_generator(config)
    assert pg.mpc is not None
    assert pg.mpc.config.mpc_period_s == pytest.approx(0.05)
    assert pg.mpc.n_jerks == 32


@pytest.mark.parametrize("generator", ["preview", "mpc"])
def test_a_lean_moves_the_planned_com_and_not_the_zmp_reference(generator: str) -> None:
    """A lean Δc (the stabilizer's against the hands' wrenches) held while standing: the
    planned CoM settles at its rest plus Δc (the cart-table ZMP at p_ref + Δc, where the
    wrenches put the robot's ZMP at p_ref), the returned ZMP reference does not move."""
    lean = np.array([-0.03, 0.01])
    config = CONFIG.model_copy(update={"generator": generator})
    pg, upright = planner_generator(config), planner_generator(config)
    for _ in range(round(4.0 / DT_S)):
        ref, still = pg.step(lean_xy_m=lean), upright.step()
    np.testing.assert_allclose(ref.com_m[:2], still.com_m[:2] + lean, atol=2e-3)
    np.testing.assert_allclose(ref.zmp_m, still.zmp_m, atol=1e-12)
    with pytest.raises(ValueError, match="lean_xy_m"):
        pg.step(lean_xy_m=[np.nan, 0.0])
    with pytest.raises(ValueError, match="lean_xy_m"):
        pg.step(lean_xy_m=[0.0, 0.0, 0.0])


def test_marking_time_keeps_the_walk_going_with_steps_in_place() -> None:
    """A zero wish with ``mark_time`` (the hands still moving on the walk's way) appends
    steps in place — each foot beside the other, alternating — and the walk goes on; the
    same zero wish without it closes the walk with one step."""

    def walk(mark_time: bool) -> PlannerPatternGenerator:
        pg = planner_generator()
        for k in range(round(8.0 / DT_S)):
            t = k * DT_S
            wish = (0.1, 0.0, 0.0) if t < 0.5 else (0.0, 0.0, 0.0)
            pg.request(*wish, mark_time=mark_time and t < 6.0)
            pg.step()
        return pg

    marking, closing = walk(True), walk(False)
    forward = [f.x_m for _, f in marking.decisions]
    assert len(marking.decisions) > len(closing.decisions) + 4
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(forward))
    sides = [f.side for _, f in marking.decisions]
    assert all(a != b for a, b in itertools.pairwise(sides))
    in_place = [f for _, f in marking.decisions if abs(f.x_m - forward[-1]) < 1e-9]
    assert len(in_place) >= 5  # the steps after the wish ended did not move the body
    assert closing.idle
    # mark_time never starts a walk
    pg = planner_generator()
    for _ in range(round(3.0 / DT_S)):
        pg.request(0.0, 0.0, 0.0, mark_time=True)
        pg.step()
    assert pg.idle and pg.decisions == []


def test_the_generators_time_is_an_integer_count_of_periods() -> None:
    """t = k dt exactly after k periods (no running sum), and within 1e-12 s of the running
    sum Σ dt the generator kept before, over 10 s."""
    pg = planner_generator()
    summed = 0.0
    for k in range(1, 2001):
        pg.request(0.1, 0.0, 0.0)
        pg.step()
        summed += DT_S
        assert pg.t_s == k * DT_S
        assert abs(pg.t_s - summed) < 1e-12
