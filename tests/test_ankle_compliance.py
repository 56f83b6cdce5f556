"""The foot damping and force difference controls (sides.slave.walking.ankle_compliance).

The plant of the damping tests: a stiff ankle whose measured ground moment answers the
reference offset with the stiffness K, τ_m = τ_0 − K Δθ (per row), so that with the
module's law Δθ̇ = A (τ_m − τ_d) − Δθ / T_c the torque error e = τ_m − τ_d (τ_d = 0) obeys

    ė = −K Δθ̇ = −(K A + 1/T_c) e + τ_0 / T_c :

for T_c → ∞ ė = −K A e, the time constant 1 / (K A); with the leak, e settles at
τ_0 / (1 + K A T_c) with the rate K A + 1/T_c.
"""

from __future__ import annotations

import math

import numpy as np
import pydantic
import pytest

from sides.slave.walking.ankle_compliance import (
    PITCH,
    ROLL,
    AnkleCompliance,
    AnkleComplianceConfig,
    desired_cop_m,
    right_share,
    torque_error_nm,
)

DT_S = 0.005
STIFFNESS_NM_PER_RAD = 2000.0
LOAD_N = 570.0
SOLE_HALF_M = np.array([0.1086, 0.069, 0.01])


def _run_plant(
    config: AnkleComplianceConfig, torque0_nm: np.ndarray, seconds: float
) -> list[np.ndarray]:
    """The torque errors τ_m − τ_d (τ_d = 0) of one ankle on the stiff plant over time."""
    ankle = AnkleCompliance(config, DT_S)
    errors = []
    for _ in range(round(seconds / DT_S)):
        offset = ankle.offsets_rad["right"]
        error = torque0_nm - STIFFNESS_NM_PER_RAD * offset
        errors.append(error)
        ankle.step("right", error)
    return errors


def test_torque_error_decays_with_the_stated_time_constant() -> None:
    admittance = 2e-4  # K A = 0.4 /s: the time constant 2.5 s
    config = AnkleComplianceConfig(
        enabled=True, admittance_rad_per_Nms=admittance, return_time_s=1e9, max_offset_rad=1.0
    )
    rate = STIFFNESS_NM_PER_RAD * admittance
    errors = _run_plant(config, np.array([10.0, -20.0]), 3.0 / rate)
    tau_s = 1.0 / rate
    k = round(tau_s / DT_S)
    # After one time constant e = e₀ / e (the discrete steps: within 2 %)
    assert errors[k] == pytest.approx(np.array([10.0, -20.0]) / math.e, rel=0.02)
    assert np.all(np.abs(errors[-1]) < 0.06 * np.array([10.0, 20.0]))


def test_leak_leaves_the_stated_steady_error() -> None:
    admittance, leak_s = 5e-4, 0.2
    config = AnkleComplianceConfig(
        enabled=True, admittance_rad_per_Nms=admittance, return_time_s=leak_s, max_offset_rad=1.0
    )
    e0 = np.array([5.0, 15.0])
    errors = _run_plant(config, e0, 3.0)
    gain = STIFFNESS_NM_PER_RAD * admittance * leak_s
    assert errors[-1] == pytest.approx(e0 / (1.0 + gain), rel=0.02)


def test_offsets_are_clipped_and_return_without_load() -> None:
    config = AnkleComplianceConfig(enabled=True, max_offset_rad=0.01, return_time_s=0.2)
    ankle = AnkleCompliance(config, DT_S)
    for _ in range(400):
        ankle.step("left", np.array([1e4, -1e4]))
    assert ankle.offsets_rad["left"] == pytest.approx([0.01, -0.01])
    for _ in range(round(0.2 / DT_S)):  # one return time without load
        ankle.step("left", None)
    assert ankle.offsets_rad["left"] == pytest.approx(np.array([0.01, -0.01]) / math.e, rel=1e-6)
    assert np.all(ankle.offsets_rad["right"] == 0.0)


