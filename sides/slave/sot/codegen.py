"""The whole hierarchy (eq. (3), (5)) as CasADi Functions, generated to C and compiled.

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

:func:`load_solver` writes the C into the build cache, compiles it with
:func:`fmus.cbuild.compile_shared` (cached, keyed by the source's digest; the source's file
name is keyed by the structure and the digest of this package's sources, so an unchanged
structure is a lookup of both) and returns a :class:`CompiledSolver`: the library called
through ctypes with preallocated contiguous numpy buffers, no conversion per call. Without a
compiler it logs a warning and returns a :class:`CasadiSolver`, the same Function evaluated by
CasADi's virtual machine through ``Function.buffer()`` (same buffers, same results).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import tempfile
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, cast

import casadi as ca
import numpy as np

from fmus import cbuild
from fmus.exceptions import BuildError
from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray
from sides.slave.sot.pinv import PinvOptions

LOG = logging.getLogger(__name__)

FUNCTION_NAME: str = "tw_sot"
"""Name of the generated C function (and prefix of its helpers)."""

OUTPUTS: tuple[str, str] = ("qdot", "qdot_levels")
"""The generated function's outputs: q̇ (n,) and its parts [q̇_0, Δ_1, …, Δ_L] (n, L + 1),
the clamped level's and each level's increment (they sum to q̇; :mod:`.limits` scales the
levels into the speed limits with the ``scale`` input)."""

SOURCE_SUBDIR: str = "sot"
"""Sub-directory of the build cache holding the generated C sources."""

CODEGEN_OPTIONS: dict[str, bool | str] = {
    "with_header": False,
    "casadi_real": "double",
    "casadi_int": "long long int",
}
"""Options of the CasADi code generator (``casadi_int`` is C ``long long``)."""

OPTIMIZE_PRAGMA: str = '#pragma GCC optimize("O3")\n'
"""Compiles this file at -O3 whatever ``fmus.cbuild``'s flags (-O2 does not vectorize the
products' loops): part of the source, hence of the build cache's key."""

MULTIVERSION_MACRO: str = (
    "#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)\n"
    '#define TW_SOT_MULTIVERSION __attribute__((target_clones("arch=haswell", "default")))\n'
    "#else\n"
    "#define TW_SOT_MULTIVERSION\n"
    "#endif\n"
)
"""The dense kernels are compiled twice, for AVX2 + FMA and for the baseline, and chosen at
load time (GNU ifunc): the speed of ``-march=native`` without tying the cached library to
the build machine's CPU."""

SOURCE_PREAMBLE: str = (
    "/* Stack of Tasks solver generated by sides.slave.sot.codegen (CasADi). */\n"
    "/* CasADi's internal helpers take (iw, w, mem) whether they use them or not. */\n"
    '#pragma GCC diagnostic ignored "-Wunused-parameter"\n' + OPTIMIZE_PRAGMA + MULTIVERSION_MACRO
)
"""Prepended to the generated C, so that it compiles under ``fmus.cbuild``'s ``-Werror``."""

DENSE_KERNEL_HEAD: str = "void casadi_mtimes_dense(const casadi_real* x"
"""Start of CasADi's dense product helper in the generated C (replaced by
:data:`DENSE_KERNEL`)."""

DENSE_SPARSE_HEAD: str = "void casadi_mtimes_dense_sparse("
"""Start of CasADi's dense × sparse product helper (given :data:`MULTIVERSION_MACRO`)."""

