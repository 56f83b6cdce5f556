"""Tests of what both pattern generators are (sides/slave/walking/generator.py): the hands'
lean, the time on integer periods."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.generators import DT_S, generator


@pytest.mark.parametrize("kind", ["preview", "mpc"])
def test_a_lean_moves_the_planned_com_and_not_the_zmp_reference(kind: str) -> None:
    """A lean Δc (the stabilizer's against the hands' wrenches) held while standing: the
    planned CoM settles at its rest plus Δc (the cart-table ZMP at p_ref + Δc, where the
    wrenches put the robot's ZMP at p_ref), the returned ZMP reference does not move."""
    lean = np.array([-0.03, 0.01])
    pg, upright = generator(kind), generator(kind)
    for _ in range(round(4.0 / DT_S)):
        ref, still = pg.step(lean_xy_m=lean), upright.step()
    np.testing.assert_allclose(ref.com_m[:2], still.com_m[:2] + lean, atol=2e-3)
    np.testing.assert_allclose(ref.zmp_m, still.zmp_m, atol=1e-12)
    with pytest.raises(ValueError, match="lean_xy_m"):
        pg.step(lean_xy_m=[np.nan, 0.0])
    with pytest.raises(ValueError, match="lean_xy_m"):
        pg.step(lean_xy_m=[0.0, 0.0, 0.0])


@pytest.mark.parametrize("kind", ["preview", "mpc"])
def test_the_generators_time_is_an_integer_count_of_periods(kind: str) -> None:
    """t = k dt exactly after k periods (no running sum), and within 1e-12 s of the running
    sum Σ dt the generator kept before, over 10 s."""
    pg = generator(kind)
    summed = 0.0
    for k in range(1, 2001):
        pg.request(0.1, 0.0, 0.0)
        pg.step()
        summed += DT_S
        assert pg.t_s == k * DT_S
        assert abs(pg.t_s - summed) < 1e-12
