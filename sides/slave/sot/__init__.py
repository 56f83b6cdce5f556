"""The Stack of Tasks of the slave side (paper Sec. III-A, eq. (1)–(3), (5)).

- :mod:`.feature`: :class:`Feature` (e, J), :class:`LinearFeature`, :class:`JointFeature`,
  :class:`ConcatenatedFeature` (several features in one level);
- :mod:`.task`: :class:`Task`, ė* = ė_ff − λ e, row weights, activation;
- :mod:`.stack`: :class:`Stack`, push / pop / up / down / remove and ``solve`` (eq. (3));
- :mod:`.pinv`: the weighted (eq. (5)), rank-thresholded pseudo-inverse;
- :mod:`.limits`: :class:`JointLimits` (velocity dampers) and the clamping loop that keeps
  them as the top-priority level;
- :mod:`.reference`: the pure-numpy solver; the CasADi-generated one: :mod:`.structure` (what
  fixes it), :mod:`.formulation` (the hierarchy as CasADi Functions), :mod:`.codegen` (their C,
  compiled and cached), :mod:`.solvers` (the compiled solver and CasADi's fallback);
- :mod:`.exceptions`.
"""

from sides.slave.sot.codegen import load_solver, precompile
from sides.slave.sot.exceptions import (
    DimensionError,
    DuplicateTaskError,
    SotError,
    StructureError,
    TaskNotFoundError,
)
from sides.slave.sot.feature import ConcatenatedFeature, Feature, JointFeature, LinearFeature
from sides.slave.sot.formulation import build_functions
from sides.slave.sot.limits import ClampResult, JointLimits, clamping_loop
from sides.slave.sot.pinv import PinvOptions, gram_filter, pinv, singular_value_gain
from sides.slave.sot.reference import (
    solve_hierarchy,
    solve_hierarchy_clamped,
    solve_hierarchy_limited,
)
from sides.slave.sot.solvers import CasadiSolver, CompiledSolver, Solver
from sides.slave.sot.stack import Stack
from sides.slave.sot.structure import SolverStructure
from sides.slave.sot.task import Task

__all__ = [
    "CasadiSolver",
    "ClampResult",
    "CompiledSolver",
    "ConcatenatedFeature",
    "DimensionError",
    "DuplicateTaskError",
    "Feature",
    "JointFeature",
    "JointLimits",
    "LinearFeature",
    "PinvOptions",
    "Solver",
    "SolverStructure",
    "SotError",
    "Stack",
    "StructureError",
    "Task",
    "TaskNotFoundError",
    "build_functions",
    "clamping_loop",
    "gram_filter",
    "load_solver",
    "pinv",
    "precompile",
    "singular_value_gain",
    "solve_hierarchy",
    "solve_hierarchy_clamped",
    "solve_hierarchy_limited",
]