DENSE_KERNEL: str = """TW_SOT_MULTIVERSION
void casadi_mtimes_dense(const casadi_real* restrict x, casadi_int nrow_x, casadi_int ncol_x,
    const casadi_real* restrict y, casadi_int ncol_y, casadi_real* restrict z, casadi_int tr) {
  casadi_int i, j, k;
  if (tr) {
    for (i = 0; i < ncol_y; ++i) {
      const casadi_real* restrict yc = y + i * nrow_x;
      for (j = 0; j < ncol_x; ++j) {
        const casadi_real* restrict xc = x + j * nrow_x;
        casadi_real acc = 0;
        for (k = 0; k < nrow_x; ++k) acc += xc[k] * yc[k];
        z[j + i * ncol_x] += acc;
      }
    }
    return;
  }
  for (i = 0; i < ncol_y; ++i) {
    casadi_real* restrict zc = z + i * nrow_x;
    const casadi_real* restrict yc = y + i * ncol_x;
    for (k = 0; k + 4 <= ncol_x; k += 4) {
      const casadi_real y0 = yc[k], y1 = yc[k + 1], y2 = yc[k + 2], y3 = yc[k + 3];
      const casadi_real* restrict x0 = x + k * nrow_x;
      const casadi_real* restrict x1 = x0 + nrow_x;
      const casadi_real* restrict x2 = x1 + nrow_x;
      const casadi_real* restrict x3 = x2 + nrow_x;
      for (j = 0; j < nrow_x; ++j) zc[j] += (x0[j] * y0 + x1[j] * y1) + (x2[j] * y2 + x3[j] * y3);
    }
    for (; k < ncol_x; ++k) {
      const casadi_real yk = yc[k];
      const casadi_real* restrict xk = x + k * nrow_x;
      for (j = 0; j < nrow_x; ++j) zc[j] += xk[j] * yk;
    }
  }
}
"""
"""z += x y (``tr``: z += xᵀ y), x (nrow_x, ncol_x), y (ncol_x, ncol_y), column-major: CasADi's
``casadi_mtimes_dense`` with the loops reordered so the innermost runs down contiguous columns
(z_{:,i} += Σ_k x_{:,k} y_{k,i}, four k at a time: a quarter of the loads and stores of z)
and vectorizes; the transposed case is a dot product of two columns. Same sums, reassociated."""

CASADI_INT = ctypes.c_longlong
"""ctypes type of ``casadi_int``."""

_PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class SolverStructure:
    """What fixes the generated code: n, the levels' dimensions and the optional inputs.

    Attributes:
        n_dof: n, the number of generalized velocities.
        level_dims: m_1..m_L, highest priority first.
        weighted: True if the solver takes W of eq. (5) (else W = I).
        limited: True if the solver takes the joint limits' clamped level (:mod:`.limits`).
        options: σ_min and the filter order (constants of the generated code).
        level_thresholds: σ_min per level (L values), or () for ``options.rank_threshold``
            on every level.
        level_dampings: the damped least squares' λ per level (L values, 0: the exact
            filter), or () for none.
    """

    n_dof: int
    level_dims: tuple[int, ...]
    weighted: bool = False
    limited: bool = False
    options: PinvOptions = field(default_factory=PinvOptions)
    level_thresholds: tuple[float, ...] = ()
    level_dampings: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        """Normalize ``level_dims`` to a tuple of ints and check the sizes."""
        dims = tuple(int(m) for m in self.level_dims)
        object.__setattr__(self, "level_dims", dims)
        if self.n_dof < 1 or not dims or min(dims) < 1:
            raise DimensionError(
                f"SolverStructure: need n ≥ 1 and levels of m ≥ 1, got n={self.n_dof}, dims={dims}"
            )
        thresholds = tuple(float(t) for t in self.level_thresholds)
        if thresholds and len(thresholds) != len(dims):
            raise DimensionError(
                f"SolverStructure: {len(thresholds)} level thresholds for {len(dims)} levels"
            )
        if all(t == self.options.rank_threshold for t in thresholds):
            thresholds = ()  # the same structure as without them
        object.__setattr__(self, "level_thresholds", thresholds)
        dampings = tuple(float(d) for d in self.level_dampings)
        if dampings and len(dampings) != len(dims):
            raise DimensionError(
                f"SolverStructure: {len(dampings)} dampings for {len(dims)} levels"
            )
        if all(d == 0.0 for d in dampings):
            dampings = ()
        object.__setattr__(self, "level_dampings", dampings)

    def level_options(self) -> list[PinvOptions]:
        """The pseudo-inverse's options of each level, highest priority first."""
        n = len(self.level_dims)
        thresholds = self.level_thresholds or (self.options.rank_threshold,) * n
        dampings = self.level_dampings or (self.options.dls_damping,) * n
        return [
            PinvOptions(t, self.options.order, d) for t, d in zip(thresholds, dampings, strict=True)
        ]

    @property
    def total_rows(self) -> int:
        """M = Σ m_i."""
        return sum(self.level_dims)

    def input_shapes(self) -> list[tuple[str, tuple[int, int]]]:
        """(name, (rows, cols)) of every input of the generated function, in order."""
        n, rows = self.n_dof, self.total_rows
        shapes = [
            ("jacobian", (rows, n)),
            ("edot", (rows, 1)),
            ("activation", (len(self.level_dims), 1)),
            ("scale", (len(self.level_dims), 1)),
        ]
        if self.weighted:
            shapes.append(("weight", (n, n)))
        if self.limited:
            shapes += [("clamp_mask", (n, 1)), ("clamp_qdot", (n, 1))]
        return shapes

    def key(self) -> str:
        """A file-name-safe text naming the structure."""
        dims = "_".join(str(m) for m in self.level_dims)
        opts = f"s{self.options.rank_threshold:.3e}k{self.options.order}".replace(".", "p")
        flags = ("w" if self.weighted else "") + ("l" if self.limited else "")
        if self.level_thresholds:
            opts += "_t" + "_".join(f"{t:.1e}" for t in self.level_thresholds).replace(".", "p")
        if self.level_dampings:
            opts += "_d" + "_".join(f"{d:.1e}" for d in self.level_dampings).replace(".", "p")
        return f"n{self.n_dof}_{dims}_{flags or 'x'}_{opts}".replace("+", "").replace("-", "m")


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


