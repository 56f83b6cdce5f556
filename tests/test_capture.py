"""Tests of the online generator's capture step (sides/slave/walking/capture.py, in
sides/slave/walking/mpc_generator.py)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest

from sides.slave.walking.capture import (
    CaptureStepConfig,
    capture_step_offset,
    divergent_component,
)
from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.mpc_generator import MpcGenerator
from tests.support.generators import DT_S, mpc_generator

MPC = WalkingConfig()
OFF = MPC.model_copy(
    update={"mpc": MPC.mpc.model_copy(update={"capture_step": CaptureStepConfig(lateral_gain=0.0)})}
)
STRIDE_M = 0.1
PUSH_DY_M = 0.15
"""The pushed CoM's lateral offset from the plan (a 300 N push of 0.1 s measures 12–17 cm)."""
PUSH_DVY_M_S = 0.4
DURATION_S = 7.0
WISH_UNTIL_S = 5.0

Measure = Callable[[MpcGenerator], tuple[np.ndarray | None, np.ndarray | None]]


def test_the_divergent_component_is_the_com_plus_its_velocity_over_omega() -> None:
    omega = math.sqrt(9.81 / 0.8)
    xi = divergent_component([0.1, -0.2], [0.35, 0.7], omega)
    assert xi == pytest.approx([0.1 + 0.35 / omega, -0.2 + 0.7 / omega])
    with pytest.raises(ValueError):
        divergent_component([0.0, 0.0], [0.0, 0.0], 0.0)


def test_the_offset_is_the_gain_times_the_error_beyond_the_dead_zone_in_the_heading_frame() -> None:
    config = CaptureStepConfig(lateral_gain=1.5, forward_gain=0.5, dead_zone_m=0.05)
    assert capture_step_offset([0.04, -0.049], 0.0, config) == pytest.approx([0.0, 0.0])
    assert capture_step_offset([0.15, -0.12], 0.0, config) == pytest.approx(
        [0.5 * 0.10, -1.5 * 0.07]
    )
    # heading +90°: a world +x error is to the right of the walk (lateral −)
    assert capture_step_offset([0.15, 0.0], math.pi / 2, config) == pytest.approx(
        [0.0, -1.5 * 0.10]
    )
    assert not CaptureStepConfig(lateral_gain=0.0).enabled
    assert MPC.mpc.capture_step.enabled


def _walk(config: WalkingConfig, measure: Measure | None) -> tuple[MpcGenerator, list]:
    """A walk of 0.1 m strides; ``measure`` gives the measured CoM each period; returns the
    generator and, per period, (t, the planned footprints)."""
    pg = mpc_generator(config)
    log = []
    for k in range(round(DURATION_S / DT_S)):
        t = k * DT_S
        pg.request(STRIDE_M if t < WISH_UNTIL_S else 0.0, 0.0, 0.0)
        com, vel = (None, None) if measure is None else measure(pg)
        pg.step(com, vel)
        log.append((pg.t_s, list(pg.plan.queue.footprints)))
    return pg, log


def _unpushed(pg: MpcGenerator) -> tuple[np.ndarray, np.ndarray]:
    """The measured CoM exactly the plan's."""
    state = pg.mpc.state
    return state[0], state[1]


def _pushed_at(t_push_s: float) -> Measure:
    """The measured CoM pushed to the left (+y) from ``t_push_s`` on (the plan + the push)."""

    def measure(pg: MpcGenerator) -> tuple[np.ndarray, np.ndarray]:
        com, vel = _unpushed(pg)
        if pg.t_s >= t_push_s:
            com = com + np.array([0.0, PUSH_DY_M])
            vel = vel + np.array([0.0, PUSH_DVY_M_S])
        return com, vel

    return measure


def _spacings(prints: list[Footprint]) -> list[tuple[str, float]]:
    """Each footprint's lateral placement (left m) in the previous one's frame."""
    return [(b.side, b.relative_to(a)[1]) for a, b in itertools.pairwise(prints)]


