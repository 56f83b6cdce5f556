"""The solvers of one structure at run time: preallocated buffers and one call per solve.

:class:`Solver` holds the contiguous float64 buffers of the generated functions' inputs, of
the factorization between the two calls and of q̇ and its parts. :class:`CompiledSolver` calls
the compiled library (:mod:`.codegen`) through ctypes with its pointers fixed once, no
conversion per call; :class:`CasadiSolver`, the fallback without a compiler, evaluates the
same Functions (:mod:`.formulation`) by CasADi's virtual machine through ``Function.buffer()``
(same buffers, same results). :func:`bind_buffer` is that binding, shared with the walking
MPC's QP.
"""

from __future__ import annotations

import ctypes
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, cast

import casadi as ca
import numpy as np

from fmus.exceptions import BuildError
from sides.slave.sot.exceptions import DimensionError
from sides.slave.sot.feature import FloatArray
from sides.slave.sot.formulation import build_functions
from sides.slave.sot.structure import FUNCTION_NAME, SolverStructure, factor_outputs

CASADI_INT = ctypes.c_longlong
"""ctypes type of ``casadi_int``."""


class Solver(ABC):
    """A solver of one structure with preallocated buffers: fill :attr:`inputs`, call
    :meth:`evaluate` (or :meth:`factorize` then :meth:`apply`), read :attr:`output`.

    Attributes:
        structure: what it solves.
        inputs: one contiguous float64 array per input (column-major for matrices), by name.
        factored: the factorization's outputs (:func:`.structure.factor_outputs`, their
            nonzeros), by name, written by :meth:`factorize` and read by :meth:`apply`.
        output: q̇ (n,), overwritten by each :meth:`apply`.
        columns: [q̇_0, Q_1, …, Q_L] (n, L + 1), column-major, overwritten likewise.
    """

    def __init__(self, structure: SolverStructure, factored_nnz: Sequence[int]) -> None:
        """Allocate the buffers of ``structure``; ``factored_nnz``: the nonzeros of each of
        the factorization's outputs (:func:`.structure.factor_outputs`, in order)."""
        self.structure: SolverStructure = structure
        self.inputs: dict[str, np.ndarray] = {
            name: np.zeros(shape, order="F") for name, shape in structure.input_shapes()
        }
        self.inputs["activation"][:] = 1.0
        self.inputs["scale"][:] = 1.0
        names = factor_outputs(structure)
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
        """Load ``library`` (the compiled :func:`.formulation.build_functions`) and bind its
        buffers."""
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
    """``casadi.FunctionBuffer`` as its binding is called (CasADi's type hints ask for a
    ``size`` argument that the binding takes from the buffer it is given)."""

    def set_arg(self, i: int, a: memoryview, /) -> None: ...
    def set_res(self, i: int, a: memoryview, /) -> None: ...
    def stats(self) -> dict[str, Any]: ...


def bind_buffer(
    function: ca.Function, args: Sequence[FloatArray], results: Sequence[FloatArray]
) -> tuple[CasadiBuffer, Callable[[], None]]:
    """``function``'s CasADi buffer with its inputs and outputs bound, in place, to the
    nonzeros of ``args`` and ``results`` (contiguous float64 vectors, in the function's
    order), and its evaluation: a call reads and writes those arrays, with no conversion to
    DM. ``arr.data`` is ``memoryview(arr)`` (numpy's type hints give ndarray no
    ``__buffer__`` before Python 3.12)."""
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
