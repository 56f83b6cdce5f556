"""Features: the measure of a task, e = s − s* and its Jacobian J = ∂e/∂q (paper Sec. III-A).

A feature knows nothing of gains or priorities (those are the :class:`~.task.Task`'s and the
:class:`~.stack.Stack`'s); it maps a robot state to

- the error ``e`` (shape ``(m,)``): the distance of the measure s to its reference s*;
- the Jacobian ``J`` (shape ``(m, n)``), with ė = J q̇ (eq. (1)), q̇ the n generalized
  velocities of the robot (for a humanoid, 6 of the free-flyer + 30 joints).

This module stays independent of any simulator: the features built on the MuJoCo model live in
their own files. Here are the generic ones, usable in tests and as building blocks:

- :class:`LinearFeature`: a constant (or externally updated) ``(J, e)`` pair;
- :class:`JointFeature`: a posture on selected degrees of freedom, e = q_sel − q*, J = selection.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sides.geometry import FloatArray
from sides.slave.sot.exceptions import DimensionError


class Feature(ABC):
    """The measure of a task: ``compute_error(state) -> e (m,)``, ``compute_jacobian(state) ->
    J (m, n)``, with ė = J q̇ (eq. (1)).

    Attributes:
        dim: m, the number of rows of the feature.
        n_dof: n, the number of generalized velocities (columns of J).
    """

    def __init__(self, dim: int, n_dof: int) -> None:
        """``dim`` is m ≥ 1, ``n_dof`` is n ≥ 1."""
        if dim < 1 or n_dof < 1:
            raise DimensionError(f"a feature needs m ≥ 1 and n ≥ 1, got m={dim}, n={n_dof}")
        self.dim: int = int(dim)
        self.n_dof: int = int(n_dof)

    @abstractmethod
    def compute_error(self, state: Any) -> FloatArray:
        """The error e = s(state) − s*, shape ``(m,)``."""

    @abstractmethod
    def compute_jacobian(self, state: Any) -> FloatArray:
        """The Jacobian J = ∂e/∂q at ``state``, shape ``(m, n)``."""

    def check_error(self, e: ArrayLike) -> FloatArray:
        """``e`` as a float64 array of shape ``(m,)``; DimensionError otherwise."""
        if type(e) is np.ndarray and e.dtype == np.float64 and e.shape == (self.dim,):
            return e  # the features' own buffers: nothing to convert
        arr = np.asarray(e, dtype=np.float64).reshape(-1)
        if arr.shape != (self.dim,):
            raise DimensionError(
                f"{type(self).__name__}: error of shape {arr.shape}, expected ({self.dim},)"
            )
        return arr

    def check_jacobian(self, jacobian: ArrayLike) -> FloatArray:
        """``jacobian`` as a float64 array of shape ``(m, n)``; DimensionError otherwise."""
        if (
            type(jacobian) is np.ndarray
            and jacobian.dtype == np.float64
            and jacobian.shape == (self.dim, self.n_dof)
        ):
            return jacobian
        arr = np.asarray(jacobian, dtype=np.float64)
        if arr.shape != (self.dim, self.n_dof):
            raise DimensionError(
                f"{type(self).__name__}: Jacobian of shape {arr.shape}, "
                f"expected ({self.dim}, {self.n_dof})"
            )
        return arr


class LinearFeature(Feature):
    """A feature given directly by its Jacobian and error: e and J do not depend on the state.

    Update them with :meth:`set` (e.g. from a model evaluated elsewhere, once a cycle).
    """

    def __init__(self, jacobian: ArrayLike, error: ArrayLike | None = None) -> None:
        """``jacobian`` is J (m, n); ``error`` is e (m,), zero by default."""
        jac = np.array(jacobian, dtype=np.float64, ndmin=2)
        super().__init__(jac.shape[0], jac.shape[1])
        self._jacobian: FloatArray = jac
        self._error: FloatArray = (
            np.zeros(self.dim) if error is None else self.check_error(np.array(error, float))
        )

    def set(self, jacobian: ArrayLike | None = None, error: ArrayLike | None = None) -> None:
        """Replace J and/or e (same shapes)."""
        if jacobian is not None:
            self._jacobian = self.check_jacobian(np.array(jacobian, dtype=np.float64))
        if error is not None:
            self._error = self.check_error(np.array(error, dtype=np.float64))

    def compute_error(self, state: Any) -> FloatArray:
        """e, whatever the state."""
        del state
        return self._error

    def compute_jacobian(self, state: Any) -> FloatArray:
        """J, whatever the state."""
        del state
        return self._jacobian


def configuration_of(state: Any) -> FloatArray:
    """The configuration vector of ``state``: ``state.q`` if it has one, else ``state`` itself."""
    q = getattr(state, "q", state)
    return np.asarray(q, dtype=np.float64).reshape(-1)


class JointFeature(Feature):
    """Posture on selected degrees of freedom: e = q[q_indices] − q*, J = S (selection).

    ``S`` has one row per selected degree of freedom, with a 1 in the column ``dof_indices[k]``
    of the velocity vector; ``q_indices`` locate the same joints in the configuration vector
    (they differ from the velocity indices on a free-flyer, whose orientation has 4 coordinates
    and 3 velocities). The state is anything with a ``q`` attribute, or the configuration array.
    """

    def __init__(
        self,
        dof_indices: Sequence[int],
        target: ArrayLike,
        n_dof: int,
        q_indices: Sequence[int] | None = None,
    ) -> None:
        """``dof_indices``: the velocity columns; ``target``: q* (rad or m, one per joint);
        ``n_dof``: n; ``q_indices``: the configuration indices (default ``dof_indices``)."""
        idx = np.asarray(dof_indices, dtype=np.int64).reshape(-1)
        super().__init__(idx.size, n_dof)
        if idx.min() < 0 or idx.max() >= n_dof or np.unique(idx).size != idx.size:
            raise DimensionError(f"JointFeature: dof indices must be distinct in [0, {n_dof})")
        self.dof_indices: NDArray[np.int64] = idx
        self.q_indices: NDArray[np.int64] = (
            idx.copy() if q_indices is None else np.asarray(q_indices, dtype=np.int64).reshape(-1)
        )
        if self.q_indices.shape != idx.shape:
            raise DimensionError("JointFeature: q_indices and dof_indices differ in length")
        self.target: FloatArray = self.check_error(np.array(target, dtype=np.float64))
        selection = np.zeros((self.dim, n_dof))
        selection[np.arange(self.dim), idx] = 1.0
        self._selection: FloatArray = selection

    def compute_error(self, state: Any) -> FloatArray:
        """e = q[q_indices] − q*."""
        return configuration_of(state)[self.q_indices] - self.target

    def compute_jacobian(self, state: Any) -> FloatArray:
        """J = S, the constant selection matrix (m, n)."""
        del state
        return self._selection


class ConcatenatedFeature(Feature):
    """Several features as one level: e = [e₁; …; e_k], J = [J₁; …; J_k] (m = Σ m_i).

    Features in one task share its priority: no one of them is solved in the null space of
    another (sot-core's ``FeatureGeneric`` stacking; the paper's task 5, e_fr and e_fl, is one
    such level). Each part keeps its own target; the returned e and J are this feature's
    buffers, overwritten on the next call.

    Attributes:
        parts: the features, in row order.
        slices: the rows of each part in e and J.
    """

    def __init__(self, parts: Sequence[Feature]) -> None:
        """``parts``: at least one feature, all with the same number of columns n."""
        parts = list(parts)
        if not parts:
            raise DimensionError("ConcatenatedFeature: needs at least one feature")
        n_dof = parts[0].n_dof
        if any(p.n_dof != n_dof for p in parts):
            columns = [p.n_dof for p in parts]
            raise DimensionError(f"ConcatenatedFeature: parts have different columns {columns}")
        super().__init__(sum(p.dim for p in parts), n_dof)
        self.parts: list[Feature] = parts
        bounds = np.cumsum([0] + [p.dim for p in parts])
        self.slices: list[slice] = [slice(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._error = np.zeros(self.dim)
        self._jacobian = np.zeros((self.dim, n_dof))

    def compute_error(self, state: Any) -> FloatArray:
        """e = [e₁; …; e_k]."""
        for part, rows in zip(self.parts, self.slices, strict=True):
            self._error[rows] = part.check_error(part.compute_error(state))
        return self._error

    def compute_jacobian(self, state: Any) -> FloatArray:
        """J = [J₁; …; J_k]."""
        for part, rows in zip(self.parts, self.slices, strict=True):
            self._jacobian[rows] = part.check_jacobian(part.compute_jacobian(state))
        return self._jacobian