def _swing_push_time() -> tuple[float, Footprint, Footprint]:
    """Mid single support of a right swing in the unpushed walk: (t, its target, the next
    footprint)."""
    pg, _log = _walk(MPC, _unpushed)
    steps = [f for f in pg.plan.queue.footprints if f.side == "right" and f.t_s > 3.0]
    target = steps[0]
    t_push = target.t_s - MPC.single_support_s / 2.0
    after = next(f for f in pg.plan.queue.footprints if f.t_s > target.t_s)
    return t_push, target, after


def test_without_a_push_the_footprints_are_those_of_the_open_loop_walk() -> None:
    """The measured CoM on the plan: no capture offset, the footprints of a walk without
    any measurement, step by step."""
    _pg_open, log_open = _walk(MPC, None)
    pg_fed, log_fed = _walk(MPC, _unpushed)
    assert np.all(pg_fed.capture_offset_m == 0.0)
    assert [p for _, p in log_fed] == [p for _, p in log_open]


def test_a_sideways_push_moves_the_swing_target_and_the_next_footprint_under_it() -> None:
    """Pushed to the left at mid single support of a right swing (the left foot supports):
    the right foot's target moves in toward the narrowest spacing, the next left footprint
    out toward the widest, both within the step limits; with the capture step off the
    footprints stay."""
    t_push, target, after = _swing_push_time()
    limits = MPC.limits
    pg, log = _walk(MPC, _pushed_at(t_push))
    moved = {f.t_s: f for f in pg.plan.queue.footprints}
    # the swing target came in (toward +y), at most to the narrowest spacing
    assert moved[target.t_s].y_m > target.y_m + 0.02
    support = [f for f in pg.plan.queue.footprints if f.t_s < target.t_s][-1]
    assert -moved[target.t_s].relative_to(support)[1] >= limits.min_width_m - 1e-9
    # the next footprint (left) went out, toward the push
    assert moved[after.t_s].y_m > after.y_m + 0.05
    # every step within the limits, on its own side (never crossing)
    for _, prints in log:
        for side, left in _spacings(prints):
            width = left if side == "left" else -left
            assert limits.min_width_m - 1e-9 <= width <= limits.max_width_m + 1e-9
    # the swing target moves at most swing_retarget_m_s · dt per period (no jump)
    reach = MPC.mpc.capture_step.swing_retarget_m_s * DT_S
    positions = [
        next((f.x_m, f.y_m) for f in prints if f.t_s == pytest.approx(target.t_s))
        for t, prints in log
        if t_push - 0.1 <= t < target.t_s
    ]
    assert np.abs(np.diff(np.array(positions)[:, 1])).max() <= reach + 1e-12
    # off: the same push moves no footprint
    pg_off, _ = _walk(OFF, _pushed_at(t_push))
    fixed = {f.t_s: f for f in pg_off.plan.queue.footprints}
    assert fixed[target.t_s] == target
    assert fixed[after.t_s].y_m == pytest.approx(after.y_m)


def test_while_capturing_the_measured_com_does_not_reset_the_state() -> None:
    """During a sideways capture (and ``feedback_hold_s`` after) the MPC's state is not
    reset, along the heading either: after the push the plan's CoM stays the open-loop
    one; with the capture step off the forward deviation resets it."""
    t_push, _, _ = _swing_push_time()

    def forward_and_sideways(pg: MpcGenerator) -> tuple[np.ndarray, np.ndarray]:
        com, vel = _unpushed(pg)
        if t_push <= pg.t_s < t_push + 0.1:
            com = com + np.array([0.1, PUSH_DY_M])
        return com, vel

    def plan_x_after(config: WalkingConfig) -> float:
        pg = mpc_generator(config)
        for _k in range(round((t_push + 0.05) / DT_S)):
            pg.request(STRIDE_M, 0.0, 0.0)
            pg.step(*forward_and_sideways(pg))
        return float(pg.mpc.state[0][0])

    open_loop = mpc_generator(MPC)
    for _k in range(round((t_push + 0.05) / DT_S)):
        open_loop.request(STRIDE_M, 0.0, 0.0)
        open_loop.step()
    reference = float(open_loop.mpc.state[0][0])
    assert plan_x_after(MPC) == pytest.approx(reference, abs=1e-3)
    assert plan_x_after(OFF) > reference + 0.05
