"""The balance stabilizer (sides.slave.walking.stabilizer) on a simulated cart-table.

The plant: a stiff position-controlled robot whose CoM is exactly the commanded
c = c_ref + Δc, with c̈ the backward second difference of c over dt. Its ZMP is the
cart-table's with the hand wrenches (the moment rows, written out independently of the
module), plus an optional unmeasured ZMP disturbance δ:

    p_x (m g − F_z) = m g c_x − m z_c c̈_x + Σ (r_z f_x − r_x f_z + τ_y)
    p_y (m g − F_z) = m g c_y − m z_c c̈_y + Σ (r_z f_y − r_y f_z − τ_x)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pydantic
import pytest

from sides.slave.walking import (
    DEFAULT_CONFIG,
    BalanceStabilizer,
    HandWrench,
    StabilizerConfig,
    wrench_com_offset,
)

MASS = 58.0
COM_HEIGHT = 0.81
G = 9.81
DT = 0.005
OMEGA2 = G / COM_HEIGHT
WEIGHT = MASS * G
P_REF = np.array([0.02, -0.01])
"""A support-polygon centre away from the origin, so that offsets are relative to it."""
ZERO2 = np.zeros(2)


def wrench(point, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0)) -> HandWrench:
    return HandWrench(np.array(point, float), np.array(force, float), np.array(torque, float))


def pull_forward(total_force: float, height_m: float) -> list[HandWrench]:
    """Both hands pulled forward (+x), the force split between them, at ``height_m``."""
    half = total_force / 2
    return [
        wrench((0.35, 0.25, height_m), (half, 0.0, 0.0)),
        wrench((0.35, -0.25, height_m), (half, 0.0, 0.0)),
    ]


def cart_table_zmp(c, c_acc, wrenches: Sequence[HandWrench]) -> np.ndarray:
    """The ZMP of the cart-table with external wrenches (the module's docstring rows)."""
    f_z = sum(w.force_N[2] for w in wrenches)
    s_x = sum(
        w.point_m[2] * w.force_N[0] - w.point_m[0] * w.force_N[2] + w.torque_Nm[1] for w in wrenches
    )
    s_y = sum(
        w.point_m[2] * w.force_N[1] - w.point_m[1] * w.force_N[2] - w.torque_Nm[0] for w in wrenches
    )
    moment = WEIGHT * np.asarray(c) - MASS * COM_HEIGHT * np.asarray(c_acc) + np.array([s_x, s_y])
    return moment / (WEIGHT - f_z)


@dataclass
class Run:
    t: np.ndarray
    zmp: np.ndarray  # (n, 2), measured p
    offset: np.ndarray  # (n, 2), returned by update after that step
    rate: np.ndarray
    filtered_error: np.ndarray


def simulate(
    stabilizer: BalanceStabilizer,
    duration_s: float,
    wrenches_at: Callable[[float], list[HandWrench]] = lambda t: [],
    disturbance_at: Callable[[float], np.ndarray] = lambda t: ZERO2,
) -> Run:
    """Closed loop: the CoM follows P_REF + offset; the measured ZMP goes to the stabilizer."""
    steps = round(duration_s / DT)
    c_prev = P_REF.copy()
    c_prev2 = P_REF.copy()
    offset = ZERO2.copy()
    out = Run(
        t=np.arange(steps) * DT,
        zmp=np.zeros((steps, 2)),
        offset=np.zeros((steps, 2)),
        rate=np.zeros((steps, 2)),
        filtered_error=np.zeros((steps, 2)),
    )
    for n in range(steps):
        t = n * DT
        c = P_REF + offset
        c_acc = (c - 2 * c_prev + c_prev2) / DT**2
        c_prev2, c_prev = c_prev, c
        wrenches = wrenches_at(t)
        p = cart_table_zmp(c, c_acc, wrenches) + disturbance_at(t)
        offset, rate = stabilizer.update(P_REF, p, wrenches)
        out.zmp[n], out.offset[n], out.rate[n] = p, offset, rate
        out.filtered_error[n] = stabilizer.filtered_zmp_error_m
    return out


def make(config: StabilizerConfig = DEFAULT_CONFIG, com_height_m: float = COM_HEIGHT):
    return BalanceStabilizer(MASS, com_height_m, DT, config, G)


# --- the static formula ---------------------------------------------------------------------


def test_forward_pull_on_both_hands_moves_the_com_back():
    offset = wrench_com_offset(pull_forward(60.0, 0.6), P_REF, MASS, G)
    assert offset[0] == pytest.approx(-2 * 30 * 0.6 / (58 * 9.81), rel=1e-12)
    assert offset[0] < 0
    assert offset[1] == pytest.approx(0.0, abs=1e-15)


def test_vertical_force_at_a_lever():
    # Pressed down 40 N at (0.35, 0.2, 0.7), p_ref = (0.05, 0): the lever about p_ref counts.
    offset = wrench_com_offset([wrench((0.35, 0.2, 0.7), (0, 0, -40))], (0.05, 0.0), MASS, G)
    assert offset[0] == pytest.approx(-(0.35 - 0.05) * 40 / WEIGHT, rel=1e-12)
    assert offset[1] == pytest.approx(-(0.2 - 0.0) * 40 / WEIGHT, rel=1e-12)


def test_torques():
    about_y = wrench_com_offset([wrench((0.3, 0, 0.8), torque=(0, 5.0, 0))], ZERO2, MASS, G)
    about_x = wrench_com_offset([wrench((0.3, 0, 0.8), torque=(5.0, 0, 0))], ZERO2, MASS, G)
    np.testing.assert_allclose(about_y, [-5.0 / WEIGHT, 0.0], atol=1e-15)
    np.testing.assert_allclose(about_x, [0.0, 5.0 / WEIGHT], atol=1e-15)


def test_y_axis_mirrors_x():
    along_x = wrench_com_offset([wrench((0.1, 0.2, 0.6), (30, 0, 0))], ZERO2, MASS, G)
    along_y = wrench_com_offset([wrench((0.2, 0.1, 0.6), (0, 30, 0))], ZERO2, MASS, G)
    assert along_y[1] == pytest.approx(-30 * 0.6 / WEIGHT, rel=1e-12)
    assert along_y[1] == pytest.approx(along_x[0], rel=1e-12)
    assert along_y[0] == pytest.approx(0.0, abs=1e-15)


def test_static_offset_puts_the_cart_table_zmp_at_the_reference():
    rng = np.random.default_rng(3)
    for _ in range(20):
        wrenches = [
            wrench(
                rng.uniform([-0.2, -0.4, 0.5], [0.5, 0.4, 1.2]),
                rng.normal(0, 40, 3),
                rng.normal(0, 5, 3),
            )
            for _ in range(2)
        ]
        p_ref = rng.uniform(-0.05, 0.05, 2)
        c = p_ref + wrench_com_offset(wrenches, p_ref, MASS, G)
        np.testing.assert_allclose(cart_table_zmp(c, ZERO2, wrenches), p_ref, atol=1e-12)


def test_no_wrench_no_offset():
    np.testing.assert_array_equal(wrench_com_offset([], P_REF, MASS, G), ZERO2)


# --- closed loop ----------------------------------------------------------------------------


def test_integral_rejects_an_unmeasured_zmp_disturbance():
    delta = np.array([0.03, -0.02])
    a = DEFAULT_CONFIG.zmp_integral_gain_per_s / (DEFAULT_CONFIG.zmp_filter_time_s * OMEGA2)
    run = simulate(make(), 15.0, disturbance_at=lambda t: delta)
    error = run.zmp - P_REF
    assert np.max(np.abs(run.filtered_error[-1])) < 1e-3
    assert np.max(np.abs(error[-1])) < 1e-3
    # Bounded by the loop's instantaneous gain 1/(1 − a), and decaying over the last seconds.
    assert np.max(np.abs(error)) <= 1.05 * np.max(np.abs(delta)) / (1 - a)
    last_s = run.t > run.t[-1] - 2.0
    assert np.max(np.abs(error[last_s])) < 2e-3
    # The CoM went against the disturbance.
    np.testing.assert_allclose(run.offset[-1], -delta, atol=1e-3)


def test_feedforward_compensates_a_measured_hand_pull():
    step_s = 0.5
    pull = pull_forward(60.0, 0.6)

    def wrenches_at(t):
        return pull if t >= step_s else []

    uncompensated = simulate(make(StabilizerConfig(enabled=False)), 2.0, wrenches_at)
    static_shift = uncompensated.zmp[-1, 0] - P_REF[0]
    assert static_shift == pytest.approx(60 * 0.6 / WEIGHT, rel=1e-9)

    run = simulate(make(), 15.0, wrenches_at)
    error = run.zmp - P_REF
    assert np.max(np.abs(error[-1])) < 1e-3
    assert np.max(np.abs(error[:, 0])) <= 1.3 * static_shift
    assert np.max(np.abs(error[:, 1])) < 1e-9
    np.testing.assert_allclose(run.offset[-1], [-static_shift, 0.0], atol=1e-3)
    # The integral stays out of it: the model explains the measured ZMP.
    assert np.max(np.abs(run.filtered_error)) < 1e-3


def test_rate_is_the_change_of_the_offset_over_dt():
    run = simulate(make(), 1.0, lambda t: pull_forward(40.0, 0.7) if t > 0.1 else [])
    np.testing.assert_allclose(run.rate[1:], np.diff(run.offset, axis=0) / DT, atol=1e-12)
    np.testing.assert_allclose(run.rate[0], run.offset[0] / DT, atol=1e-12)


# --- stability bound ------------------------------------------------------------------------


def test_stability_bound_is_enforced():
    tau_f = 0.1
    bound = tau_f * G / COM_HEIGHT
    for gain in (bound, 1.01 * bound, 10 * bound):
        config = StabilizerConfig(zmp_filter_time_s=tau_f, zmp_integral_gain_per_s=gain)
        with pytest.raises(ValueError, match=r"zmp_integral_gain_per_s.*zmp_filter_time_s"):
            make(config)
    # The same gain can be fine at one CoM height and unstable at a higher one.
    config = StabilizerConfig(zmp_filter_time_s=tau_f, zmp_integral_gain_per_s=1.0)
    make(config, com_height_m=0.81)
    with pytest.raises(ValueError, match="com_height_m"):
        make(config, com_height_m=1.0)


def test_just_below_the_bound_the_loop_converges():
    tau_f = 0.1
    config = StabilizerConfig(
        zmp_filter_time_s=tau_f, zmp_integral_gain_per_s=0.95 * tau_f * G / COM_HEIGHT
    )
    delta = np.array([0.02, 0.01])
    run = simulate(make(config), 15.0, disturbance_at=lambda t: delta)
    assert np.all(np.isfinite(run.zmp))
    assert np.max(np.abs(run.filtered_error[-1])) < 1e-3
    assert np.max(np.abs(run.zmp[-1] - P_REF)) < 1e-3


# --- limit and anti-windup ------------------------------------------------------------------


def test_offset_saturates_and_the_integral_does_not_wind_up():
    limit = DEFAULT_CONFIG.max_offset_m
    off_s = 6.0
    delta = np.array([0.12, -0.12])  # needs a 12 cm offset, the limit is 7 cm
    stabilizer = make()
    run = simulate(stabilizer, 11.0, disturbance_at=lambda t: delta if t < off_s else ZERO2)
    assert np.max(np.abs(run.offset)) <= limit + 1e-15
    on = run.t < off_s
    np.testing.assert_allclose(run.offset[on][-1], [-limit, limit], atol=1e-12)
    # Not wound up: the integral sits at the limit, not at the 12 cm it would need.
    assert np.max(np.abs(stabilizer.integral_m)) < limit
    after = run.t >= off_s
    t_after = run.t[after] - off_s
    off = run.offset[after]
    # Leaves the limit at once ...
    leaving = t_after < 0.5
    assert np.all(np.abs(off[leaving][-1]) < limit - 5e-3)
    # ... and is back inside 1 cm within 5 s.
    assert np.max(np.abs(off[t_after >= 5.0 - DT])) < 0.01


# --- no measured ZMP ------------------------------------------------------------------------


def test_non_finite_measured_zmp_holds_the_integral():
    stabilizer = make()
    simulate(stabilizer, 2.0, disturbance_at=lambda t: np.array([0.03, 0.01]))
    held = stabilizer.offset_m
    integral = stabilizer.integral_m
    assert np.max(np.abs(held)) > 0.01  # there is something to hold
    for measured in ([np.nan, np.nan], [np.inf, 0.0], [0.0, np.nan], None):
        for _ in range(50):
            offset, rate = stabilizer.update(P_REF, measured, [])
            np.testing.assert_array_equal(offset, held)
            np.testing.assert_array_equal(rate, ZERO2)
    np.testing.assert_array_equal(stabilizer.integral_m, integral)
    # The feed-forward still follows the wrenches while the integral holds.
    offset, _ = stabilizer.update(P_REF, None, pull_forward(60.0, 0.6))
    assert offset[0] < held[0]
    np.testing.assert_array_equal(stabilizer.integral_m, integral)


# --- inputs, disabled, reset ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"zmp_ref_xy_m": [0.0, 0.0, 0.0]}, "zmp_ref_xy_m"),
        ({"zmp_ref_xy_m": [np.nan, 0.0]}, "zmp_ref_xy_m"),
        ({"zmp_ref_xy_m": [np.inf, 0.0]}, "zmp_ref_xy_m"),
        ({"zmp_measured_xy_m": [0.0]}, "zmp_measured_xy_m"),
        ({"zmp_measured_xy_m": [[0.0, 0.0]]}, "zmp_measured_xy_m"),
        ({"zmp_measured_xy_m": "here"}, "zmp_measured_xy_m"),
    ],
)
def test_bad_update_inputs_raise(kwargs, name):
    args = {"zmp_ref_xy_m": P_REF, "zmp_measured_xy_m": P_REF, "wrenches": []} | kwargs
    with pytest.raises(ValueError, match=name):
        make().update(**args)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("point_m", [0.0, 0.0]),
        ("point_m", [np.nan, 0.0, 0.0]),
        ("force_N", [1.0, 2.0, 3.0, 4.0]),
        ("force_N", [0.0, np.inf, 0.0]),
        ("torque_Nm", [0.0, 0.0, np.nan]),
        ("torque_Nm", None),
    ],
)
def test_bad_wrench_raises(field, value):
    fields = {"point_m": [0.3, 0.2, 0.6], "force_N": [1.0, 0, 0], "torque_Nm": [0.0, 0, 0]}
    with pytest.raises(ValueError, match=f"HandWrench.{field}"):
        HandWrench(**(fields | {field: value}))


