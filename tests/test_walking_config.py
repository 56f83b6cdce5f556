"""Tests of the walking's settings (sides/slave/walking/config.py)."""

from __future__ import annotations

import pytest

from tests.support.generators import CONFIG, DT_S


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
    mpc = config.mpc.sampling(config.step_period_s, DT_S)
    assert mpc.mpc_period_s == pytest.approx(mpc_period_s)
    assert mpc.n_samples == n_samples
    assert mpc.n_samples * mpc.mpc_period_s >= 1.6 - 1e-9
    assert mpc.control_period_s == DT_S
    assert mpc.safety_margin_m == CONFIG.mpc.qp.safety_margin_m
