"""Stepping an FMU at a fixed step with named inputs and outputs: what a site uses.

    master = FmuStepper(MASTER_ADMITTANCE, step_s=0.001, parameters={"K_x": 150.0})
    out = master.step({"f_x": 2.0})          # advances one step, returns every output
    out["x_delta_x"], master.time_s

A site never sees FMI: :class:`FmuStepper` builds the FMU on first use
(:func:`fmus.build.ensure_fmu`), loads it through fmpy (FMI 2.0 by default,
3.0 on request — the same C either way), sets parameters before
initialization, and turns every refused call into an :class:`FmuError`
carrying the message the FMU logged (which names the parameter). The
vector methods (:meth:`FmuStepper.step_vector`) skip the dictionaries for
loops that care about microseconds: they call the FMU's C functions
(``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal``, or the FMI 3.0 ones) directly
through ctypes, with the value references and the value buffers allocated once
(the buffers are shared with numpy, so no value is converted one by one), and
check the returned status themselves; fmpy's per-call wrappers (their logging
hook and argument handling) are only used off the hot path.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3ValueReference
from fmpy.logging import addLoggerProxy

from fmus.build import FmiVersion, ensure_fmu
from fmus.description import ModelSpec
from fmus.exceptions import FmuError

#: Status codes the FMUs return (the same numbers in FMI 2.0 and 3.0).
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal"}
#: The worst status that is not a failure (``fmi2Warning``, ``fmi3Warning``).
_WARNING = 1

_extracted: dict[Path, Path] = {}


def _unzipped(fmu: Path) -> Path:
    """The FMU extracted once per process (removed at exit)."""
    folder = _extracted.get(fmu)
    if folder is None:
        folder = Path(extract(str(fmu), tempfile.mkdtemp(prefix=f"{fmu.stem}-")))
        _extracted[fmu] = folder
        atexit.register(shutil.rmtree, folder, True)
    return folder


_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


class FmuStepper:
    """One instance of one FMU, stepped at a fixed communication step.

    Args:
        spec: the model (``fmus.models.MODELS[...]``).
        step_s: the fixed communication step h > 0.
        parameters: values of parameters (and start values of inputs) set before
            initialization, by variable name.
        start_time_s: the start time.
        fmi: 2 or 3, the FMI version to load.
        fmu: an FMU file to load instead of the default build (e.g. an exported one).
        name: the instance name used in the FMU's log messages.

    Raises:
        FmuError: when a parameter is unknown or refused (the FMU's message says why),
            or the FMU cannot be built or loaded.
    """

    def __init__(
        self,
        spec: ModelSpec,
        *,
        step_s: float,
        parameters: Mapping[str, float | bool] | None = None,
        start_time_s: float = 0.0,
        fmi: FmiVersion = 2,
        fmu: Path | None = None,
        name: str | None = None,
    ) -> None:
        if not step_s > 0.0:
            raise FmuError(f"{spec.identifier}: step_s must be > 0, got {step_s}")
        self.spec = spec
        self.step_s = float(step_s)
        self.fmi = fmi
        self.messages: list[str] = []
        self.inputs: tuple[str, ...] = tuple(v.name for v in spec.by_causality("input"))
        #: The Float64 outputs (what :meth:`step_vector` returns, in this order).
        self.outputs: tuple[str, ...] = tuple(
            v.name for v in spec.by_causality("output") if v.type == "Float64"
        )
        #: Boolean outputs (flags such as a channel's ``valid``), read by :meth:`flag`.
        self.flags: tuple[str, ...] = tuple(
            v.name for v in spec.by_causality("output") if v.type == "Boolean"
        )
        path = fmu if fmu is not None else ensure_fmu(spec, fmi)
        folder = _unzipped(path)
        md = read_model_description(str(folder))
        token = md.guid
        instance = name or spec.identifier
        common: dict[str, Any] = {
            "guid": token,
            "unzipDirectory": str(folder),
            "modelIdentifier": spec.identifier,
            "instanceName": instance,
        }
        self._closed = False
        if fmi == 2:
            self._fmu: Any = FMU2Slave(**common)
            self._fmu.instantiate(callbacks=self._fmi2_callbacks())
        else:
            self._fmu = FMU3Slave(**common)
            self._fmu.instantiate(logMessage=self._fmi3_log)
        real_type, vr_type = (
            (fmi2Real, fmi2ValueReference) if fmi == 2 else (fmi3Float64, fmi3ValueReference)
        )
        self._real_type = real_type
        self._in_vr = (vr_type * len(self.inputs))(*(spec.vr(n) for n in self.inputs))
        self._out_vr = (vr_type * len(self.outputs))(*(spec.vr(n) for n in self.outputs))
        self._in_values = (real_type * len(self.inputs))()
        self._out_values = (real_type * len(self.outputs))()
        # numpy views of the ctypes buffers (shared memory, no copy)
        self._in_array = np.frombuffer(self._in_values, dtype=np.float64)
        self._out_array = np.frombuffer(self._out_values, dtype=np.float64)
        self._input_index = {n: i for i, n in enumerate(self.inputs)}
        self._output_index = {n: i for i, n in enumerate(self.outputs)}
        self.start_time_s = float(start_time_s)
        self.steps = 0
        self._initialized = False
        try:
            if fmi == 2:
                self._fmu.setupExperiment(startTime=self.start_time_s)
                self._fmu.enterInitializationMode()
            else:
                self._fmu.enterInitializationMode(startTime=self.start_time_s)
            self._set_named(parameters or {})
            self._fmu.exitInitializationMode()
            self._initialized = True
            self._bind_direct_calls()
            self._pull(self._in_vr, self._in_values)  # inputs start at their start values
            self._pull(self._out_vr, self._out_values)
        except FMICallException as exc:
            error = self._error(exc)
            self.close()
            raise error from None
        except FmuError:
            self.close()
            raise

    # -- logging ----------------------------------------------------------------------------------

    def _fmi2_callbacks(self) -> fmi2CallbackFunctions:
        def logger(_env: object, _name: bytes, status: int, _category: bytes, msg: bytes) -> None:
            self.messages.append(msg.decode(errors="replace"))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks  # kept alive as long as the instance
        return callbacks

    def _fmi3_log(self, _env: object, status: int, _category: bytes, msg: bytes) -> None:
        self.messages.append(msg.decode(errors="replace"))

    def _error(self, exc: FMICallException) -> FmuError:
        said = self.messages[-1] if self.messages else STATUS_NAMES.get(exc.status, "error")
        return FmuError(f"{self.spec.identifier}: {said}")

    # -- values -----------------------------------------------------------------------------------

    def _set_named(self, values: Mapping[str, float | bool]) -> None:
        for name, value in values.items():
            var = self.spec.variable(name)  # FmuError naming an unknown variable
            vr = [self.spec.vr(name)]
            if var.type == "Boolean":
                if self.fmi == 2:
                    self._fmu.setBoolean(vr, [fmi2Boolean(bool(value))])
                else:
                    self._fmu.setBoolean(vr, [bool(value)])
            elif var.type == "Int32":
                self._fmu.setInteger(vr, [int(value)]) if self.fmi == 2 else self._fmu.setInt32(
                    vr, [int(value)]
                )
            elif self.fmi == 2:
                self._fmu.setReal(vr, [float(value)])
            else:
                self._fmu.setFloat64(vr, [float(value)])

    def set_parameters(self, values: Mapping[str, float | bool]) -> None:
        """Change tunable parameters during the run.

        Raises:
            FmuError: when a value is refused (the FMU keeps the old one and says why).
        """
        try:
            self._set_named(values)
        except FMICallException as exc:
            raise self._error(exc) from None

    @property
    def time_s(self) -> float:
        """The current time: the start time plus the steps taken (no accumulated rounding)."""
        return self.start_time_s + self.steps * self.step_s

    def _bind_direct_calls(self) -> None:
        """The C functions of the stepping loop, as ctypes pointers called on ready objects.

        ``dll[name]`` makes a new function pointer, so nothing set here touches fmpy's own
        pointers to the same functions. The calls declare no argument types and pass ctypes
        objects made once (the component, the value-reference and value arrays, their
        lengths, the step size, a time whose value is set per step): ctypes then hands
        them over as they are, where argument types would convert and check each on every
        call, which costs more than the call.
        """
        dll = self._fmu.dll
        names = (
            ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
            if self.fmi == 2
            else ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
        )
        self._c_set, self._c_do_step, self._c_get = (dll[name] for name in names)
        for fn in (self._c_set, self._c_do_step, self._c_get):
            fn.restype = ctypes.c_int
        self._component = ctypes.c_void_p(self._fmu.component)
        self._n_in = len(self.inputs)
        self._n_out = len(self.outputs)
        self._c_n_in = ctypes.c_size_t(self._n_in)
        self._c_n_out = ctypes.c_size_t(self._n_out)
        self._c_time = self._real_type(self.start_time_s)
        self._c_step = self._real_type(self.step_s)
        if self.fmi == 2:
            self._c_no_prior_state = fmi2Boolean(True)
        else:
            self._c_no_prior_state = fmi3Boolean(True)
            # fmi3DoStep's out-arguments (event, terminate, early return, last time)
            flags = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64())
            self._step_flags = tuple(ctypes.byref(f) for f in flags)
            self._kept_flags = flags

    def _pull(self, vrs: ctypes.Array[Any], values: ctypes.Array[Any]) -> None:
        """Read the Float64 variables ``vrs`` into ``values``."""
        n = ctypes.c_size_t(len(vrs))
        if self.fmi == 2:
            status = self._c_get(self._component, vrs, n, values)
        else:
            status = self._c_get(self._component, vrs, n, values, n)
        self._check(status)

    def _check(self, status: int) -> None:
        """Raise the :class:`FmuError` of a status worse than a warning (the FMU's message)."""
        if status > _WARNING:
            said = self.messages[-1] if self.messages else STATUS_NAMES.get(status, "error")
            raise FmuError(f"{self.spec.identifier}: {said}")

    # -- stepping ---------------------------------------------------------------------------------

    def step_vector(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Advance one step with ``inputs`` in the order of :attr:`inputs`; the outputs in the
        order of :attr:`outputs` (a new array).

        Three C calls (set the inputs, do the step from :attr:`time_s` over the step, get the
        outputs) on the buffers allocated at construction.

        Raises:
            FmuError: the wrong number of inputs, or a call the FMU refused.
        """
        if len(inputs) != self._n_in:
            raise FmuError(
                f"{self.spec.identifier}: {self._n_in} inputs expected, got {len(inputs)}"
            )
        self._in_array[:] = inputs
        self._c_time.value = self.time_s
        c, n_in, n_out = self._component, self._c_n_in, self._c_n_out
        if self.fmi == 2:
            self._check(self._c_set(c, self._in_vr, n_in, self._in_values))
            self._check(self._c_do_step(c, self._c_time, self._c_step, self._c_no_prior_state))
            self._check(self._c_get(c, self._out_vr, n_out, self._out_values))
        else:
            event, terminate, early, last = self._step_flags
            self._check(self._c_set(c, self._in_vr, n_in, self._in_values, n_in))
            self._check(
                self._c_do_step(
                    c,
                    self._c_time,
                    self._c_step,
                    self._c_no_prior_state,
                    event,
                    terminate,
                    early,
                    last,
                )
            )
            self._check(self._c_get(c, self._out_vr, n_out, self._out_values, n_out))
        self.steps += 1
        return self._out_array.copy()

    def step(self, inputs: Mapping[str, float] | None = None) -> dict[str, float]:
        """Advance one step; inputs not given keep their last value. Returns every output.

        Raises:
            FmuError: for an unknown input or a step the FMU refused (e.g. a non-finite
                input, an inertia that is not positive definite).
        """
        values = list(self._in_values)
        for name, value in (inputs or {}).items():
            try:
                values[self._input_index[name]] = value
            except KeyError:
                raise FmuError(f"{self.spec.identifier} has no input {name!r}") from None
        out = self.step_vector(values)
        result: dict[str, float] = dict(zip(self.outputs, out.tolist(), strict=True))
        for name in self.flags:
            result[name] = float(self.flag(name))
        return result

    def flag(self, name: str) -> bool:
        """The latest value of Boolean output ``name``."""
        if name not in self.flags:
            raise FmuError(f"{self.spec.identifier} has no Boolean output {name!r}")
        try:
            return bool(self._fmu.getBoolean([self.spec.vr(name)])[0])
        except FMICallException as exc:
            raise self._error(exc) from None

    def output(self, name: str) -> float:
        """The latest value of output ``name``."""
        try:
            return float(self._out_values[self._output_index[name]])
        except KeyError:
            raise FmuError(f"{self.spec.identifier} has no output {name!r}") from None

    def close(self) -> None:
        """Terminate and free the instance (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        if self._initialized:
            # A failed instance refuses to terminate; freeing it is still allowed.
            with contextlib.suppress(FMICallException):
                self._fmu.terminate()
        self._fmu.freeInstance()

    def __enter__(self) -> FmuStepper:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
