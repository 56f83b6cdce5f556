"""Tests of the online pattern generator (sides/slave/walking/mpc_generator.py); its capture
step: tests/test_capture.py."""

from __future__ import annotations

import itertools

import pytest

from tests.support.generators import CONFIG, mpc_generator, run_wish


def test_the_online_generator_replans_its_footprints_and_stops_within_two_periods() -> None:
    """With the MPC, the footprints beyond ``mpc.window_s`` are replanned every period from
    the wish (each step by it, from the frozen feet): a wish of 0.3 m (clipped to the limit) for
    3 s walks alternately forward; when it stops, no footprint is decided (frozen) later than
    two step periods after, and the walk ends with the feet side by side."""
    pg = mpc_generator()
    refs = run_wish(pg, 8.0, (0.3, 0.0, 0.0), 3.0)
    assert pg.idle and not refs[-1].walking
    decided = pg.decisions
    sides = [f.side for _, f in decided]
    assert all(a != b for a, b in itertools.pairwise(sides))  # alternate feet
    assert len(decided) >= 3
    assert max(t for t, _ in decided) <= 3.0 + 2 * CONFIG.step_period_s
    xs = [f.x_m for _, f in decided]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(xs))  # forward only
    last, before = decided[-1][1], decided[-2][1]
    assert last.x_m == pytest.approx(before.x_m) and abs(last.y_m - before.y_m) > 0.15
    assert pg.steps_taken == len(decided)
    # nothing decided is ever changed: the footprints walked are those decided
    assert [f for _, f in decided] == pg.plan.queue.footprints[-len(decided) :]


def test_the_online_generator_calls_a_walk_off_before_any_step_froze() -> None:
    """A wish that vanishes before the first footprint enters the window leaves the robot
    standing: no footprint decided, no step."""
    pg = mpc_generator()
    refs = run_wish(pg, 2.0, (0.2, 0.0, 0.0), 0.2)
    assert pg.idle and pg.decisions == [] and pg.steps_taken == 0
    assert all(r.feet["right"].in_contact and r.feet["left"].in_contact for r in refs)


def test_the_online_generator_is_built_with_the_step_periods_sampling() -> None:
    config = CONFIG.model_copy(update={"step_period_s": 0.4})
    pg = mpc_generator(config)
    assert pg.mpc.config.mpc_period_s == pytest.approx(0.05)
    assert pg.mpc.n_jerks == 32
