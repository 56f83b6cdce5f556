"""Tests of the linear MPC walking generator (sides/slave/walking/mpc.py); the support
geometry it is given (sole rectangles, hulls, the schedule) is tested in test_support.py."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sides.slave.walking.footsteps import Footprint, footprint_after, other
from sides.slave.walking.mpc import CartTableMpc
from sides.slave.walking.mpc_model import MpcConfig, cached_cart_table, prediction_matrices
from sides.slave.walking.preview import cart_table
from sides.slave.walking.support import (
    MAX_SUPPORT_EDGES,
    SupportPolygon,
    SupportRectangle,
    rectangle_polygon,
    support_schedule,
)

ZC, G = 0.81, 9.81
PERIOD, RATIO, WIDTH, STRIDE = 0.8, 0.2, 0.19, 0.2
INITIAL_DS = 1.6
SETTLE = 3.0
DT = 0.005
HALF_L, HALF_W = 0.2172 / 2, 0.138 / 2
TURN_STEP_RAD = 0.3
QUARTER_TURN_RAD = math.pi / 2
ARC_FORWARD_M, ARC_TURN_RAD, ARC_STEPS = 0.15, 0.2, 8
MARGIN = MpcConfig().safety_margin_m
SIDEWAYS_PUSH_M_S = 0.18  # its capture point, 5.2 cm out, is within the turned sole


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


def turning_footprints(steps: list[tuple[float, float]]) -> list[Footprint]:
    """The initial stance, then one footprint per (forward m, turn rad) of ``steps`` placed
    as the planner does (the width to the side of the previous foot, turned by ``turn`` from
    it; a left turn starts with the left foot), then a closing step beside the last one."""
    double = RATIO * PERIOD
    first: str = "left" if sum(turn for _, turn in steps) > 0.0 else "right"
    stance = {
        "right": Footprint(0.0, -WIDTH / 2, 0.0, "right", 0.0),
        "left": Footprint(0.0, WIDTH / 2, 0.0, "left", 0.0),
    }
    prints = [stance[first], replace(stance[other(first)], t_s=INITIAL_DS - double)]
    for forward, turn in [*steps, (0.0, 0.0)]:
        support = prints[-1]
        left = WIDTH if support.side == "right" else -WIDTH
        prints.append(footprint_after(support, forward, left, turn, support.t_s + PERIOD))
    return prints


def run_walk(
    config: MpcConfig,
    push_at_s: float | None = None,
    push_m_s: float = 0.0,
    prints: list[Footprint] | None = None,
):
    """Walk ``prints`` (default :func:`walk_footprints`) with the generator; the worst
    excursion [m] of its model ZMP beyond the margin-shrunk polygon in force, over the
    feasible cycles (≤ 0 when inside)."""
    prints = walk_footprints() if prints is None else prints
    end = prints[-1].t_s + SETTLE
    gen = CartTableMpc([0.0, 0.0], ZC, G, config)
    gen.set_supports(support_schedule(prints, 0.0, PERIOD, RATIO, end))
    worst, outputs, feasible = -np.inf, [], []
    push_k = None if push_at_s is None else round(push_at_s / DT)
    for k in range(round(end / DT)):
        vel = None
        if k == push_k:
            vel = gen.state[1] + np.array([push_m_s, 0.0])
        out = gen.step(k * DT, measured_com_vel_xy=vel)
        # the model ZMP from the generator's state, against the polygon in force now
        zmp = gen.state[0] - ZC / G * gen.state[2]
        assert np.allclose(zmp, out.zmp_m)
        _, planes = gen.regions_at((k + 1) * DT)
        if gen.last_feasible:
            worst = max(worst, -float(planes.margins_m(zmp)[0]))
        outputs.append(out)
        feasible.append(gen.last_feasible)
    return gen, prints, outputs, worst, feasible


def final_centre(prints: list[Footprint]) -> np.ndarray:
    """The midpoint of the two last footprints."""
    return np.array([(prints[-1].x_m + prints[-2].x_m) / 2, (prints[-1].y_m + prints[-2].y_m) / 2])


def test_standing_in_double_support_stays_at_rest():
    gen = CartTableMpc([0.01, -0.02], ZC, G)
    gen.set_supports([SupportRectangle(0.0, 10.0, 0.01, -0.02, 0.11, 0.16)])
    for k in range(round(2.0 / DT)):
        out = gen.step(k * DT)
    assert np.linalg.norm(out.com_m - [0.01, -0.02]) < 1e-3
    assert np.linalg.norm(out.com_vel_m_s) < 1e-3
    assert gen.infeasible_count == 0


def test_walk_keeps_zmp_in_supports_and_ends_over_feet():
    gen, prints, outputs, worst, feasible = run_walk(MpcConfig())
    assert all(feasible) and gen.infeasible_count == 0
    assert worst < 1e-3, f"ZMP left its polygon by {worst} m"
    assert np.linalg.norm(outputs[-1].com_m - final_centre(prints)) < 0.02
    coms = np.array([o.com_m for o in outputs])
    assert np.all(np.isfinite(coms)) and np.max(np.abs(coms[:, 1])) < WIDTH / 2
    assert np.max(coms[:, 0]) < final_centre(prints)[0] + 0.05  # no overshoot / divergence
    times = np.array(gen.solve_times_s) * 1e6
    p50, p99 = np.percentile(times, [50, 99])
    print(f"\nMPC QP solve: p50 {p50:.0f} µs, p99 {p99:.0f} µs over {times.size} solves")
    assert gen.last_solve_s > 0.0


@pytest.mark.parametrize(
    "steps",
    [
        # 90° on the spot: 0.3 rad steps, the remainder last
        [(0.0, TURN_STEP_RAD)] * 5 + [(0.0, QUARTER_TURN_RAD - 5 * TURN_STEP_RAD)],
        [(0.0, -TURN_STEP_RAD)] * 5 + [(0.0, -(QUARTER_TURN_RAD - 5 * TURN_STEP_RAD))],
        [(ARC_FORWARD_M, ARC_TURN_RAD)] * ARC_STEPS,  # an arc
    ],
    ids=["turn-left-90", "turn-right-90", "arc"],
)
def test_turning_walk_keeps_zmp_in_the_turned_support_polygons(steps):
    prints = turning_footprints(steps)
    total_turn = sum(turn for _, turn in steps)
    assert prints[-1].yaw_rad == pytest.approx(total_turn)
    gen, prints, outputs, worst, feasible = run_walk(MpcConfig(), prints=prints)
    assert all(feasible) and gen.infeasible_count == 0
    assert worst < 1e-6, f"ZMP left its polygon by {worst} m"
    assert np.linalg.norm(outputs[-1].com_m - final_centre(prints)) < 0.02
    # the schedule did use turned soles and hulls of feet of different yaws
    schedule = support_schedule(prints, 0.0, PERIOD, RATIO, prints[-1].t_s + SETTLE)
    assert max(len(r.offsets_m) for r in schedule) > 4
    normals = np.vstack([np.asarray(r.normals) for r in schedule])
    assert np.any(np.abs(normals) > 0.05) and np.any(np.abs(normals) < 0.95)


def test_the_generator_rows_are_the_turned_sole_shrunk_by_the_margin():
    """A right sole at (1, 2) turned 0.3 rad in single support: the generator's rows are the
    same polygon, shrunk by the safety margin, padded with void rows."""
    yaw, centre = 0.3, np.array([1.0, 2.0])
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    sole = rectangle_polygon(0.0, 1.0, centre, yaw, HALF_L, HALF_W)
    inside = centre + rot @ [0.1, 0.06]  # 8.6 mm from the toe edge, 9 mm from the side
    world = centre + np.array([0.1, 0.06])  # outside the turned sole
    gen = CartTableMpc(centre, ZC, G)
    gen.set_supports([sole])
    refs, planes = gen.regions_at([0.5])
    assert refs[0] == pytest.approx(centre)
    assert planes.margins_m(inside)[0] == pytest.approx(HALF_L - 0.1 - MARGIN)
    assert planes.margins_m(world)[0] < 0.0
    assert planes.normals.shape == (1, MAX_SUPPORT_EDGES, 2)
    assert np.all(planes.offsets_m[0, 4:] == np.inf)  # the void padding rows


def test_a_sideways_push_on_a_turned_sole_holds_the_zmp_on_its_turned_edge():
    """Standing on a sole turned 0.5 rad, pushed along world y: the ZMP runs to the turned
    long edge (beyond where the unturned sole's edge would be) and stays on it."""
    yaw = 0.5
    sole = rectangle_polygon(0.0, 100.0, (0.0, 0.0), yaw, HALF_L, HALF_W)
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports([sole])
    gen.step(0.0, measured_com_vel_xy=[0.0, SIDEWAYS_PUSH_M_S])
    margins, ys = [], []
    for k in range(1, round(2.0 / DT)):
        out = gen.step(k * DT)
        if gen.last_feasible:
            margins.append(sole.margin_m(out.zmp_m))
            ys.append(out.zmp_m[1])
    assert gen.infeasible_count == 0
    assert min(margins) >= MARGIN - 1e-6  # never past the shrunk edge …
    assert min(margins) == pytest.approx(MARGIN, abs=1e-4)  # … but on it (active)
    assert max(ys) > HALF_W - MARGIN + 1e-3  # past the unturned sole's shrunk edge


def test_push_mid_walk_is_absorbed_or_reported():
    gen, prints, outputs, worst, feasible = run_walk(MpcConfig(), push_at_s=3.0, push_m_s=0.3)
    assert gen.infeasible_count == feasible.count(False)
    assert worst < 1e-3
    if gen.infeasible_count == 0:
        assert np.linalg.norm(outputs[-1].com_m - final_centre(prints)) < 0.02


def test_unrecoverable_push_is_counted_not_raised(caplog):
    prints = walk_footprints()
    gen = CartTableMpc([0.0, 0.0], ZC, G)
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


def _polygon(edges: int) -> SupportPolygon:
    return SupportPolygon(0.0, 1.0, 0.0, 0.0, ((1.0, 0.0),) * edges, (0.1,) * edges)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: CartTableMpc([0.0], ZC, G), "com_xy_m"),
        (lambda: CartTableMpc([0.0, 0.0], -1.0, G), "com_height_m"),
        (lambda: CartTableMpc([0.0, 0.0], ZC, 0.0), "gravity_m_s2"),
        (lambda: CartTableMpc([0.0, 0.0], ZC, G, config={}), "config"),
        (lambda: MpcConfig(control_period_s=0.2), "control_period_s"),
        (lambda: MpcConfig(safety_margin_m=0.1), "safety_margin_m"),
        (lambda: MpcConfig(n_samples=0), "n_samples"),
        (lambda: prediction_matrices([0.1, -0.1]), "intervals_s"),
    ],
)
def test_bad_inputs_raise_value_error_naming_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_bad_step_and_schedule_inputs():
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([])
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([SupportRectangle(1.0, 0.5, 0.0, 0.0, 0.1, 0.1)])
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([SupportRectangle(0.0, 0.5, 0.0, 0.0, -0.1, 0.1)])
    for edges in (2, MAX_SUPPORT_EDGES + 1):
        with pytest.raises(ValueError, match="schedule"):
            gen.set_supports([_polygon(edges)])
    with pytest.raises(ValueError, match="schedule"):
        gen.set_supports([SupportPolygon(0.0, 1.0, 0.0, 0.0, ((2.0, 0.0),) * 3, (0.1,) * 3)])
    for offset in (math.nan, math.inf):
        with pytest.raises(ValueError, match="schedule"):
            gen.set_supports([_polygon(3)._replace(offsets_m=(0.1, 0.1, offset))])
    with pytest.raises(RuntimeError, match="set_supports"):
        gen.step(0.0)
    gen.set_supports([SupportRectangle(0.0, 1.0, 0.0, 0.0, 0.1, 0.1)])
    with pytest.raises(ValueError, match="t_s"):
        gen.step(float("nan"))
    with pytest.raises(ValueError, match="measured_com_xy"):
        gen.step(0.0, measured_com_xy=[0.0, np.inf])
    with pytest.raises(ValueError, match="measured_com_vel_xy"):
        gen.step(0.0, measured_com_vel_xy=[0.0, 0.0, 0.0])