@functools.cache
def _spd_inverse_function(m: int) -> ca.Function:
    """``G (m, m) -> G⁻¹`` by Cholesky (G symmetric positive definite)."""
    g = ca.SX.sym("G", m, m)
    inv_low = _lower_inverse_sx(_cholesky_sx(g, m), m)
    return ca.Function(f"tw_sot_spd_inverse_{m}", [g], [ca.densify(ca.mtimes(inv_low.T, inv_low))])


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


def _factor_outputs(structure: SolverStructure) -> list[str]:
    """The names of the factorization's outputs (:func:`build_functions`), in order: per
    level i, ``jac_u_i`` = J'_i T' (m_i, n), ``limited_i`` = J̃_i (m_i, n) and its velocity
    filter (``filter_i``, (m_i, m_i): F_i, or the damped inverse; the last level without
    damping: ``reg_inv_i`` = R_i and ``gram_i`` = G_i, as it applies f(G) = g G g to its
    residual only), then ``edot_free`` (M, 1) = ė − J q̇_0, ``q0`` (n, 1) with limits and
    ``factor`` (n, n, upper triangular) = T' if weighted. Each is passed in CasADi's sparse
    storage (its nonzeros, column by column), so that :func:`_apply_function` computes with
    the same sparsity, hence the same operations, as the whole solve in one graph."""
    last = len(structure.level_dims) - 1
    out: list[str] = []
    for level, opts in enumerate(structure.level_options()):
        out += [f"jac_u_{level}", f"limited_{level}"]
        if level == last and opts.dls_damping == 0.0:
            out += [f"reg_inv_{level}", f"gram_{level}"]
        else:
            out.append(f"filter_{level}")
    out.append("edot_free")
    if structure.limited:
        out.append("q0")
    if structure.weighted:
        out.append("factor")
    return out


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
        _factor_outputs(structure),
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
        for i, name in enumerate(_factor_outputs(structure))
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
    :func:`_factor_outputs`) and ``tw_sot_apply`` (``activation``, ``scale`` and the
    factorization -> ``qdot``, ``qdot_levels``). Applied one after the other they are the
    whole solve, operation for operation; a change of the speed scales alone needs only the
    second."""
    factorization = _factor_function(structure)
    return factorization, _apply_function(structure, factorization)


# --- evaluation -----------------------------------------------------------------------------


class Solver(ABC):
    """A solver of one structure with preallocated buffers: fill :attr:`inputs`, call
    :meth:`evaluate` (or :meth:`factorize` then :meth:`apply`), read :attr:`output`.

    Attributes:
        structure: what it solves.
        inputs: one contiguous float64 array per input (column-major for matrices), by name.
        factored: the factorization's outputs (:func:`_factor_outputs`, their nonzeros), by
            name, written by :meth:`factorize` and read by :meth:`apply`.
        output: q̇ (n,), overwritten by each :meth:`apply`.
        columns: [q̇_0, Q_1, …, Q_L] (n, L + 1), column-major, overwritten likewise.
    """

    def __init__(self, structure: SolverStructure, factored_nnz: Sequence[int]) -> None:
        """Allocate the buffers of ``structure``; ``factored_nnz``: the nonzeros of each of
        the factorization's outputs (:func:`_factor_outputs`, in order)."""
        self.structure: SolverStructure = structure
        self.inputs: dict[str, np.ndarray] = {
            name: np.zeros(shape, order="F") for name, shape in structure.input_shapes()
        }
        self.inputs["activation"][:] = 1.0
        self.inputs["scale"][:] = 1.0
        names = _factor_outputs(structure)
        if len(factored_nnz) != len(names):
            raise DimensionError(f"{len(factored_nnz)} factorization outputs, expected {names}")
        self.factored: dict[str, np.ndarray] = {
            name: np.zeros(nnz) for name, nnz in zip(names, factored_nnz, strict=True)
        }
        self.output: FloatArray = np.zeros(structure.n_dof)
        self.columns: FloatArray = np.zeros(
            (structure.n_dof, len(structure.level_dims) + 1), order="F"
        )

    def factor_arguments(self) -> list[np.ndarray]:
        """The buffers ``tw_sot_factor`` reads, in order (every input but ``scale``)."""
        return [arr for name, arr in self.inputs.items() if name != "scale"]

    def apply_arguments(self) -> list[np.ndarray]:
        """The buffers ``tw_sot_apply`` reads, in order: activation, scale, the factored."""
        return [self.inputs["activation"], self.inputs["scale"], *self.factored.values()]

    @abstractmethod
    def factorize(self) -> None:
        """The part of the solve the speed scales do not change, from :attr:`inputs` into
        :attr:`factored`."""

    @abstractmethod
    def apply(self) -> FloatArray:
        """q̇ and its parts from :attr:`factored` and the current activations and scales;
        returns :attr:`output` (the same array each time)."""

    def evaluate(self) -> FloatArray:
        """The whole solve with the current inputs (:meth:`factorize`, :meth:`apply`);
        returns :attr:`output`."""
        self.factorize()
        return self.apply()

    @property
    @abstractmethod
    def backend(self) -> str:
        """``"c"`` (compiled) or ``"casadi"`` (CasADi's virtual machine)."""


