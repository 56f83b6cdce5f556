"""Tests of the online MPC's prediction model (sides/slave/walking/mpc_model.py)."""

from __future__ import annotations

import numpy as np

from sides.slave.walking.mpc_model import prediction_matrices
from sides.slave.walking.preview import cart_table

ZC, G = 0.81, 9.81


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
