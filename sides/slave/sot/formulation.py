"""The whole hierarchy (eq. (3), (5)) as CasADi Functions, the maths the C is generated from.

For a fixed structure (n, the levels' dimensions m_1..m_L, weighted or not, limited or not),
:func:`build_functions` returns two Functions that solve the hierarchy one after the other,
``tw_sot_factor(jacobian, edot, activation[, weight][, clamp_mask, clamp_qdot]) ->
factorization`` and ``tw_sot_apply(activation, scale, factorization) -> (qdot,
qdot_levels)``, with

- ``jacobian`` (M, n), M = Σ m_i: the J_i stacked, highest priority first (column-major);
- ``edot`` (M,): the ė*_i stacked; ``activation`` (L,): the a_i; ``scale`` (L,): the s_i of
  the speed limits (:mod:`.limits`), which scale a level's increment but not its projector;
- ``weight`` (n, n): W of eq. (5), symmetric positive definite (the robot passes A);
- ``clamp_mask`` (n,) of 0/1 and ``clamp_qdot`` (n,): the degrees of freedom the joint limits
  fix, and their velocities, an exact level above every task (:mod:`.limits`; the clamping
  loop that chooses them runs in Python around the calls);
- ``qdot`` (n,) and ``qdot_levels`` (n, L + 1), its parts [q̇_0, Δ_1, …, Δ_L].

The factorization is everything the scales do not change (T', q̇_0, per level J'_i, J̃_i
and its filter F_i: O(M n²), the cost of a solve); the application is the increments'
recursion and q̇ (O(M n + n² L), a tenth of it). The clamping loop's re-solves that only
rescale a level (:mod:`.limits`) call the application alone. Both are the one graph of the
whole solve cut in two, with the same operations on the same sparsities, so that the two
calls give the bits of one call of the uncut graph (tested).

The law is that of :mod:`.reference`, computed another way. With W = L Lᵀ (Cholesky) and
T = L⁻ᵀ, q̇ = T u turns the W-weighted problem into the unweighted one in u (J^#_W = T (J T)^#,
eq. (5)), where every projector is symmetric: with J'_i = J_i T, P'_0 = I, u_0 = 0::

    J̃_i = J'_i P'_{i−1},  G_i = J̃_i J̃_iᵀ,  R_i = (G_i + μ²I)⁻¹,
    g_i = R_i(I + μ²R_i(I + …)) (k factors),  F_i = g_i G_i g_i = f(G_i)
    u_i = u_{i−1} + s_i a_i J̃_iᵀ F_i (ė*_i − J'_i u_{i−1}),  P'_i = P'_{i−1} − a_i J̃_iᵀ (F_i J̃_i)

and q̇ = T u_L (f and μ as in :mod:`.pinv`); the last level needs no projector and applies F
to the residual only. ``tw_sot_factor`` computes J'_i, J̃_i, F_i (and the P'_i to get them),
``tw_sot_apply`` the u_i.

The clamped level (the joint limits, :mod:`.limits`) is solved by elimination, not by one more
projector: with C the clamped degrees of freedom at velocities v_C and F the free ones, the
least W-norm q̇ with q̇_C = v_C is q̇_0 = (−W_FF⁻¹ W_FC v_C, v_C), and every task below then
moves only F with the metric W_FF (the W-orthogonal complement of the clamped rows; the
projection form of :mod:`.reference` gives the same q̇, the tests check it). In fixed
dimensions, with D_C = diag(mask) and D_F = I − D_C: the tasks see J' = J D_F (the clamped
columns zeroed), ė' = ė − J q̇_0 and W' = D_F W D_F + D_C (positive definite, block-diagonal:
W_FF and the identity), and q̇ = q̇_0 + T' u_L. It costs products of O(M n + n²), and a second
Cholesky factor of W' (n³/3) only in the weighted case.

The dense products are MX matrix products (compact C with loops, fast to
compile); the factorizations (Cholesky of W and its triangular inverse, (G + μ²I)⁻¹ per level)
are small SX functions, inlined as straight-line C. A fully symbolic SX graph of the robot's
stack has 8·10⁵ instructions (30 MB of C, minutes of gcc): measured, and not used.

:mod:`.codegen` generates, compiles and caches their C; :mod:`.solvers` calls it (or, without
a compiler, evaluates these Functions).
"""

from __future__ import annotations

import functools

import casadi as ca

from sides.slave.sot.structure import FUNCTION_NAME, OUTPUTS, SolverStructure, factor_outputs

# --- SX factorizations ----------------------------------------------------------------------


def _cholesky_sx(a: ca.SX, m: int) -> list[list[ca.SX]]:
    """Lower Cholesky factor of the SX (m, m) matrix ``a`` (no pivoting), as rows of scalars."""
    low: list[list[ca.SX]] = [[ca.SX(0)] * m for _ in range(m)]
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s = s - low[j][k] * low[j][k]
        d = ca.sqrt(s)
        low[j][j] = d
        inv = 1.0 / d
        for i in range(j + 1, m):
            t = a[i, j]
            for k in range(j):
                t = t - low[i][k] * low[j][k]
            low[i][j] = t * inv
    return low