def test_cop_ahead_lowers_the_pitch_reference_and_left_raises_the_roll() -> None:
    """A CoP ahead of the desired one: toe up (pitch offset < 0); to its left: roll > 0
    (the foot turns about x, pressing its right edge), module docstring's check."""
    config = AnkleComplianceConfig(enabled=True)
    ankle = AnkleCompliance(config, DT_S)
    sole = np.zeros(3)
    rot = np.eye(3)
    feet = {
        "right": (sole, rot, SOLE_HALF_M, np.array([0.03, 0.0]), LOAD_N),
        "left": (
            sole + np.array([0.0, 0.19, 0.0]),
            rot,
            SOLE_HALF_M,
            np.array([0.0, 0.21]),
            LOAD_N,
        ),
    }
    # The ZMP reference at the right sole point: the right foot's CoP is 3 cm ahead; the left
    # foot's desired CoP is its point nearest to it (its inner edge less the margin).
    out = ankle.update(np.zeros(2), feet)
    assert out["right"][PITCH] < 0.0
    assert out["right"][ROLL] == pytest.approx(0.0)
    wanted_left_y = 0.19 - (SOLE_HALF_M[1] - config.cop_margin_m)
    assert wanted_left_y < 0.21  # its CoP is left of the desired one
    assert out["left"][ROLL] > 0.0


def test_unloaded_foot_only_returns() -> None:
    config = AnkleComplianceConfig(enabled=True)
    ankle = AnkleCompliance(config, DT_S)
    feet = {
        side: (np.zeros(3), np.eye(3), SOLE_HALF_M, np.array([0.05, 0.05]), config.min_load_N / 2)
        for side in ("right", "left")
    }
    out = ankle.update(np.zeros(2), feet)
    assert np.all(out["right"] == 0.0) and np.all(out["left"] == 0.0)


def test_desired_cop_is_the_nearest_point_inside_the_margin() -> None:
    inside = desired_cop_m([0.01, -0.02], SOLE_HALF_M, 0.02)
    assert inside == pytest.approx([0.01, -0.02])
    outside = desired_cop_m([0.5, -0.5], SOLE_HALF_M, 0.02)
    assert outside == pytest.approx([0.1086 - 0.02, -(0.069 - 0.02)])
    assert desired_cop_m([1.0, 1.0], SOLE_HALF_M, 1.0) == pytest.approx([0.0, 0.0])


def test_torque_error_rows() -> None:
    assert torque_error_nm([0.01, 0.02], 500.0) == pytest.approx([10.0, -5.0])


def test_force_difference_lowers_the_foot_that_carries_too_little() -> None:
    """Double support, the ZMP reference on the left sole: the left foot should carry all;
    it carries 100 of 600 N, so Δz (left − right) goes negative at K_f e, then saturates."""
    config = AnkleComplianceConfig(
        enabled=True, force_difference_gain_m_per_ns=1e-4, max_height_offset_m=0.01
    )
    ankle = AnkleCompliance(config, DT_S)
    right, left = np.array([0.0, -0.095, 0.0]), np.array([0.0, 0.095, 0.0])
    feet = {
        "right": (right, np.eye(3), SOLE_HALF_M, right[:2], 500.0),
        "left": (left, np.eye(3), SOLE_HALF_M, left[:2], 100.0),
    }
    ankle.update(left[:2], feet, double_support=True)
    error = (100.0 - 500.0) - 600.0  # measured f_L − f_R less the desired (600 − 0)
    leak_s = config.force_difference_return_s  # the exact step of a held input
    expected = (
        config.force_difference_gain_m_per_ns * error * leak_s * (1 - math.exp(-DT_S / leak_s))
    )
    assert ankle.height_difference_m == pytest.approx(expected, rel=0.01)
    offsets = ankle.height_offsets_m()
    assert offsets["left"] < 0.0 < offsets["right"]
    for _ in range(1000):
        ankle.update(left[:2], feet, double_support=True)
    assert ankle.height_difference_m == pytest.approx(-config.max_height_offset_m)
    for _ in range(round(config.force_difference_return_s / DT_S)):  # single support: returns
        ankle.update(left[:2], feet, double_support=False)
    assert ankle.height_difference_m == pytest.approx(-config.max_height_offset_m / math.e)


def test_right_share() -> None:
    right, left = np.array([0.0, -0.1]), np.array([0.0, 0.1])
    assert right_share([0.0, 0.0], right, left) == pytest.approx(0.5)
    assert right_share([0.3, -0.1], right, left) == pytest.approx(1.0)
    assert right_share([0.0, 0.5], right, left) == pytest.approx(0.0)
    assert right_share([0.0, 0.0], right, right) == pytest.approx(0.5)


def test_config_is_off_by_default_and_validated() -> None:
    assert not AnkleComplianceConfig().enabled
    with pytest.raises(pydantic.ValidationError):
        AnkleComplianceConfig(admittance_rad_per_Nms=0.0)
