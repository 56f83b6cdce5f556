"""Tasks: a feature with its desired behaviour ė* = −λ e (paper Sec. III-A, eq. (1)–(2)).

A task is the triplet (e, J, ė*) of the paper: the feature gives e and J = ∂e/∂q, the task adds
the reference velocity of the error, an exponential decrease

    ė* = ė_ff − λ e,          λ = ``gain_per_s`` [1/s],

(``ė_ff`` an optional feed-forward, zero by default), so that ė = J q̇ (eq. (1)) follows it.

Optional row weights ω (one per row, > 0) scale the rows of the task, J → diag(√ω) J,
ė* → diag(√ω) ė*: this changes nothing while the task can be met exactly (the equations are
the same), and weights the least-squares compromise when it cannot.

Activation a ∈ [0, 1] (smooth switching, e.g. the hand-height tasks that join while the
robot walks).
The stack's q̇ is the blend of the solutions with and without the task
(:func:`~.stack.blend_activations`)::

    q̇(a) = a q̇(stack with the task) + (1 − a) q̇(stack without it)

(multilinear in the activations when several tasks switch at once). It keeps the higher tasks
exact, because both solutions meet them exactly (the lower task's level only moves in the null
space of the higher ones); it is affine, hence continuous, in a; a = 0 is exactly the stack
without the task and a = 1 the stack with it; and it respects the joint limits, both
solutions doing. Rejected alternatives: scaling J and ė* by a does nothing (the
pseudo-inverse is invariant to it: (aJ)^# (aė*) = J^# ė* for a > 0) until a·σ reaches the
damping threshold, where the task vanishes abruptly; blending inside the recursion
(q̇_i = q̇_{i−1} + a_i Δ_i, P_i = P_{i−1} − a_i J̃_i^# J̃_i, what the solvers compute for a
fractional a) keeps the higher tasks exact and is continuous too, but P_i then shrinks the
task's directions by (1 − a) instead of removing them, and the lower tasks invert that
exactly: their velocity grows like 1/(1 − a) just before a = 1 (measured: a 60× spike of q̇).
The cost of the blend is one more solve per task in transition.

Rank threshold. A task may carry its own σ_min (``rank_threshold``, :mod:`.pinv`) instead of
the stack's: a task a person can drive out of reach (the force-controlled hands) gets a larger
one, so that near its singularity it is damped before its velocity grows like 1/σ, while the
feet and the CoM above it keep the stack's small one and stay exact. Or it takes the damped
least-squares inverse (``damping`` = λ, :mod:`.pinv`): bounded gain 1/(2λ), not exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import Feature, FloatArray

DEFAULT_GAIN_PER_S: float = 1.0
"""λ of ė* = −λ e when none is given [1/s]."""


class Task:
    """A feature, its gain λ and its activation: ``reference_velocity(state) = ė_ff − λ e``.

    Attributes:
        feature: the measure (e, J).
        gain_per_s: λ [1/s], ≥ 0.
        name: the key of the task in a :class:`~.stack.Stack`.
        weights: the row weights ω (m,), or None (all 1).
        feedforward: ė_ff (m,), or None (zero).
        rank_threshold: this task's σ_min, or None (the stack's).
        damping: λ of the damped least-squares inverse for this task (:mod:`.pinv`), or None
            (the exact, rank-thresholded one).
    """

    def __init__(
        self,
        feature: Feature,
        gain_per_s: float = DEFAULT_GAIN_PER_S,
        name: str | None = None,
        weights: ArrayLike | None = None,
        activation: float = 1.0,
        feedforward: ArrayLike | None = None,
        rank_threshold: float | None = None,
        damping: float | None = None,
    ) -> None:
        """``name`` defaults to the feature's class name; see the module for the others."""
        if gain_per_s < 0.0 or not np.isfinite(gain_per_s):
            raise ValueError(f"Task: the gain must be finite and ≥ 0, got {gain_per_s}")
        self.feature: Feature = feature
        self.gain_per_s: float = float(gain_per_s)
        self.name: str = name if name is not None else type(feature).__name__
        self.weights: FloatArray | None = None
        if weights is not None:
            w = feature.check_error(np.array(weights, dtype=np.float64))
            if np.any(w <= 0.0) or not np.isfinite(w).all():
                raise ValueError(f"Task {self.name!r}: weights must be finite and > 0")
            self.weights = w
        self.feedforward: FloatArray | None = (
            None if feedforward is None else feature.check_error(np.array(feedforward, float))
        )
        self._activation: float = 1.0
        self.activation = activation
        if rank_threshold is not None and not (
            np.isfinite(rank_threshold) and rank_threshold > 0.0
        ):
            raise ValueError(f"Task {self.name!r}: rank_threshold must be > 0: {rank_threshold}")
        self.rank_threshold: float | None = rank_threshold
        if damping is not None and not (np.isfinite(damping) and damping > 0.0):
            raise ValueError(f"Task {self.name!r}: damping must be > 0: {damping}")
        self.damping: float | None = damping

    @property
    def dim(self) -> int:
        """m, the number of rows of the task."""
        return self.feature.dim

    @property
    def activation(self) -> float:
        """a ∈ [0, 1]: 1 the task is on, 0 it is as if absent (see the module)."""
        return self._activation

    @activation.setter
    def activation(self, value: float) -> None:
        """Set a; ValueError outside [0, 1]."""
        a = float(value)
        if not 0.0 <= a <= 1.0:
            raise ValueError(f"Task {self.name!r}: activation must be in [0, 1], got {a}")
        self._activation = a

    def reference_velocity(self, state: Any) -> FloatArray:
        """ė* = ė_ff − λ e (eq. (1)–(2) with the exponential decrease of the error)."""
        e = self.feature.check_error(self.feature.compute_error(state))
        edot = -self.gain_per_s * e
        return edot if self.feedforward is None else edot + self.feedforward

    def weighted_rows(self, state: Any) -> tuple[FloatArray, FloatArray]:
        """(diag(√ω) J, diag(√ω) ė*): what the solver receives for this task."""
        jac = self.feature.check_jacobian(self.feature.compute_jacobian(state))
        edot = self.reference_velocity(state)
        if self.weights is None:
            return jac, edot
        root = np.sqrt(self.weights)
        return root[:, None] * jac, root * edot

    def check(self, n_dof: int) -> None:
        """DimensionError if the task's Jacobian does not have ``n_dof`` columns."""
        if self.feature.n_dof != n_dof:
            raise DimensionError(
                f"task {self.name!r} has {self.feature.n_dof} columns, the stack {n_dof}"
            )

    def __repr__(self) -> str:
        """``Task('name', m=…, λ=…, a=…)``."""
        return f"Task({self.name!r}, m={self.dim}, λ={self.gain_per_s:g}/s, a={self.activation:g})"