def _lower_inverse_sx(low: list[list[ca.SX]], m: int) -> ca.SX:
    """The inverse of the lower triangular ``low`` (forward substitution), lower-triangular."""
    inv = [[ca.SX(0)] * m for _ in range(m)]
    for i in range(m):
        inv[i][i] = 1.0 / low[i][i]
    for j in range(m):
        for i in range(j + 1, m):
            s = ca.SX(0)
            for k in range(j, i):
                s = s + low[i][k] * inv[k][j]
            inv[i][j] = -s * inv[i][i]
    rows, cols = zip(*[(i, j) for j in range(m) for i in range(j, m)], strict=True)
    sp = ca.Sparsity.triplet(m, m, list(rows), list(cols))
    out = ca.SX(sp, 0)
    for i, j in zip(rows, cols, strict=True):
        out[i, j] = inv[i][j]
    return out


@functools.cache
def _weight_factor_function(n: int) -> ca.Function:
    """``W (n, n) -> T = L⁻ᵀ`` (upper triangular), W = L Lᵀ."""
    w = ca.SX.sym("W", n, n)
    return ca.Function("tw_sot_weight_factor", [w], [_lower_inverse_sx(_cholesky_sx(w, n), n).T])


@functools.cache
def _regularized_inverse_function(m: int, damping2: float) -> ca.Function:
    """``G (m, m) -> R = (G + μ²I)⁻¹`` by Cholesky, μ² = ``damping2``."""
    g = ca.SX.sym("G", m, m)
    inv_low = _lower_inverse_sx(_cholesky_sx(g + damping2 * ca.SX.eye(m), m), m)
    return ca.Function(f"tw_sot_reg_inverse_{m}", [g], [ca.densify(ca.mtimes(inv_low.T, inv_low))])


def clamped_problem(
    structure: SolverStructure, by_name: dict[str, ca.MX]
) -> tuple[ca.MX, ca.MX | None, ca.MX | None]:
    """(J', T', q̇_0) of the tasks below the clamped level (module docstring): the clamped
    columns of J zeroed, T' = L'⁻ᵀ of W' = D_F W D_F + D_C = L'L'ᵀ, and q̇_0 (the clamped dofs
    at v_C, the free ones at −W_FF⁻¹ W_FC v_C = −(W')⁻¹ D_F W v; the tasks then see
    ė' = ė − J q̇_0); without limits (J, T, None). T' is None when not weighted."""
    jac = by_name["jacobian"]
    n = structure.n_dof
    weight = by_name.get("weight")
    if not structure.limited:
        factor = None if weight is None else _weight_factor_function(n)(weight)
        return jac, factor, None
    mask = by_name["clamp_mask"]
    free = 1.0 - mask
    v = mask * by_name["clamp_qdot"]
    factor = None
    q0 = v
    if weight is not None:
        reduced = weight * ca.mtimes(free, free.T) + ca.diag(mask)
        factor = _weight_factor_function(n)(reduced)  # (W')⁻¹ = T' T'ᵀ
        q0 = v - ca.mtimes(factor, ca.mtimes(factor.T, free * ca.mtimes(weight, v)))
    jac_free = jac * ca.repmat(free.T, structure.total_rows, 1)
    return jac_free, factor, q0


def _tikhonov(rhs: ca.MX, reg_inv: ca.MX, mu2: float, order: int) -> ca.MX:
    """g(G) rhs by Horner: x ← R (rhs + μ² x), k times (g of :mod:`.pinv`)."""
    x = ca.mtimes(reg_inv, rhs)
    for _ in range(order - 1):
        x = ca.mtimes(reg_inv, rhs + mu2 * x)
    return x


