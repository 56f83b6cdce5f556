"""Tests of the planner mode's pattern generator (sides/slave/walking/preview_generator.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sides.slave.walking.preview_generator import PreviewGenerator
from tests.support.generators import COM0, CONFIG, DT_S, G, preview_generator, run_wish


def test_standing_without_a_request_nothing_moves() -> None:
    refs = run_wish(preview_generator(), 3.0, (0.0, 0.0, 0.0), 0.0)
    com = np.array([r.com_m for r in refs])
    assert np.abs(com - COM0).max() < 1e-9
    assert not any(r.walking for r in refs)
    assert all(r.feet["right"].in_contact and r.feet["left"].in_contact for r in refs)


def test_a_walk_forward_steps_alternately_and_ends_at_rest_on_the_last_footprints() -> None:
    stride = 0.2
    refs = run_wish(preview_generator(), 12.0, (stride, 0.0, 0.0), 4.5)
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
    refs = run_wish(preview_generator(), 4.0, (0.2, 0.0, 0.0), 4.0)
    lifted = [
        i
        for i, r in enumerate(refs)
        if not (r.feet["right"].in_contact and r.feet["left"].in_contact)
    ]
    assert lifted and lifted[0] * DT_S >= CONFIG.preview.preview_s


def test_a_short_walk_lifts_the_swing_foot_to_the_scaled_height() -> None:
    """0.5 s steps: the swing foot's peak is the scaled height, not the paper's 5 cm."""
    config = CONFIG.model_copy(update={"step_period_s": 0.5})
    refs = run_wish(preview_generator(config), 6.0, (0.1, 0.0, 0.0), 3.0)
    peak = max(max(r.feet[s].position[2] for s in ("right", "left")) for r in refs)
    assert peak == pytest.approx(config.swing_height_m, abs=1e-4)
    assert peak < 0.5 * CONFIG.step_height_m


def test_marking_time_keeps_the_walk_going_with_steps_in_place() -> None:
    """A zero wish with ``mark_time`` (the hands still moving on the walk's way) appends
    steps in place — each foot beside the other, alternating — and the walk goes on; the
    same zero wish without it closes the walk with one step."""

    def walk(mark_time: bool) -> PreviewGenerator:
        pg = preview_generator()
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
    pg = preview_generator()
    for _ in range(round(3.0 / DT_S)):
        pg.request(0.0, 0.0, 0.0, mark_time=True)
        pg.step()
    assert pg.idle and pg.decisions == []