PLANNER_MARGIN = 0.045  # the planner's MPC_SAFETY_MARGIN_M


def test_phase_aligned_samples_keep_every_lift_off_feasible():
    """With the planner's 4.5 cm margin the sole left in single support is ±2.4 cm wide: on
    a regular 0.1 s grid the ZMP at a lift-off between two samples would be free, and the
    next cycles' QPs could not bring it in from there; with the first interval shortened so
    that the next phase change is a sample, every QP is feasible."""
    config = MpcConfig(safety_margin_m=PLANNER_MARGIN)
    gen, prints, outputs, worst, feasible = run_walk(config)
    assert gen.infeasible_count == 0 and all(feasible)
    assert worst < 1e-3
    assert np.linalg.norm(outputs[-1].com_m - final_centre(prints)) < 0.02


def test_the_first_interval_ends_at_the_next_phase_change():
    prints = walk_footprints()
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    schedule = support_schedule(prints, 0.0, PERIOD, RATIO, 10.0)
    gen.set_supports(schedule)
    lift_off = schedule[1].t_start_s  # the first single support starts
    for t in (lift_off - 0.23, lift_off - DT, lift_off - 0.1):
        gen.step(t)
        period = gen.config.mpc_period_s
        expected = (lift_off - t) % period
        expected = period if min(expected, period - expected) < DT / 2 else expected
        assert gen.last_first_interval_s == pytest.approx(expected, abs=1e-9)