def _factor_function(structure: SolverStructure) -> ca.Function:
    """``tw_sot_factor``: everything of the hierarchy that the speed scales s_i do not
    change (module docstring): T' and q̇_0 of the clamped level, and per level J'_i, the
    limited J̃_i = J'_i P'_{i−1} (the projectors' recursion with the activations) and the
    velocity filter F_i of J̃_i's Gram matrix G_i (or the damped inverse)."""
    n = structure.n_dof
    level_options = structure.level_options()
    shapes = [s for s in structure.input_shapes() if s[0] != "scale"]
    inputs = [ca.MX.sym(name, *shape) for name, shape in shapes]
    by_name = {name: sym for (name, _), sym in zip(shapes, inputs, strict=True)}
    act = by_name["activation"]
    jac_all, factor, q0 = clamped_problem(structure, by_name)
    outputs: list[ca.MX] = []
    edots: list[ca.MX] = []
    proj: ca.MX | None = None
    row = 0
    last = len(structure.level_dims) - 1
    for level, m in enumerate(structure.level_dims):
        dls = level_options[level].dls_damping
        mu2 = level_options[level].damping ** 2
        order = level_options[level].order
        jac = jac_all[row : row + m, :]
        edot = by_name["edot"][row : row + m]
        if q0 is not None:
            edot = edot - ca.mtimes(by_name["jacobian"][row : row + m, :], q0)
        edots.append(edot)
        row += m
        jac_u = jac if factor is None else ca.mtimes(jac, factor)
        limited = jac_u if proj is None else ca.mtimes(jac_u, proj)
        gram = ca.mtimes(limited, limited.T)
        reg_inv = _regularized_inverse_function(m, mu2)(gram)
        damped = _regularized_inverse_function(m, dls**2)(gram) if dls > 0.0 else None
        outputs += [jac_u, limited]
        if level == last:
            outputs += [damped] if damped is not None else [reg_inv, gram]
            break
        g_mat = _tikhonov(ca.MX.eye(m), reg_inv, mu2, order)
        filt = ca.mtimes(g_mat, ca.mtimes(gram, g_mat))  # f(G) = g G g
        # The velocity through the damped inverse (if any), the projector through the exact
        # one: the lower levels must not finish what the damping (or the scale) left undone.
        outputs.append(filt if damped is None else damped)
        step = act[level] * ca.mtimes(limited.T, ca.mtimes(filt, limited))
        proj = (ca.MX.eye(n) - step) if proj is None else proj - step
    outputs.append(ca.vertcat(*edots))
    if q0 is not None:
        outputs.append(q0)
    if factor is not None:
        outputs.append(factor)
    return ca.Function(
        f"{FUNCTION_NAME}_factor",
        inputs,
        outputs,
        [name for name, _ in shapes],
        factor_outputs(structure),
    )


def _apply_function(structure: SolverStructure, factorization: ca.Function) -> ca.Function:
    """``tw_sot_apply``: the increments and q̇ from the factorization (module docstring),
    with u_0 = 0::

        Δ_i = s_i a_i J̃_iᵀ F_i (ė'_i − J'_i u_{i−1}),   u_i = u_{i−1} + Δ_i,
        [q̇_0, T' Δ_1, …, T' Δ_L],   q̇ = q̇_0 + T' u_L,

    O(M n + n² L) products: what a re-solve with other speed scales (:mod:`.limits`) costs.
    Its inputs have the sparsity of ``factorization``'s outputs."""
    n = structure.n_dof
    level_options = structure.level_options()
    act = ca.MX.sym("activation", len(structure.level_dims), 1)
    scale = ca.MX.sym("scale", len(structure.level_dims), 1)
    factored = {
        name: ca.MX.sym(name, factorization.sparsity_out(i))
        for i, name in enumerate(factor_outputs(structure))
    }
    factor = factored.get("factor")
    q0 = factored.get("q0")
    u = ca.MX.zeros(n, 1)
    increments: list[ca.MX] = []  # each level's part of u
    row = 0
    last = len(structure.level_dims) - 1
    for level, m in enumerate(structure.level_dims):
        jac_u, limited = factored[f"jac_u_{level}"], factored[f"limited_{level}"]
        edot = factored["edot_free"][row : row + m]
        row += m
        residual = edot - ca.mtimes(jac_u, u)
        gain = act[level] * scale[level]
        if f"filter_{level}" in factored:
            x = ca.mtimes(factored[f"filter_{level}"], residual)
        else:  # the last level without damping: f(G) r = g(G) G g(G) r on the vector
            opts = level_options[level]
            reg_inv, mu2 = factored[f"reg_inv_{level}"], opts.damping**2
            inner = _tikhonov(residual, reg_inv, mu2, opts.order)
            x = _tikhonov(ca.mtimes(factored[f"gram_{level}"], inner), reg_inv, mu2, opts.order)
        increments.append(gain * ca.mtimes(limited.T, x))  # J̃ᵀ applied last
        u = u + increments[-1]
        if level == last:
            break
    parts = ca.horzcat(*increments)
    columns = ca.horzcat(
        q0 if q0 is not None else ca.MX.zeros(n, 1),
        parts if factor is None else ca.mtimes(factor, parts),
    )
    qdot = ca.mtimes(columns, ca.MX.ones(len(structure.level_dims) + 1, 1))
    return ca.Function(
        f"{FUNCTION_NAME}_apply",
        [act, scale, *factored.values()],
        [qdot, columns],
        ["activation", "scale", *factored],
        list(OUTPUTS),
    )


def build_functions(structure: SolverStructure) -> tuple[ca.Function, ca.Function]:
    """The hierarchy for ``structure`` as two CasADi Functions (see the module):
    ``tw_sot_factor`` (inputs: :meth:`SolverStructure.input_shapes` but ``scale``; outputs:
    :func:`.structure.factor_outputs`) and ``tw_sot_apply`` (``activation``, ``scale`` and the
    factorization -> ``qdot``, ``qdot_levels``). Applied one after the other they are the
    whole solve, operation for operation; a change of the speed scales alone needs only the
    second."""
    factorization = _factor_function(structure)
    return factorization, _apply_function(structure, factorization)