class _CFunction:
    """One generated C function of a loaded library, its argument and result pointers and
    its work arrays fixed once: a call is one ctypes call without conversions."""

    def __init__(
        self,
        lib: ctypes.CDLL,
        name: str,
        arguments: Sequence[np.ndarray],
        results: Sequence[np.ndarray],
    ) -> None:
        """Bind ``name`` of ``lib`` to the contiguous float64 ``arguments`` and ``results``."""
        self.name: str = name
        work = getattr(lib, f"{name}_work")
        work.restype = ctypes.c_int
        sizes = [CASADI_INT() for _ in range(4)]
        if work(*(ctypes.byref(s) for s in sizes)) != 0:
            raise BuildError(f"{name}_work failed")
        n_arg, n_res, n_iw, n_w = (max(int(s.value), 1) for s in sizes)
        self._iw = np.zeros(n_iw, dtype=np.int64)
        self._w = np.zeros(n_w, dtype=np.float64)
        ptr = ctypes.POINTER(ctypes.c_double)
        self._arg = (ptr * n_arg)()
        for i, arr in enumerate(arguments):
            self._arg[i] = arr.ctypes.data_as(ptr)
        self._res = (ptr * n_res)()
        for i, arr in enumerate(results):
            self._res[i] = arr.ctypes.data_as(ptr)
        self._fn = getattr(lib, name)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._call_args = (
            ctypes.addressof(self._arg),
            ctypes.addressof(self._res),
            self._iw.ctypes.data,
            self._w.ctypes.data,
            0,
        )

    def __call__(self) -> None:
        """One call on the bound buffers."""
        if self._fn(*self._call_args) != 0:
            raise BuildError(f"{self.name} returned an error")