def test_wrench_is_a_frozen_copy():
    force = np.array([1.0, 2.0, 3.0])
    w = wrench((0, 0, 1), force)
    force[0] = 99.0
    assert w.force_N[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        w.force_N[0] = 5.0


def test_wrenches_must_be_hand_wrenches():
    with pytest.raises(TypeError, match=r"wrenches\[0\]"):
        make().update(P_REF, P_REF, [(0, 0, 0)])
    with pytest.raises(TypeError, match="sequence of HandWrench"):
        make().update(P_REF, P_REF, wrench((0, 0, 1)))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"com_height_m": np.nan}, "com_height_m"),
        ({"dt_s": -0.005}, "dt_s"),
        ({"gravity_m_s2": 0.0}, "gravity_m_s2"),
    ],
)
def test_bad_constructor_inputs_raise(kwargs, name):
    args = {"mass_kg": MASS, "com_height_m": COM_HEIGHT, "dt_s": DT} | kwargs
    with pytest.raises(ValueError, match=name):
        BalanceStabilizer(**args)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"wrench_filter_time_s": 0.0},
        {"zmp_filter_time_s": -0.1},
        {"zmp_integral_gain_per_s": -0.5},
        {"max_offset_m": 0.0},
        {"max_offset_m": float("inf")},
        {"zmp_integral_gain_per_s": float("nan")},
        {"gain": 1.0},
    ],
)
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(pydantic.ValidationError):
        StabilizerConfig(**kwargs)