def test_an_infeasible_qp_is_solved_again_with_the_fallback_margin():
    """Standing on one sole, the measured CoM (and so the ZMP, at rest) 3 cm from its side:
    the ZMP at t + dt cannot be 4.5 cm inside — infeasible; solved with 1.5 cm (counted as
    relaxed, not infeasible); without a fallback, infeasible."""
    sole = rectangle_polygon(0.0, 100.0, (0.0, 0.0), 0.0, HALF_L, HALF_W)
    pushed = [0.0, HALF_W - 0.03]  # the ZMP (at rest: the CoM) 3 cm from the edge
    counts = {}
    for fallback in (None, 0.015):
        config = MpcConfig(safety_margin_m=PLANNER_MARGIN, fallback_margin_m=fallback)
        gen = CartTableMpc([0.0, 0.0], ZC, G, config)
        gen.set_supports([sole])
        gen.step(0.0, measured_com_xy=pushed)
        counts[fallback] = (gen.infeasible_count, gen.relaxed_count, gen.last_margin_m)
    assert counts[None][0] == 1
    assert counts[0.015] == (0, 1, 0.015)


def test_a_cycle_margin_overrides_the_config_margin():
    sole = rectangle_polygon(0.0, 100.0, (0.0, 0.0), 0.0, HALF_L, HALF_W)
    gen = CartTableMpc([0.0, 0.0], ZC, G, MpcConfig(safety_margin_m=PLANNER_MARGIN))
    gen.set_supports([sole])
    gen.step(0.0, measured_com_xy=[0.0, HALF_W - 0.03], safety_margin_m=0.015)
    assert gen.infeasible_count == 0 and gen.last_margin_m == 0.015
    with pytest.raises(ValueError, match="safety_margin_m"):
        gen.step(DT, safety_margin_m=-0.01)
    with pytest.raises(ValueError, match="fallback_margin_m"):
        MpcConfig(fallback_margin_m=0.1)


