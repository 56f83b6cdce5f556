"""Tests of the linear MPC walking generator (sides/slave/walking/mpc.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.mpc import (
    MpcConfig,
    MpcWalkingGenerator,
    SupportRectangle,
    prediction_matrices,
    support_schedule,
)
from sides.slave.walking.preview import cart_table

ZC, G = 0.81, 9.81
PERIOD, RATIO, WIDTH, STRIDE = 0.8, 0.2, 0.19, 0.2
INITIAL_DS = 1.6
SETTLE = 3.0
DT = 0.005


def walk_footprints() -> list[Footprint]:
    """Initial stance (double support until 1.6 s) and 6 steps, the last one closing."""
    double = RATIO * PERIOD
    prints = [
        Footprint(0.0, -WIDTH / 2, 0.0, "right", 0.0),
        Footprint(0.0, WIDTH / 2, 0.0, "left", INITIAL_DS - double),
    ]
    t, side = prints[-1].t_s, "right"
    for x in (STRIDE, 2 * STRIDE, 3 * STRIDE, 4 * STRIDE, 5 * STRIDE, 5 * STRIDE):
        t += PERIOD
        prints.append(Footprint(x, WIDTH / 2 if side == "left" else -WIDTH / 2, 0.0, side, t))
        side = "left" if side == "right" else "right"
    return prints


def run_walk(config: MpcConfig, push_at_s: float | None = None, push_m_s: float = 0.0):
    prints = walk_footprints()
    end = prints[-1].t_s + SETTLE
    gen = MpcWalkingGenerator([0.0, 0.0], ZC, G, config)
    gen.set_supports(support_schedule(prints, 0.0, PERIOD, RATIO, end))
    worst, outputs, feasible = -np.inf, [], []
    push_k = None if push_at_s is None else round(push_at_s / DT)
    for k in range(round(end / DT)):
        vel = None
        if k == push_k:
            vel = gen.state[1] + np.array([push_m_s, 0.0])
        out = gen.step(k * DT, measured_com_vel_xy=vel)
        # the model ZMP from the generator's state, against the rectangle in force now
        zmp = gen.state[0] - ZC / G * gen.state[2]
        assert np.allclose(zmp, out.zmp_m)
        centre, half = gen.rectangles_at((k + 1) * DT)
        if gen.last_feasible:
            worst = max(worst, float(np.max(np.abs(zmp - centre[0]) - half[0])))
        outputs.append(out)
        feasible.append(gen.last_feasible)
    return gen, prints, outputs, worst, feasible


def test_prediction_matrices_match_forward_simulation():
    rng = np.random.default_rng(0)
    for intervals in (np.full(16, 0.1), rng.uniform(0.005, 0.2, size=9)):
        mats = prediction_matrices(intervals, ZC, G)
        x0 = rng.normal(size=3)
        jerks = rng.normal(scale=5.0, size=intervals.size)
        x, positions, zmps = x0.copy(), [], []
        for interval, u in zip(intervals, jerks, strict=True):
            a, b, c = cart_table(interval, ZC, G)
            x = a @ x + b * u
            positions.append(x[0])
            zmps.append(c @ x)
        np.testing.assert_allclose(mats.px @ x0 + mats.pu @ jerks, positions, atol=1e-9)
        np.testing.assert_allclose(mats.pzx @ x0 + mats.pzu @ jerks, zmps, atol=1e-9)
        assert np.allclose(np.triu(mats.pzu, 1), 0.0)


def test_standing_in_double_support_stays_at_rest():
    gen = MpcWalkingGenerator([0.01, -0.02], ZC, G)
    gen.set_supports([SupportRectangle(0.0, 10.0, 0.01, -0.02, 0.11, 0.16)])
    for k in range(round(2.0 / DT)):
        out = gen.step(k * DT)
    assert np.linalg.norm(out.com_m - [0.01, -0.02]) < 1e-3
    assert np.linalg.norm(out.com_vel_m_s) < 1e-3
    assert gen.infeasible_count == 0


@pytest.mark.parametrize("constrain", [True, False])
def test_walk_keeps_zmp_in_supports_and_ends_over_feet(constrain):
    gen, prints, outputs, worst, feasible = run_walk(MpcConfig(constrain_control_sample=constrain))
    assert all(feasible) and gen.infeasible_count == 0
    assert worst < 1e-3, f"ZMP left its rectangle by {worst} m"
    final_centre = np.array([(prints[-1].x_m + prints[-2].x_m) / 2, 0.0])
    assert np.linalg.norm(outputs[-1].com_m - final_centre) < 0.02
    coms = np.array([o.com_m for o in outputs])
    assert np.all(np.isfinite(coms)) and np.max(np.abs(coms[:, 1])) < WIDTH / 2
    assert np.max(coms[:, 0]) < final_centre[0] + 0.05  # no overshoot / divergence
    times = np.array(gen.solve_times_s) * 1e6
    p50, p99 = np.percentile(times, [50, 99])
    print(
        f"\nMPC QP solve (constrain_control_sample={constrain}): p50 {p50:.0f} µs, "
        f"p99 {p99:.0f} µs over {times.size} solves"
    )
    assert gen.last_solve_s > 0.0


def test_push_mid_walk_is_absorbed_or_reported():
    gen, prints, outputs, worst, feasible = run_walk(MpcConfig(), push_at_s=3.0, push_m_s=0.3)
    assert gen.infeasible_count == feasible.count(False)
    assert worst < 1e-3
    if gen.infeasible_count == 0:
        final_centre = np.array([(prints[-1].x_m + prints[-2].x_m) / 2, 0.0])
        assert np.linalg.norm(outputs[-1].com_m - final_centre) < 0.02


def test_unrecoverable_push_is_counted_not_raised(caplog):
    prints = walk_footprints()
    gen = MpcWalkingGenerator([0.0, 0.0], ZC, G)
    gen.set_supports(support_schedule(prints, 0.0, PERIOD, RATIO, 10.0))
    for k in range(round(3.0 / DT)):
        gen.step(k * DT)
    gen.step(3.0, measured_com_vel_xy=gen.state[1] + [1.5, 0.0])
    for k in range(1, round(2.0 / DT)):  # the ZMP runs out of the next foot about 1 s later
        gen.step(3.0 + k * DT)
        if not gen.last_feasible:
            break
    assert gen.infeasible_count > 0
    assert not gen.last_feasible and gen.last_status < 1
    assert any("infeasible" in r.message for r in caplog.records)


def test_support_schedule_rectangles():
    prints = walk_footprints()
    sched = support_schedule(prints, 0.0, PERIOD, RATIO, 1.6)
    assert len(sched) == 1 and sched[0].t_end_s == pytest.approx(INITIAL_DS)
    assert sched[0].half_width_m == pytest.approx(WIDTH / 2 + 0.138 / 2)
    sched = support_schedule(prints, 1.7, PERIOD, RATIO, 1.0)
    single = sched[0]
    assert (single.centre_x_m, single.centre_y_m) == pytest.approx((0.0, WIDTH / 2))
    assert single.half_length_m == pytest.approx(0.2172 / 2)
    double = sched[1]
    assert double.t_start_s == pytest.approx(INITIAL_DS + PERIOD - RATIO * PERIOD)
    assert double.centre_x_m == pytest.approx(STRIDE / 2)
    assert double.t_end_s - double.t_start_s == pytest.approx(RATIO * PERIOD)
    assert sched[-1].t_end_s >= 2.7 - 1e-12


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: MpcWalkingGenerator([0.0], ZC, G), "com_xy_m"),
        (lambda: MpcWalkingGenerator([0.0, 0.0], -1.0, G), "com_height_m"),
        (lambda: MpcWalkingGenerator([0.0, 0.0], ZC, 0.0), "gravity_m_s2"),
        (lambda: MpcWalkingGenerator([0.0, 0.0], ZC, G, config={}), "config"),
        (lambda: MpcConfig(control_period_s=0.2), "control_period_s"),
        (lambda: MpcConfig(safety_margin_m=0.1), "safety_margin_m"),
        (lambda: MpcConfig(n_samples=0), "n_samples"),
        (lambda: prediction_matrices([0.1, -0.1]), "intervals_s"),
        (lambda: support_schedule(walk_footprints()[:1], 0.0, PERIOD, RATIO, 1.0), "footprints"),
        (lambda: support_schedule(walk_footprints(), 0.0, -PERIOD, RATIO, 1.0), "step_period_s"),
        (
            lambda: support_schedule(walk_footprints(), 0.0, PERIOD, 1.5, 1.0),
            "double_support_ratio",
        ),
        (lambda: support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 0.0), "horizon_s"),
        (
            lambda: support_schedule(
                [Footprint(0, 0, 0.3, "right", 0), Footprint(0, 0.2, 0, "left", 1)],
                0.0,
                PERIOD,
                RATIO,
                1.0,
            ),
            "yaw_rad",
        ),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_bad_step_and_schedule_inputs():
    gen = MpcWalkingGenerator([0.0, 0.0], ZC, G)
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([])
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([SupportRectangle(1.0, 0.5, 0.0, 0.0, 0.1, 0.1)])
    with pytest.raises(RuntimeError, match="set_supports"):
        gen.step(0.0)
    gen.set_supports([SupportRectangle(0.0, 1.0, 0.0, 0.0, 0.1, 0.1)])
    with pytest.raises(ValueError, match="t_s"):
        gen.step(float("nan"))
    with pytest.raises(ValueError, match="measured_com_xy"):
        gen.step(0.0, measured_com_xy=[0.0, np.inf])
    with pytest.raises(ValueError, match="measured_com_vel_xy"):
        gen.step(0.0, measured_com_vel_xy=[0.0, 0.0, 0.0])
