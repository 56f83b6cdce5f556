"""What fixes a generated solver of the hierarchy, and its interface.

A generated solver (:mod:`.formulation`, compiled by :mod:`.codegen`) is fixed to a
:class:`SolverStructure`: n, the levels' dimensions m_1..m_L, weighted or not, limited or not,
and the pseudo-inverse's constants per level. The structure names the generated functions'
inputs (:meth:`SolverStructure.input_shapes`) and the factorization's outputs
(:func:`factor_outputs`), which the formulation builds and the runtime solvers (:mod:`.solvers`)
hold buffers for, and its :meth:`SolverStructure.key` names the compiled library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.pinv import PinvOptions

FUNCTION_NAME: str = "tw_sot"
"""Name of the generated C function (and prefix of its helpers)."""

OUTPUTS: tuple[str, str] = ("qdot", "qdot_levels")
"""The generated function's outputs: q̇ (n,) and its parts [q̇_0, Δ_1, …, Δ_L] (n, L + 1),
the clamped level's and each level's increment (they sum to q̇; :mod:`.limits` scales the
levels into the speed limits with the ``scale`` input)."""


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


def factor_outputs(structure: SolverStructure) -> list[str]:
    """The names of the factorization's outputs (:func:`.formulation.build_functions`), in
    order: per level i, ``jac_u_i`` = J'_i T' (m_i, n), ``limited_i`` = J̃_i (m_i, n) and its
    velocity filter (``filter_i``, (m_i, m_i): F_i, or the damped inverse; the last level
    without damping: ``reg_inv_i`` = R_i and ``gram_i`` = G_i, as it applies f(G) = g G g to
    its residual only), then ``edot_free`` (M, 1) = ė − J q̇_0, ``q0`` (n, 1) with limits and
    ``factor`` (n, n, upper triangular) = T' if weighted. Each is passed in CasADi's sparse
    storage (its nonzeros, column by column), so that the application (``tw_sot_apply``)
    computes with the same sparsity, hence the same operations, as the whole solve in one
    graph."""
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