def test_double_support_reference_ramps_from_foot_to_foot():
    prints = walk_footprints()
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    schedule = support_schedule(prints, 0.0, PERIOD, RATIO, 10.0)
    gen.set_supports(schedule)
    before, double, after = schedule[1:4]
    times = np.array([double.t_start_s, (double.t_start_s + double.t_end_s) / 2])
    refs = gen._references(times, np.array([2, 2]))
    assert refs[0] == pytest.approx([before.centre_x_m, before.centre_y_m])
    middle = [
        (before.centre_x_m + after.centre_x_m) / 2,
        (before.centre_y_m + after.centre_y_m) / 2,
    ]
    assert refs[1] == pytest.approx(middle)


def test_a_known_zmp_offset_shifts_the_plan_so_that_the_robots_zmp_tracks_the_reference():
    """Standing: with a constant Δ the model ZMP p settles at the centre less Δ, p + Δ on
    the reference; the callback is given the constrained instants in order."""
    delta = np.array([0.03, -0.01])
    seen: list[np.ndarray] = []

    def offsets(times, com, acc):
        assert com.shape == acc.shape == (times.size, 2)
        seen.append(times)
        return np.tile(delta, (times.size, 1))

    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports([SupportRectangle(0.0, 10.0, 0.0, 0.0, 0.11, 0.16)])
    for k in range(round(4.0 / DT)):
        out = gen.step(k * DT, zmp_offsets=offsets)
    np.testing.assert_allclose(out.zmp_m, -delta, atol=1e-3)
    np.testing.assert_allclose(gen.last_zmp_offsets_m, np.tile(delta, (17, 1)))
    assert np.all(np.diff(seen[-1]) > 0) and seen[-1][0] == pytest.approx(4.0 - DT + DT)


