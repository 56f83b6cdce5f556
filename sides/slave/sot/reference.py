"""Pure-numpy reference of the hierarchical solver (eq. (3), (5)), for tests and as a fallback.

For levels i = 1..L with Jacobians J_i (m_i, n), reference velocities ė*_i (m_i,) and
activations a_i ∈ [0, 1], with q̇_0 = 0 and P_0 = I (eq. (3) of the paper)::

    J̃_i = J_i P_{i−1}                                   (the limited Jacobian)
    J̃_i^# = W⁻¹ J̃_iᵀ f(J̃_i W⁻¹ J̃_iᵀ)                     (eq. (5), rank-thresholded, .pinv)
    q̇_i = q̇_{i−1} + a_i J̃_i^# (ė*_i − J_i q̇_{i−1})
    P_i = P_{i−1} − a_i J̃_i^# J̃_i

and q̇ = q̇_L, then clamped by the joint limits (:mod:`.limits`) if any. f(G) is evaluated
spectrally here (``numpy.linalg.eigh``); the generated solver (:mod:`.codegen`) evaluates the
same law differently (a Cholesky factor of W, the recursion in the coordinates u = L_Wᵀ q̇ where
the projectors are symmetric, and f by Cholesky and Horner), so equality of the two checks
both. Every increment is computed as W⁻¹J̃ᵀ·(…), the limited Jacobian applied last, so that
round-off in (…) stays in the range of P_{i−1} and cannot leak into the higher tasks.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray
from sides.slave.sot.limits import JointLimits
from sides.slave.sot.pinv import PinvOptions, gram_filter


def solve_hierarchy(
    jacobians: Sequence[ArrayLike],
    edots: Sequence[ArrayLike],
    activations: Sequence[float] | None = None,
    weight: ArrayLike | None = None,
    options: PinvOptions | None = None,
    limits: JointLimits | None = None,
    position: ArrayLike | None = None,
) -> FloatArray:
    """q̇ of the hierarchy (highest priority first), by the recursion of the module.

    Args:
        jacobians: J_i (m_i, n), highest priority first.
        edots: ė*_i (m_i,).
        activations: a_i ∈ [0, 1] (default all 1).
        weight: W (n, n), symmetric positive definite (e.g. the inertia A), or None for I.
        options: the pseudo-inverse's σ_min and order.
        limits: the joint limits to clamp q̇ with, or None.
        position: the degrees of freedom's positions (n,), needed with ``limits``.

    Returns:
        q̇ (n,).
    """
    opts = options or PinvOptions()
    if len(jacobians) != len(edots):
        raise DimensionError("solve_hierarchy: as many Jacobians as reference velocities")
    if not jacobians:
        raise DimensionError("solve_hierarchy: no level")
    n = np.asarray(jacobians[0]).shape[1]
    acts = np.ones(len(jacobians)) if activations is None else np.asarray(activations, float)
    w_inv = np.eye(n) if weight is None else np.linalg.inv(np.asarray(weight, float))
    qdot = np.zeros(n)
    proj = np.eye(n)
    for jac_in, edot_in, act in zip(jacobians, edots, acts, strict=True):
        jac = np.asarray(jac_in, dtype=np.float64)
        edot = np.asarray(edot_in, dtype=np.float64).reshape(-1)
        if jac.ndim != 2 or jac.shape[1] != n or edot.shape != (jac.shape[0],):
            raise DimensionError(f"solve_hierarchy: level of shapes {jac.shape}, {edot.shape}")
        limited = jac @ proj
        w_inv_lt = w_inv @ limited.T
        lam, vec = np.linalg.eigh(limited @ w_inv_lt)
        filt = (vec * gram_filter(lam, opts)) @ vec.T  # f(G), (m, m)
        residual = edot - jac @ qdot
        qdot = qdot + act * (w_inv_lt @ (filt @ residual))
        proj = proj - act * (w_inv_lt @ (filt @ limited))
    if limits is not None:
        if position is None:
            raise DimensionError("solve_hierarchy: limits need the position")
        qdot = limits.clamp(qdot, position)
    return qdot
