"""Pure-numpy reference of the hierarchical solver (eq. (3), (5)), for tests and as a fallback.

For levels i = 1..L with Jacobians J_i (m_i, n), reference velocities ė*_i (m_i,) and
activations a_i ∈ [0, 1], with q̇_0 = 0 and P_0 = I (eq. (3) of the paper)::

    J̃_i = J_i P_{i−1}                                   (the limited Jacobian)
    J̃_i^# = W⁻¹ J̃_iᵀ f(J̃_i W⁻¹ J̃_iᵀ)                     (eq. (5), rank-thresholded, .pinv)
    q̇_i = q̇_{i−1} + a_i J̃_i^# (ė*_i − J_i q̇_{i−1})
    P_i = P_{i−1} − a_i J̃_i^# J̃_i

and q̇ = q̇_L. With joint limits (:mod:`.limits`), the clamped degrees of freedom C come
first, as an exact level above every task (S_C the rows of I selected by C, v_C their bound)::

    q̇_0 = S_C^# v_C,   P_0 = I − S_C^# S_C,   S_C^# = W⁻¹S_Cᵀ (S_C W⁻¹ S_Cᵀ)⁻¹

(never rank-deficient: S_C W⁻¹ S_Cᵀ is a principal block of W⁻¹), and the clamping loop of
:func:`.limits.clamping_loop` chooses C. f(G) is evaluated
spectrally here (``numpy.linalg.eigh``); the generated solver (:mod:`.codegen`) evaluates the
same law differently (a Cholesky factor of W, the recursion in the coordinates u = L_Wᵀ q̇ where
the projectors are symmetric, and f by Cholesky and Horner), so equality of the two checks
both. Every increment is computed as W⁻¹J̃ᵀ·(…), the limited Jacobian applied last, so that
round-off in (…) stays in the range of P_{i−1} and cannot leak into the higher tasks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray
from sides.slave.sot.limits import ClampResult, JointLimits, clamping_loop
from sides.slave.sot.pinv import PinvOptions, gram_filter


def solve_hierarchy(
    jacobians: Sequence[ArrayLike],
    edots: Sequence[ArrayLike],
    activations: Sequence[float] | None = None,
    weight: ArrayLike | None = None,
    options: PinvOptions | Sequence[PinvOptions] | None = None,
    limits: JointLimits | None = None,
    position: ArrayLike | None = None,
) -> FloatArray:
    """q̇ of the hierarchy (highest priority first), by the recursion of the module.

    Args:
        jacobians: J_i (m_i, n), highest priority first.
        edots: ė*_i (m_i,).
        activations: a_i ∈ [0, 1] (default all 1).
        weight: W (n, n), symmetric positive definite (e.g. the inertia A), or None for I.
        options: the pseudo-inverse's σ_min and order, for every level or one per level.
        limits: the joint limits, kept as the top level by the clamping loop, or None.
        position: the degrees of freedom's positions (n,), needed with ``limits``.

    Returns:
        q̇ (n,).
    """
    return solve_hierarchy_limited(
        jacobians, edots, activations, weight, options, limits, position
    ).qdot


def solve_hierarchy_limited(
    jacobians: Sequence[ArrayLike],
    edots: Sequence[ArrayLike],
    activations: ArrayLike | None = None,
    weight: ArrayLike | None = None,
    options: PinvOptions | Sequence[PinvOptions] | None = None,
    limits: JointLimits | None = None,
    position: ArrayLike | None = None,
) -> ClampResult:
    """:func:`solve_hierarchy`, with what the clamping loop did (one solve without limits)."""
    if len(jacobians) != len(edots):
        raise DimensionError("solve_hierarchy: as many Jacobians as reference velocities")
    if not jacobians:
        raise DimensionError("solve_hierarchy: no level")
    n = np.asarray(jacobians[0]).shape[1]
    acts = np.ones(len(jacobians)) if activations is None else np.asarray(activations, float)
    w_inv = np.eye(n) if weight is None else np.linalg.inv(np.asarray(weight, float))
    levels = []
    for jac_in, edot_in in zip(jacobians, edots, strict=True):
        jac = np.asarray(jac_in, dtype=np.float64)
        edot = np.asarray(edot_in, dtype=np.float64).reshape(-1)
        if jac.ndim != 2 or jac.shape[1] != n or edot.shape != (jac.shape[0],):
            raise DimensionError(f"solve_hierarchy: level of shapes {jac.shape}, {edot.shape}")
        levels.append((jac, edot))
    opts = _per_level(options, len(levels))

    def solve(
        mask: FloatArray, target: FloatArray, scales: FloatArray, same_clamps: bool = False
    ) -> FloatArray:
        del same_clamps  # every solve from scratch
        return _recursion(levels, acts, w_inv, opts, mask, target, scales)

    if limits is None:
        qdot = solve(np.zeros(n), np.zeros(n), np.ones(len(levels))).sum(axis=1)
        return ClampResult(qdot, np.zeros(n, dtype=bool), 1, True, np.ones(len(levels)))
    if position is None:
        raise DimensionError("solve_hierarchy: limits need the position")
    return clamping_loop(solve, limits, position, len(levels))


def solve_hierarchy_clamped(
    jacobians: Sequence[ArrayLike],
    edots: Sequence[ArrayLike],
    mask: ArrayLike,
    target: ArrayLike,
    activations: Sequence[float] | None = None,
    weight: ArrayLike | None = None,
    options: PinvOptions | Sequence[PinvOptions] | None = None,
) -> FloatArray:
    """q̇ of the hierarchy below the clamped level q̇_j = target_j for mask_j = 1 (one solve of
    the clamping loop; what the generated solver computes with ``clamp_mask`` and
    ``clamp_qdot``)."""
    levels = [
        (np.asarray(j, dtype=np.float64), np.asarray(e, dtype=np.float64).reshape(-1))
        for j, e in zip(jacobians, edots, strict=True)
    ]
    n = levels[0][0].shape[1]
    acts = np.ones(len(levels)) if activations is None else np.asarray(activations, float)
    w_inv = np.eye(n) if weight is None else np.linalg.inv(np.asarray(weight, float))
    columns = _recursion(
        levels,
        acts,
        w_inv,
        _per_level(options, len(levels)),
        np.asarray(mask, dtype=np.float64),
        np.asarray(target, dtype=np.float64),
    )
    return columns.sum(axis=1)


def _recursion(
    levels: Sequence[tuple[FloatArray, FloatArray]],
    acts: FloatArray,
    w_inv: FloatArray,
    opts: Sequence[PinvOptions],
    mask: FloatArray,
    target: FloatArray,
    scales: FloatArray | None = None,
) -> FloatArray:
    """The recursion of the module from the clamped level down, as its parts (n, L + 1):
    column 0 is q̇_0 (the clamped level), column i level i's increment, scaled by s_i (the
    speed limits, :mod:`.limits`: the increment only, not the projector); they sum to q̇."""
    q0, proj = clamped_start(mask, target, w_inv)
    s = np.ones(len(levels)) if scales is None else scales
    parts = np.zeros((q0.size, len(levels) + 1))
    parts[:, 0] = q0
    qdot = q0.copy()
    for i, ((jac, edot), act, opt) in enumerate(zip(levels, acts, opts, strict=True)):
        limited = jac @ proj
        w_inv_lt = w_inv @ limited.T
        lam, vec = np.linalg.eigh(limited @ w_inv_lt)
        filt = (vec * gram_filter(lam, opt)) @ vec.T  # f(G), (m, m): the velocity's
        exact = replace(opt, dls_damping=0.0)
        proj_filt = filt if exact == opt else (vec * gram_filter(lam, exact)) @ vec.T
        parts[:, i + 1] = act * s[i] * (w_inv_lt @ (filt @ (edot - jac @ qdot)))
        qdot += parts[:, i + 1]
        proj = proj - act * (w_inv_lt @ (proj_filt @ limited))  # the projector: exact
    return parts


def _per_level(
    options: PinvOptions | Sequence[PinvOptions] | None, n_levels: int
) -> list[PinvOptions]:
    """One :class:`PinvOptions` per level."""
    if options is None or isinstance(options, PinvOptions):
        return [options or PinvOptions()] * n_levels
    opts = list(options)
    if len(opts) != n_levels:
        raise DimensionError(f"solve_hierarchy: {len(opts)} options for {n_levels} levels")
    return opts


def clamped_start(
    mask: FloatArray, target: FloatArray, w_inv: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(q̇_0, P_0) of the clamped level (module docstring) for the 0/1 ``mask`` and the bound
    velocities ``target`` (n,); (0, I) when nothing is clamped."""
    n = mask.size
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return np.zeros(n), np.eye(n)
    w_inv_st = w_inv[:, idx]  # W⁻¹ S_Cᵀ
    gain = np.linalg.solve(w_inv[np.ix_(idx, idx)], np.eye(idx.size))  # (S_C W⁻¹ S_Cᵀ)⁻¹
    pinv_c = w_inv_st @ gain
    proj = np.eye(n) - pinv_c @ np.eye(n)[idx]
    return pinv_c @ target[idx], proj