def test_a_known_zmp_offset_keeps_the_robots_zmp_inside_the_shrunk_sole():
    """A Δ that grows past the sole's edge (0 to 0.2 m forward over 1 s on a ±0.11 m sole):
    the QP keeps p + Δ ≤ b − μ, the model ZMP going back as far as Δ goes forward."""

    def offsets(times, com, acc):
        return np.column_stack([0.2 * np.clip(times, 0.0, 1.0), np.zeros(times.size)])

    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports([SupportRectangle(0.0, 10.0, 0.0, 0.0, HALF_L, HALF_W)])
    for k in range(round(3.0 / DT)):
        out = gen.step(k * DT, zmp_offsets=offsets)
        shift = 0.2 * min((k + 1) * DT, 1.0)
        assert out.zmp_m[0] + shift <= HALF_L - MARGIN + 1e-6
    assert gen.infeasible_count == 0
    assert out.zmp_m[0] == pytest.approx(-0.2, abs=1e-3)  # p + Δ back on the centre


def test_the_predicted_com_follows_the_previous_plan_from_the_current_state():
    """Before any plan: at rest it stays; after a step: the cart-table under the plan's jerk
    (one control period ahead: exactly the state the next step reaches)."""
    gen = CartTableMpc([0.1, 0.0], ZC, G)
    com, acc = gen.predicted_com(0.0, [0.1, 0.5])
    np.testing.assert_allclose(com, [[0.1, 0.0], [0.1, 0.0]])
    np.testing.assert_allclose(acc, 0.0)
    prints = walk_footprints()
    gen.set_supports(support_schedule(prints, 0.0, PERIOD, RATIO, 5.0))
    for k in range(round(1.6 / DT)):
        gen.step(k * DT)
    t = round(1.6 / DT) * DT
    jerk = gen._shifted_plan_jerk(t + DT / 2)
    a, b, _ = cart_table(DT, ZC, G)
    expected = a @ gen.state + np.outer(b, jerk)
    com, acc = gen.predicted_com(t, [t + DT])
    np.testing.assert_allclose(com[0], expected[0], atol=1e-12)
    np.testing.assert_allclose(acc[0], expected[2], atol=1e-12)


def test_zmp_offsets_of_the_wrong_shape_raise():
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports([SupportRectangle(0.0, 10.0, 0.0, 0.0, 0.11, 0.16)])
    with pytest.raises(ValueError, match="zmp_offsets"):
        gen.step(0.0, zmp_offsets=lambda t, c, a: np.zeros((3, 2)))


def test_the_cached_cart_table_is_the_cart_table_to_the_bit_and_read_only():
    """:func:`cached_cart_table` on random intervals (and the same ones again, from the
    cache): A and B are :func:`cart_table`'s to the bit, and cannot be written to."""
    rng = np.random.default_rng(7)
    intervals = rng.uniform(1e-6, 0.2, 200).tolist()
    for interval in intervals + intervals:
        a, b = cached_cart_table(interval, ZC, G)
        a_ref, b_ref, _ = cart_table(interval, ZC, G)
        assert a.tobytes() == a_ref.tobytes() and b.tobytes() == b_ref.tobytes()
        with pytest.raises(ValueError, match="read-only"):
            a[0, 1] = 0.0
        with pytest.raises(ValueError, match="read-only"):
            b[0] = 0.0


def _predicted_com_loop(gen: CartTableMpc, t_s: float, times_s: list[float]) -> np.ndarray:
    """The CoM and acceleration (2, n, 2) the way :meth:`CartTableMpc.predicted_com` was
    written first: one uncached cart-table and one plan search per interval."""
    state = gen.state
    out = np.empty((2, len(times_s), 2))
    previous = float(t_s)
    for j, t in enumerate(times_s):
        interval = float(t) - previous
        if interval > 1e-9:
            a, b, _ = cart_table(interval, ZC, G)
            jerk = gen._shifted_plan_jerk(previous + 0.5 * interval)
            state = a @ state + np.outer(b, jerk)
        out[0, j], out[1, j] = state[0], state[2]
        previous = float(t)
    return out


def test_the_predicted_com_and_the_plans_jerks_are_the_loops_to_the_bit():
    """On a walk's plans and random increasing times (some repeated: no interval), the
    predicted CoM and acceleration equal the per-interval loop to the bit, and the jerks found
    at once equal :meth:`_shifted_plan_jerk` one by one (past the horizon: zero)."""
    rng = np.random.default_rng(11)
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports(support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 8.0))
    before = rng.uniform(0.0, 2.0, 5).tolist()
    assert gen._shifted_plan_jerks(before).tobytes() == np.zeros((5, 2)).tobytes()
    for k in range(round(2.4 / DT)):
        t = k * DT
        if k % 40 == 0:
            times = np.sort(t + rng.uniform(0.0, 2.0, 17))
            times[3] = times[2]  # a repeated instant: no interval
            com, acc = gen.predicted_com(t, times)
            expected = _predicted_com_loop(gen, t, times.tolist())
            assert com.tobytes() == expected[0].tobytes()
            assert acc.tobytes() == expected[1].tobytes()
            probes = (t + rng.uniform(-0.1, 2.0, 30)).tolist()
            one_by_one = np.array([gen._shifted_plan_jerk(p) for p in probes])
            assert gen._shifted_plan_jerks(probes).tobytes() == one_by_one.tobytes()
        gen.step(t)


