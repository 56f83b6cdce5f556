"""The whole hierarchy (eq. (3), (5)) as one CasADi Function, generated to C and compiled.

For a fixed structure (n, the levels' dimensions m_1..m_L, weighted or not, limited or not),
:func:`build_function` returns ``tw_sot(jacobian, edot, activation[, weight][, clamp_mask,
clamp_qdot]) -> (qdot)`` with

- ``jacobian`` (M, n), M = Σ m_i: the J_i stacked, highest priority first (column-major);
- ``edot`` (M,): the ė*_i stacked; ``activation`` (L,): the a_i; ``scale`` (L,): the s_i of
  the speed limits (:mod:`.limits`), which scale a level's increment but not its projector;
- ``weight`` (n, n): W of eq. (5), symmetric positive definite (the robot passes A);
- ``clamp_mask`` (n,) of 0/1 and ``clamp_qdot`` (n,): the degrees of freedom the joint limits
  fix, and their velocities, an exact level above every task (:mod:`.limits`; the clamping
  loop that chooses them runs in Python around the call);
- ``qdot`` (n,).

The law is that of :mod:`.reference`, computed another way. With W = L Lᵀ (Cholesky) and
T = L⁻ᵀ, q̇ = T u turns the W-weighted problem into the unweighted one in u (J^#_W = T (J T)^#,
eq. (5)), where every projector is symmetric: with J'_i = J_i T, P'_0 = I, u_0 = 0::

    J̃_i = J'_i P'_{i−1},  G_i = J̃_i J̃_iᵀ,  R_i = (G_i + μ²I)⁻¹,
    g_i = R_i(I + μ²R_i(I + …)) (k factors),  F_i = g_i G_i g_i = f(G_i)
    u_i = u_{i−1} + s_i a_i J̃_iᵀ F_i (ė*_i − J'_i u_{i−1}),  P'_i = P'_{i−1} − a_i J̃_iᵀ (F_i J̃_i)

and q̇ = T u_L (f and μ as in :mod:`.pinv`); the last level needs no projector and applies F
to the residual only.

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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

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

CODEGEN_OPTIONS: dict[str, object] = {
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


def build_function(structure: SolverStructure) -> ca.Function:
    """The CasADi Function of the whole hierarchy for ``structure`` (see the module)."""
    n = structure.n_dof
    level_options = structure.level_options()
    inputs = [ca.MX.sym(name, *shape) for name, shape in structure.input_shapes()]
    by_name = {name: sym for (name, _), sym in zip(structure.input_shapes(), inputs, strict=True)}
    act = by_name["activation"]
    jac_all, factor, q0 = clamped_problem(structure, by_name)
    scale = by_name["scale"]
    n_levels = len(structure.level_dims)
    u = ca.MX.zeros(n, 1)
    increments: list[ca.MX] = []  # each level's part of u
    proj: ca.MX | None = None
    row = 0
    last = n_levels - 1
    for level, m in enumerate(structure.level_dims):
        dls = level_options[level].dls_damping
        mu2 = level_options[level].damping ** 2
        order = level_options[level].order
        jac = jac_all[row : row + m, :]
        edot = by_name["edot"][row : row + m]
        if q0 is not None:
            edot = edot - ca.mtimes(by_name["jacobian"][row : row + m, :], q0)
        row += m
        jac_u = jac if factor is None else ca.mtimes(jac, factor)
        limited = jac_u if proj is None else ca.mtimes(jac_u, proj)
        gram = ca.mtimes(limited, limited.T)
        reg_inv = _regularized_inverse_function(m, mu2)(gram)
        residual = edot - ca.mtimes(jac_u, u)

        def tikhonov(
            rhs: ca.MX, reg_inv: ca.MX = reg_inv, mu2: float = mu2, order: int = order
        ) -> ca.MX:
            """g(G) rhs by Horner: x ← R (rhs + μ² x), k times (g of .pinv)."""
            x = ca.mtimes(reg_inv, rhs)
            for _ in range(order - 1):
                x = ca.mtimes(reg_inv, rhs + mu2 * x)
            return x

        damped = _regularized_inverse_function(m, dls**2)(gram) if dls > 0.0 else None
        gain = act[level] * scale[level]
        if level == last:  # only f(G) r is needed: on the vector
            if damped is not None:
                x = ca.mtimes(damped, residual)
            else:
                x = tikhonov(ca.mtimes(gram, tikhonov(residual)))
            increments.append(gain * ca.mtimes(limited.T, x))  # J̃ᵀ applied last
            u = u + increments[-1]
            break
        g_mat = tikhonov(ca.MX.eye(m))
        filt = ca.mtimes(g_mat, ca.mtimes(gram, g_mat))  # f(G) = g G g
        # The velocity through the damped inverse (if any), the projector through the exact
        # one: the lower levels must not finish what the damping (or the scale) left undone.
        vel_filt = filt if damped is None else damped
        increments.append(gain * ca.mtimes(limited.T, ca.mtimes(vel_filt, residual)))
        u = u + increments[-1]
        step = act[level] * ca.mtimes(limited.T, ca.mtimes(filt, limited))
        proj = (ca.MX.eye(n) - step) if proj is None else proj - step
    parts = ca.horzcat(*increments)
    columns = ca.horzcat(
        q0 if q0 is not None else ca.MX.zeros(n, 1),
        parts if factor is None else ca.mtimes(factor, parts),
    )
    qdot = ca.mtimes(columns, ca.MX.ones(n_levels + 1, 1))
    return ca.Function(
        FUNCTION_NAME,
        inputs,
        [qdot, columns],
        [n for n, _ in structure.input_shapes()],
        list(OUTPUTS),
    )


# --- evaluation -----------------------------------------------------------------------------


class Solver(ABC):
    """A solver of one structure with preallocated buffers: fill :attr:`inputs`, call
    :meth:`evaluate`, read :attr:`output`.

    Attributes:
        structure: what it solves.
        inputs: one contiguous float64 array per input (column-major for matrices), by name.
        output: q̇ (n,), overwritten by each :meth:`evaluate`.
        columns: [q̇_0, Q_1, …, Q_L] (n, L + 1), column-major, overwritten likewise.
    """

    def __init__(self, structure: SolverStructure) -> None:
        """Allocate the buffers of ``structure``."""
        self.structure: SolverStructure = structure
        self.inputs: dict[str, np.ndarray] = {
            name: np.zeros(shape, order="F") for name, shape in structure.input_shapes()
        }
        self.inputs["activation"][:] = 1.0
        self.inputs["scale"][:] = 1.0
        self.output: FloatArray = np.zeros(structure.n_dof)
        self.columns: FloatArray = np.zeros(
            (structure.n_dof, len(structure.level_dims) + 1), order="F"
        )

    @abstractmethod
    def evaluate(self) -> FloatArray:
        """Solve with the current inputs; returns :attr:`output` (the same array each time)."""

    @property
    @abstractmethod
    def backend(self) -> str:
        """``"c"`` (compiled) or ``"casadi"`` (CasADi's virtual machine)."""


class CompiledSolver(Solver):
    """The generated C, called through ctypes with pointers fixed once (no per-call work)."""

    def __init__(self, structure: SolverStructure, library: Path) -> None:
        """Load ``library`` (a compiled :func:`build_function`) and allocate its work arrays."""
        super().__init__(structure)
        self.library: Path = library
        lib = ctypes.CDLL(str(library))
        self._lib = lib
        work = getattr(lib, f"{FUNCTION_NAME}_work")
        work.restype = ctypes.c_int
        sizes = [CASADI_INT() for _ in range(4)]
        if work(*(ctypes.byref(s) for s in sizes)) != 0:
            raise BuildError(f"{library}: {FUNCTION_NAME}_work failed")
        n_arg, n_res, n_iw, n_w = (max(int(s.value), 1) for s in sizes)
        self._iw = np.zeros(n_iw, dtype=np.int64)
        self._w = np.zeros(n_w, dtype=np.float64)
        ptr = ctypes.POINTER(ctypes.c_double)
        self._arg = (ptr * n_arg)()
        for i, arr in enumerate(self.inputs.values()):
            self._arg[i] = arr.ctypes.data_as(ptr)
        self._res = (ptr * n_res)()
        self._res[0] = self.output.ctypes.data_as(ptr)
        self._res[1] = self.columns.ctypes.data_as(ptr)
        self._fn = getattr(lib, FUNCTION_NAME)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._call_args = (
            ctypes.addressof(self._arg),
            ctypes.addressof(self._res),
            self._iw.ctypes.data,
            self._w.ctypes.data,
            0,
        )

    @property
    def backend(self) -> str:
        """``"c"``."""
        return "c"

    def evaluate(self) -> FloatArray:
        """One call of the C function on the buffers."""
        if self._fn(*self._call_args) != 0:
            raise BuildError(f"{self.library}: {FUNCTION_NAME} returned an error")
        return self.output


class CasadiSolver(Solver):
    """The same Function evaluated by CasADi (``Function.buffer()``: no conversion per call)."""

    def __init__(self, structure: SolverStructure, function: ca.Function | None = None) -> None:
        """``function`` defaults to :func:`build_function` of ``structure``."""
        super().__init__(structure)
        self.function: ca.Function = function or build_function(structure)
        self._buffer, self._eval = self.function.buffer()
        for i, arr in enumerate(self.inputs.values()):
            self._buffer.set_arg(i, memoryview(arr.reshape(-1, order="F")))
        self._buffer.set_res(0, memoryview(self.output))
        self._buffer.set_res(1, memoryview(self.columns.reshape(-1, order="F")))

    @property
    def backend(self) -> str:
        """``"casadi"``."""
        return "casadi"

    def evaluate(self) -> FloatArray:
        """One evaluation by CasADi's virtual machine."""
        self._eval()
        return self.output


@functools.cache
def _package_digest() -> str:
    """SHA-256 of this package's Python sources (part of the generated source's file name)."""
    h = hashlib.sha256(ca.__version__.encode())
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
        generator.add(build_function(structure))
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