class CompiledSolver(Solver):
    """The generated C, called through ctypes with pointers fixed once (no per-call work)."""

    def __init__(self, structure: SolverStructure, library: Path) -> None:
        """Load ``library`` (the compiled :func:`build_functions`) and bind its buffers."""
        lib = ctypes.CDLL(str(library))
        sparsity = getattr(lib, f"{FUNCTION_NAME}_factor_sparsity_out")
        sparsity.restype = ctypes.POINTER(CASADI_INT)
        sparsity.argtypes = [CASADI_INT]
        n_out = getattr(lib, f"{FUNCTION_NAME}_factor_n_out")
        n_out.restype = CASADI_INT
        nnz = []
        for i in range(int(n_out())):
            # CasADi's compressed sparsity: [rows, cols, colind (cols + 1), row indices], or
            # [rows, cols, 1] for a dense matrix (a column pointer list starts at 0).
            sp = sparsity(i)
            rows, cols = int(sp[0]), int(sp[1])
            nnz.append(rows * cols if int(sp[2]) == 1 else int(sp[2 + cols]))
        super().__init__(structure, nnz)
        self.library: Path = library
        self._lib = lib
        self._factor = _CFunction(
            self._lib,
            f"{FUNCTION_NAME}_factor",
            self.factor_arguments(),
            list(self.factored.values()),
        )
        self._apply = _CFunction(
            self._lib, f"{FUNCTION_NAME}_apply", self.apply_arguments(), [self.output, self.columns]
        )

    @property
    def backend(self) -> str:
        """``"c"``."""
        return "c"

    def factorize(self) -> None:
        """One call of ``tw_sot_factor``."""
        self._factor()

    def apply(self) -> FloatArray:
        """One call of ``tw_sot_apply``."""
        self._apply()
        return self.output


class CasadiBuffer(Protocol):
    """``casadi.FunctionBuffer`` as its binding is called: the stub asks for a ``size`` that
    the binding takes from the buffer it is given."""

    def set_arg(self, i: int, a: memoryview, /) -> None: ...
    def set_res(self, i: int, a: memoryview, /) -> None: ...
    def stats(self) -> dict[str, Any]: ...


def bind_buffer(
    function: ca.Function, args: Sequence[FloatArray], results: Sequence[FloatArray]
) -> tuple[CasadiBuffer, Callable[[], None]]:
    """``function``'s CasADi buffer with its inputs and outputs bound, in place, to the
    nonzeros of ``args`` and ``results`` (contiguous float64 vectors, in the function's
    order), and its evaluation: a call reads and writes those arrays, with no conversion to
    DM. ``arr.data`` is ``memoryview(arr)`` (numpy's stubs give ndarray no ``__buffer__``
    before Python 3.12)."""
    buffer, evaluate = cast("tuple[CasadiBuffer, Callable[[], None]]", function.buffer())
    for i, arr in enumerate(args):
        buffer.set_arg(i, arr.data)
    for i, arr in enumerate(results):
        buffer.set_res(i, arr.data)
    return buffer, evaluate