def test_the_centre_at_an_instant_is_the_regions_centre():
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports(support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 8.0))
    for t in np.linspace(0.0, 6.0, 97):
        centre = gen.centre_at(float(t))
        assert centre.tobytes() == gen.regions_at(float(t))[0][0].tobytes()


def test_a_constant_zmp_offset_is_the_callable_that_returns_it_on_every_row():
    """Δ given as a constant (2,) and as a callable returning it at every instant: the same
    states, ZMPs and offsets to the bit over a walk (the constant predicts no CoM); a
    constant of another shape raises."""
    delta = np.array([-0.013, 0.004])
    by_value, by_call = CartTableMpc([0.0, 0.0], ZC, G), CartTableMpc([0.0, 0.0], ZC, G)
    schedule = support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 8.0)
    by_value.set_supports(schedule)
    by_call.set_supports(schedule)

    def offsets(times: np.ndarray, com: np.ndarray, acc: np.ndarray) -> np.ndarray:
        return np.broadcast_to(delta, (len(times), 2)).copy()

    for k in range(round(3.0 / DT)):
        out = by_value.step(k * DT, zmp_offsets=delta)
        expected = by_call.step(k * DT, zmp_offsets=offsets)
        assert np.array(out).tobytes() == np.array(expected).tobytes()
        assert by_value.last_zmp_offsets_m.tobytes() == by_call.last_zmp_offsets_m.tobytes()
    with pytest.raises(ValueError, match="zmp_offsets"):
        by_value.step(3.0, zmp_offsets=np.zeros(3))


def test_the_instants_areas_in_one_search_are_the_separate_searches():
    """:meth:`_instant_indices` (t + dt and the samples ∓ dt/2 in one search) gives the areas
    of :meth:`_indices` at t + dt and of the smaller of the areas at the samples ∓ dt/2, on
    random instants of a walk's schedule."""
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    gen.set_supports(support_schedule(walk_footprints(), 0.0, PERIOD, RATIO, 8.0))
    rng = np.random.default_rng(13)
    half = 0.5 * DT
    for t in rng.uniform(0.0, 6.0, 50):
        samples = np.sort(t + rng.uniform(0.0, 1.6, 16))
        before, after = gen._indices(samples - half), gen._indices(samples + half)
        smaller = np.where(gen._areas[before] < gen._areas[after], before, after)
        areas, sample_areas = gen._instant_indices(float(t) + DT, samples)
        assert np.array_equal(sample_areas, smaller)
        assert np.array_equal(areas, np.concatenate([gen._indices(float(t) + DT), smaller]))


def test_the_ramps_are_the_vectorised_rule_on_random_walks():
    """The double supports between two single supports (an area larger than both
    neighbours) ramp from the previous centre to the next: the areas compared one by one
    give the rows the vectorised comparison gave, to the bit, on turning walks."""
    gen = CartTableMpc([0.0, 0.0], ZC, G)
    rng = np.random.default_rng(17)
    for _ in range(10):
        steps = [(float(rng.uniform(0.0, 0.2)), float(rng.uniform(-0.3, 0.3))) for _ in range(6)]
        for t in (0.0, 1.9, 3.1):
            gen.set_supports(support_schedule(turning_footprints(steps), t, PERIOD, RATIO, 1.6))
            areas, centres = gen._areas, gen._centres
            ramp_from, ramp_to = centres.copy(), centres.copy()
            inner = np.arange(1, areas.size - 1)
            between = (areas[inner] > areas[inner - 1]) & (areas[inner] > areas[inner + 1])
            ramp_from[inner[between]] = centres[inner[between] - 1]
            ramp_to[inner[between]] = centres[inner[between] + 1]
            assert gen._ramp_from.tobytes() == ramp_from.tobytes()
            assert gen._ramp_to.tobytes() == ramp_to.tobytes()
            assert gen._ramp_step.tobytes() == (ramp_to - ramp_from).tobytes()