def test_config_is_frozen():
    with pytest.raises(pydantic.ValidationError):
        DEFAULT_CONFIG.max_offset_m = 1.0  # type: ignore[misc]


def test_disabled_returns_zeros():
    stabilizer = make(StabilizerConfig(enabled=False))
    run = simulate(
        stabilizer, 1.0, lambda t: pull_forward(60, 0.6), lambda t: np.array([0.03, 0.03])
    )
    np.testing.assert_array_equal(run.offset, 0.0)
    np.testing.assert_array_equal(run.rate, 0.0)
    with pytest.raises(ValueError, match="zmp_ref_xy_m"):
        stabilizer.update([np.nan, 0.0], P_REF, [])


def test_reset_and_read_only_properties():
    stabilizer = make()
    simulate(stabilizer, 1.0, lambda t: pull_forward(60, 0.6), lambda t: np.array([0.02, 0.0]))
    assert np.max(np.abs(stabilizer.offset_m)) > 0.01
    copy = stabilizer.offset_m
    copy[:] = 1.0
    assert np.max(np.abs(stabilizer.offset_m)) < 1.0
    np.testing.assert_allclose(
        stabilizer.offset_m, stabilizer.feedforward_m + stabilizer.integral_m, atol=1e-15
    )
    stabilizer.reset()
    for value in (
        stabilizer.offset_m,
        stabilizer.feedforward_m,
        stabilizer.integral_m,
        stabilizer.filtered_zmp_error_m,
    ):
        np.testing.assert_array_equal(value, ZERO2)
    offset, rate = stabilizer.update(P_REF, P_REF, [])
    np.testing.assert_array_equal(offset, ZERO2)
    np.testing.assert_array_equal(rate, ZERO2)


