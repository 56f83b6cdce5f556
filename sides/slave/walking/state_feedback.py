"""What of a measured state resets a model's: a dead zone about a slow bias estimate, in the
frame of a heading (the online generator's feedback from the measured CoM,
:mod:`.mpc_generator`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.walking.preview import XY_DIM, FloatArray, _finite_array
from sides.slave.walking.stabilizer import check_positive


class StateFeedback:
    """What of the measured CoM state the MPC is reset by, per axis of a horizontal frame
    (forward, lateral: the feet's heading ψ), for one quantity (the position, or the velocity).

    With e = measured − model (world x, y), a slow estimate b of the bias of e (the multibody
    robot's CoM trails the cart-table's by a few centimetres while walking: not a push),

        b ← b + β (e − b),   β = 1 − exp(−dt / τ)        (first-order low-pass, τ = bias time),

    the deviation in the frame d = R(ψ)ᵀ (e − b), the dead zone δ and the gains κ = (κ_f, κ_l),
    the model is moved to model + R(ψ) κ ∘ sign(d) max(|d| − δ, 0): by (a share of) what the
    measurement is off beyond the bias and the dead zone. While the state is being reset, and
    while the caller says so (``hold_bias``), b is held (a push is not a bias). τ = 0
    estimates no bias (b = 0).
    """

    def __init__(
        self,
        dead_zone: float,
        bias_time_s: float,
        dt_s: float,
        gains: tuple[float, float] = (1.0, 1.0),
    ) -> None:
        """``dead_zone`` δ (m or m/s), ``bias_time_s`` τ [s] (0: none), ``dt_s`` the period,
        ``gains`` (κ_f, κ_l) ∈ [0, 1]² the shares of the excess the model is moved by along
        and across the heading."""
        for value, name in ((dead_zone, "dead_zone"), (bias_time_s, "bias_time_s")):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        check_positive(dt_s, "dt_s")
        gain = np.asarray(gains, dtype=np.float64)
        if gain.shape != (XY_DIM,) or not np.all(np.isfinite(gain) & (gain >= 0) & (gain <= 1)):
            raise ValueError(f"gains must be two numbers in [0, 1], got {gains!r}")
        self.gains = gain
        self.dead_zone = float(dead_zone)
        self.bias_gain = 0.0 if bias_time_s == 0.0 else 1.0 - math.exp(-dt_s / bias_time_s)
        self.bias = np.zeros(XY_DIM)
        """b, the estimated bias of measured − model (world x, y)."""

    def reset_value(
        self,
        measured: ArrayLike | None,
        model: ArrayLike,
        hold_bias: bool = False,
        heading_rad: float = 0.0,
    ) -> FloatArray | None:
        """The value to reset the model's ``model`` to (None: no measurement, or nothing
        beyond the dead zone about the bias); the bias is updated unless ``hold_bias`` or a
        reset. ``heading_rad`` ψ: the frame of the gains."""
        if measured is None:
            return None
        base = np.asarray(model, dtype=np.float64)
        error = _finite_array(measured, (XY_DIM,), "measured") - base
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        rotation = np.array([[c, -s], [s, c]])
        deviation = rotation.T @ (error - self.bias)
        beyond = np.sign(deviation) * np.maximum(np.abs(deviation) - self.dead_zone, 0.0)
        if not (beyond != 0.0).any():
            if not hold_bias:
                self.bias += self.bias_gain * (error - self.bias)
            return None
        excess = rotation @ (self.gains * beyond)
        return base + excess if (excess != 0.0).any() else None
