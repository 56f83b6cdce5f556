"""The Stack of Tasks: tasks ordered by priority, one solver for the whole hierarchy
(paper Sec. III-A, eq. (3); sot-core's ``sot`` entity).

The task at the bottom of the stack (level 1, pushed first) has the highest priority; each new
task is pushed below the others and "does not disturb the tasks already in the stack". The
control law is the recursive null-space projection of eq. (3) with the weighted,
rank-thresholded pseudo-inverse of eq. (5) (:mod:`.pinv`)::

    q̇_1 = J_1^# ė*_1,                            P_1 = I − J_1^# J_1
    q̇_i = q̇_{i−1} + (J_i P_{i−1})^# (ė*_i − J_i q̇_{i−1}),
    P_i = P_{i−1} − (J_i P_{i−1})^# (J_i P_{i−1}),   i = 2..L,   q̇ = q̇_L,

with the joint limits (:mod:`.limits`), if the stack has any, as a level above every task
(the clamping loop); tasks in transition
(activation 0 < a < 1) are blended by :func:`blend_activations` (see :mod:`.task`).

Two solvers compute it: ``"numpy"`` (:mod:`.reference`) and ``"generated"`` (:mod:`.codegen`:
one CasADi Function compiled to C, per structure). A generated solver is fixed to a structure
(the tasks' dimensions in order, n, weighted, limited): :meth:`Stack.prepare` builds it (cached
on disk across runs), and :meth:`Stack.solve` never compiles unless ``compile_on_demand``; to
switch tasks on and off mid-run without a compile, keep them all in the stack and use their
activations, or :meth:`Stack.prepare` every structure the run will use beforehand.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.codegen import load_solver
from sides.slave.sot.exceptions import (
    DimensionError,
    DuplicateTaskError,
    StructureError,
    TaskNotFoundError,
)
from sides.slave.sot.feature import FloatArray
from sides.slave.sot.limits import ClampResult, JointLimits, clamping_loop
from sides.slave.sot.pinv import PinvOptions
from sides.slave.sot.reference import solve_hierarchy_limited
from sides.slave.sot.solvers import Solver
from sides.slave.sot.structure import SolverStructure
from sides.slave.sot.task import Task

LOG = logging.getLogger(__name__)

MAX_BLENDED_TASKS: int = 3
"""Most tasks in transition (0 < a < 1) at once: the blend costs 2^p solves."""

SolverKind = Literal["numpy", "generated"]
"""Which implementation :meth:`Stack.solve` uses."""


class Stack:
    """Tasks ordered by priority (index 0 = level 1 = highest) and the solver of eq. (3).

    Attributes:
        n_dof: n, the number of generalized velocities.
        weighted: True if :meth:`solve` takes W of eq. (5) (the robot: W = A).
        limits: the joint limits clamping q̇, or None.
        options: σ_min and the filter order of the pseudo-inverse.
        solver: ``"numpy"`` or ``"generated"``.
        compile_on_demand: if True, :meth:`solve` compiles a missing generated solver (with a
            logged warning) instead of raising :class:`StructureError`.
    """

    def __init__(
        self,
        n_dof: int,
        *,
        weighted: bool = False,
        limits: JointLimits | None = None,
        options: PinvOptions | None = None,
        solver: SolverKind = "numpy",
        compile_on_demand: bool = False,
    ) -> None:
        """An empty stack over ``n_dof`` generalized velocities."""
        if n_dof < 1:
            raise DimensionError(f"Stack: n must be ≥ 1, got {n_dof}")
        if limits is not None and limits.n_dof != n_dof:
            raise DimensionError(f"Stack: limits for {limits.n_dof} dofs, the stack has {n_dof}")
        if solver not in ("numpy", "generated"):
            raise ValueError(f"Stack: solver must be 'numpy' or 'generated', got {solver!r}")
        self.n_dof: int = int(n_dof)
        self.weighted: bool = weighted
        self.limits: JointLimits | None = limits
        self.options: PinvOptions = options or PinvOptions()
        self.solver: SolverKind = solver
        self.compile_on_demand: bool = compile_on_demand
        self._tasks: list[Task] = []
        self._solvers: dict[SolverStructure, Solver] = {}
        #: The generated solver of the last :meth:`solve`, with the tasks' (identity, m,
        #: σ_min, λ) it was found for and each task's rows: :meth:`generated_solver` builds
        #: a :class:`SolverStructure` only when one of them changed.
        self._current: (
            tuple[tuple[tuple[int, int, float | None, float | None], ...], Solver] | None
        ) = None
        self._rows: list[slice] = []
        #: What the joint limits did in the last :meth:`solve` (the most clamped of its
        #: blended solves), or None without limits.
        self.last_clamp: ClampResult | None = None

    # --- ordering (sot-core's push / pop / up / down / remove) ------------------------------

    @property
    def levels(self) -> list[Task]:
        """The tasks, highest priority first (a copy)."""
        return list(self._tasks)

    @property
    def names(self) -> list[str]:
        """The tasks' names, highest priority first."""
        return [t.name for t in self._tasks]

    def __len__(self) -> int:
        """The number of levels."""
        return len(self._tasks)

    def __contains__(self, name: object) -> bool:
        """True if a task of that name is in the stack."""
        return any(t.name == name for t in self._tasks)

    def __getitem__(self, name: str) -> Task:
        """The task named ``name``; TaskNotFoundError otherwise."""
        return self._tasks[self.index(name)]

    def index(self, name: str) -> int:
        """The level (0 = highest) of the task ``name``; TaskNotFoundError otherwise."""
        for i, task in enumerate(self._tasks):
            if task.name == name:
                return i
        raise TaskNotFoundError(name)

    def push(self, task: Task) -> None:
        """Add ``task`` at the lowest priority (the top of the stack, in sot-core's words)."""
        task.check(self.n_dof)
        if task.name in self:
            raise DuplicateTaskError(f"a task named {task.name!r} is already in the stack")
        self._tasks.append(task)

    def pop(self) -> Task:
        """Remove and return the lowest-priority task; TaskNotFoundError if empty."""
        if not self._tasks:
            raise TaskNotFoundError("<pop of an empty stack>")
        return self._tasks.pop()

    def remove(self, name: str) -> Task:
        """Remove and return the task ``name``, whatever its level."""
        return self._tasks.pop(self.index(name))

    def up(self, name: str) -> None:
        """Raise the task ``name`` one level in priority (no-op at the highest)."""
        i = self.index(name)
        if i > 0:
            self._tasks[i - 1], self._tasks[i] = self._tasks[i], self._tasks[i - 1]

    def down(self, name: str) -> None:
        """Lower the task ``name`` one level in priority (no-op at the lowest)."""
        i = self.index(name)
        if i < len(self._tasks) - 1:
            self._tasks[i + 1], self._tasks[i] = self._tasks[i], self._tasks[i + 1]

    def clear(self) -> None:
        """Remove every task."""
        self._tasks.clear()

    # --- solving ----------------------------------------------------------------------------

    def structure(self) -> SolverStructure:
        """The structure of the generated solver the stack needs now."""
        if not self._tasks:
            raise StructureError("the stack is empty")
        return SolverStructure(
            self.n_dof,
            tuple(t.dim for t in self._tasks),
            weighted=self.weighted,
            limited=self.limits is not None,
            options=self.options,
            level_thresholds=tuple(
                t.rank_threshold or self.options.rank_threshold for t in self._tasks
            ),
            level_dampings=tuple(t.damping or 0.0 for t in self._tasks),
        )

    def level_options(self) -> list[PinvOptions]:
        """The pseudo-inverse's options of each level (a task's own σ_min, or the stack's)."""
        return self.structure().level_options()

    def prepare(self, structures: list[SolverStructure] | None = None) -> list[Solver]:
        """Build (or load from the cache) the generated solvers of ``structures``, by default
        of the current structure, so that :meth:`solve` never compiles mid-run."""
        wanted = structures if structures is not None else [self.structure()]
        for s in wanted:
            if s not in self._solvers:
                self._solvers[s] = load_solver(s)
        return [self._solvers[s] for s in wanted]

    def generated_solver(self) -> Solver:
        """The generated solver of the current structure (see ``compile_on_demand``)."""
        key = tuple((id(t), t.dim, t.rank_threshold, t.damping) for t in self._tasks)
        current = self._current
        if current is not None and current[0] == key:
            return current[1]
        structure = self.structure()
        solver = self._solvers.get(structure)
        if solver is None:
            if not self.compile_on_demand:
                raise StructureError(
                    f"no generated solver for {structure.key()}: call "
                    "Stack.prepare() before the control loop"
                )
            LOG.warning("Stack of Tasks: compiling a solver for %s mid-run", structure.key())
            solver = self.prepare([structure])[0]
        bounds = np.cumsum([0, *structure.level_dims])
        self._rows = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._current = (key, solver)
        return solver

    def _fill_rows(self, state: Any, jacobian: FloatArray, edot: FloatArray) -> None:
        """J (M, n) and ė* (M,) of every level at ``state`` into the solver's buffers, each
        task's rows in place: ė*_i = ė_ff − λ e_i (:meth:`Task.reference_velocity`, the same
        operations without its temporaries), row weights through :meth:`Task.weighted_rows`."""
        for task, rows in zip(self._tasks, self._rows, strict=True):
            feature = task.feature
            if task.weights is not None:
                jac, task_edot = task.weighted_rows(state)
                jacobian[rows] = jac
                edot[rows] = task_edot
                continue
            jacobian[rows] = feature.check_jacobian(feature.compute_jacobian(state))
            out = edot[rows]
            np.multiply(
                feature.check_error(feature.compute_error(state)), -task.gain_per_s, out=out
            )
            if task.feedforward is not None:
                out += task.feedforward

    def task_rows(self, state: Any) -> tuple[list[FloatArray], list[FloatArray], FloatArray]:
        """(J_i, ė*_i, a_i) of every level at ``state`` (row weights applied)."""
        jacobians, edots = [], []
        for task in self._tasks:
            jac, edot = task.weighted_rows(state)
            jacobians.append(jac)
            edots.append(edot)
        return jacobians, edots, np.array([t.activation for t in self._tasks])

    def solve(
        self, state: Any, *, weight: ArrayLike | None = None, position: ArrayLike | None = None
    ) -> FloatArray:
        """q̇ (n,) of eq. (3) at ``state``.

        Args:
            state: what the tasks' features read (passed to every feature).
            weight: W (n, n) of eq. (5), required if the stack is ``weighted``.
            position: the degrees of freedom's positions (n,), required with ``limits``.

        Returns:
            q̇; with the generated solver, a fresh copy of its output buffer.
        """
        if self.weighted and weight is None:
            raise DimensionError("Stack.solve: a weighted stack needs the weight W")
        if self.limits is not None and position is None:
            raise DimensionError("Stack.solve: a stack with limits needs the position")
        w = weight if self.weighted else None
        self.last_clamp = None
        if self.solver == "numpy":
            jacobians, edots, acts = self.task_rows(state)

            def run(binary: FloatArray) -> FloatArray:
                result = solve_hierarchy_limited(
                    jacobians, edots, binary, w, self.level_options(), self.limits, position
                )
                self._note_clamp(result)
                return result.qdot

            return blend_activations(run, acts)
        solver = self.generated_solver()
        buf = solver.inputs
        self._fill_rows(state, buf["jacobian"], buf["edot"][:, 0])
        acts = np.array([t.activation for t in self._tasks])
        if self.weighted:
            buf["weight"][:] = weight
        limits = self.limits

        def run_generated(binary: FloatArray) -> FloatArray:
            buf["activation"][:, 0] = binary
            if limits is None:
                return solver.evaluate().copy()

            def clamped(
                mask: FloatArray, target: FloatArray, scales: FloatArray, same_clamps: bool
            ) -> FloatArray:
                buf["scale"][:, 0] = scales
                if not same_clamps:  # a new clamped set: a new factorization
                    buf["clamp_mask"][:, 0] = mask
                    buf["clamp_qdot"][:, 0] = target
                    solver.factorize()
                solver.apply()
                return solver.columns

            # not None: solve() raised above for a stack with limits and no position
            result = clamping_loop(clamped, limits, cast(ArrayLike, position), len(self._tasks))
            self._note_clamp(result)
            return result.qdot

        return blend_activations(run_generated, acts)

    def _note_clamp(self, result: ClampResult) -> None:
        """Keep the most clamped result of this solve's blended solves."""
        if self.limits is None:
            return
        last = self.last_clamp
        if (
            last is None
            or result.clamped.sum() > last.clamped.sum()
            or result.level_scales.min() < last.level_scales.min()
            or not result.converged
        ):
            self.last_clamp = result