# --- the feed-forward in the plan -----------------------------------------------------------


def test_with_the_lean_in_the_plan_the_offset_leaves_it_out_and_the_sum_is_the_same():
    """With ``plan_feedforward`` an ideal generator plans the CoM at P_REF + plan_lean_m and
    the stabilizer adds its offset: the commanded CoM, step by step, is the one the
    stabilizer alone commands, and the offset is the integral only (near zero: the model
    explains the measured ZMP). The lean sits at the clip where the feed-forward passes it."""
    pull = pull_forward(60.0, 0.6)
    big = pull_forward(600.0, 0.9)  # a lean of 9.5 cm: past the 7 cm limit

    def wrenches_at(t):
        return [] if t < 0.5 else pull if t < 8.0 else big

    alone = simulate(make(), 14.0, wrenches_at)
    planned = BalanceStabilizer(MASS, COM_HEIGHT, DT, DEFAULT_CONFIG, G, plan_feedforward=True)
    steps = round(14.0 / DT)
    c_prev = c_prev2 = P_REF.copy()
    offset = lean = ZERO2.copy()
    total = np.zeros((steps, 2))
    offsets = np.zeros((steps, 2))
    for n in range(steps):
        c = P_REF + lean + offset
        c_acc = (c - 2 * c_prev + c_prev2) / DT**2
        c_prev2, c_prev = c_prev, c
        wrenches = wrenches_at(n * DT)
        offset, _ = planned.update(P_REF, cart_table_zmp(c, c_acc, wrenches), wrenches)
        lean = planned.plan_lean_m
        total[n], offsets[n] = lean + offset, offset
    np.testing.assert_allclose(total, alone.offset, atol=1e-12)
    limit = DEFAULT_CONFIG.max_offset_m
    np.testing.assert_allclose(planned.plan_lean_m, [-limit, 0.0], atol=1e-12)
    assert np.max(np.abs(offsets)) < 1e-3
    # Without the option there is no lean to plan.
    assert np.all(make().plan_lean_m == 0.0)