class CasadiSolver(Solver):
    """The same Functions evaluated by CasADi (``Function.buffer()``: no conversion per call)."""

    def __init__(
        self,
        structure: SolverStructure,
        functions: tuple[ca.Function, ca.Function] | None = None,
    ) -> None:
        """``functions`` default to :func:`build_functions` of ``structure``."""
        functions = functions or build_functions(structure)
        factorization = functions[0]
        nnz = [factorization.nnz_out(i) for i in range(factorization.n_out())]
        super().__init__(structure, nnz)
        self.functions: tuple[ca.Function, ca.Function] = functions
        self._evals: list[tuple[CasadiBuffer, Callable[[], None]]] = []
        for function, args, results in (
            (self.functions[0], self.factor_arguments(), list(self.factored.values())),
            (self.functions[1], self.apply_arguments(), [self.output, self.columns]),
        ):
            flat = [arr.reshape(-1, order="F") for arr in args]
            self._evals.append(
                bind_buffer(function, flat, [arr.reshape(-1, order="F") for arr in results])
            )

    @property
    def backend(self) -> str:
        """``"casadi"``."""
        return "casadi"

    def factorize(self) -> None:
        """The factorization by CasADi's virtual machine."""
        self._evals[0][1]()

    def apply(self) -> FloatArray:
        """The increments and q̇ by CasADi's virtual machine."""
        self._evals[1][1]()
        return self.output


@functools.cache
def _package_digest() -> str:
    """SHA-256 of this package's Python sources (part of the generated source's file name)."""
    h = hashlib.sha256(ca.CasadiMeta.version().encode())
    for path in sorted(_PACKAGE_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def patch_kernels(source: str) -> str:
    """``source`` (CasADi's C) with :data:`DENSE_KERNEL` in place of ``casadi_mtimes_dense``
    and the dense × sparse helper multiversioned; unchanged where a helper is absent."""
    start = source.find(DENSE_KERNEL_HEAD)
    if start >= 0:
        end = source.index("\n}\n", start) + len("\n}\n")
        source = source[:start] + DENSE_KERNEL + source[end:]
    return source.replace(DENSE_SPARSE_HEAD, "TW_SOT_MULTIVERSION\n" + DENSE_SPARSE_HEAD, 1)


def generate_source(structure: SolverStructure, out_dir: Path | None = None) -> Path:
    """Write the C of ``structure`` (once: the name carries structure and package digest)."""
    directory = (out_dir or cbuild.build_dir() / SOURCE_SUBDIR).expanduser()
    digest = hashlib.sha256(f"{structure.key()}:{_package_digest()}".encode()).hexdigest()[:16]
    source = directory / f"{FUNCTION_NAME}_{digest}.c"
    if source.is_file():
        return source
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        generator = ca.CodeGenerator(f"{FUNCTION_NAME}.c", CODEGEN_OPTIONS)
        for function in build_functions(structure):
            generator.add(function)
        generator.generate(f"{tmp}/")
        generated = Path(tmp) / f"{FUNCTION_NAME}.c"
        generated.write_text(SOURCE_PREAMBLE + patch_kernels(generated.read_text()))
        os.replace(generated, source)  # atomic, as in fmus.cbuild
    return source


def load_solver(structure: SolverStructure, allow_fallback: bool = True) -> Solver:
    """The compiled solver of ``structure`` (generated and compiled now unless cached).

    Without a working compiler (:class:`~fmus.exceptions.BuildError`) it logs a warning and
    returns a :class:`CasadiSolver` if ``allow_fallback``, else re-raises.
    """
    try:
        source = generate_source(structure)
        library = cbuild.compile_shared(f"{FUNCTION_NAME}_{structure.key()}", [source])
        return CompiledSolver(structure, library)
    except (BuildError, OSError) as exc:
        if not allow_fallback:
            raise
        LOG.warning(
            "Stack of Tasks: no compiled solver for %s (%s); falling back to CasADi's "
            "own evaluation (slower)",
            structure.key(),
            str(exc).splitlines()[0],
        )
        return CasadiSolver(structure)


def precompile(structures: Sequence[SolverStructure]) -> list[Solver]:
    """:func:`load_solver` of every structure (e.g. at a site's start, before the control
    loop, so that switching between them never compiles mid-run)."""
    return [load_solver(s) for s in structures]