def blend_activations(
    solve: Callable[[FloatArray], FloatArray], activations: FloatArray
) -> FloatArray:
    """q̇ of the activations a ∈ [0, 1]^L as the multilinear blend of 0/1 solutions.

    With p tasks in transition (0 < a_i < 1), q̇ = Σ_S Π_{i∈S} a_i Π_{i∉S} (1 − a_i) q̇(S) over
    the 2^p subsets S of them switched fully on (the others at their 0 or 1), each q̇(S) a
    plain hierarchy (a task at a = 0 is exactly absent). Affine, hence continuous, in every a;
    the higher, fully active tasks are exact in every q̇(S), hence in the blend; joint limits
    hold in every q̇(S), hence in their convex combination. p ≤ ``MAX_BLENDED_TASKS``: no more
    tasks switch at once (the walking hand heights switch one at a time).
    """
    acts = np.asarray(activations, dtype=np.float64)
    moving = np.flatnonzero((acts > 0.0) & (acts < 1.0))
    if moving.size > MAX_BLENDED_TASKS:
        raise ValueError(f"{moving.size} tasks in transition at once; at most {MAX_BLENDED_TASKS}")
    if moving.size == 0:
        return solve(acts)
    total: FloatArray | None = None
    for mask in itertools.product((0.0, 1.0), repeat=moving.size):
        binary = acts.copy()
        binary[moving] = mask
        on = np.array(mask) > 0.0
        share = float(np.prod(np.where(on, acts[moving], 1.0 - acts[moving])))
        qdot = share * solve(binary)
        total = qdot if total is None else total + qdot
    assert total is not None
    return total
