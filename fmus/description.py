"""One description of an FMU's variables, and everything generated from it.

A :class:`ModelSpec` lists a model's variables once — name, type, causality,
variability, start value, unit, description (citing the paper's equations) —
and from it come, so that they can never disagree:

- ``modelDescription.xml`` for FMI 2.0 (:func:`fmi2_model_description`) and
  FMI 3.0 (:func:`fmi3_model_description`), with unit definitions;
- ``buildDescription.xml`` for FMI 3.0 source FMUs (:func:`build_description`);
- ``tw_vars.h`` / ``tw_vars.c``, the C variable table and value-reference macros
  the FMI glue and the model C use (:func:`c_variable_table`).

Value references are the variables' positions (0, 1, …), unique across types,
as FMI 3.0 requires and FMI 2.0 allows. Variable 0 is always ``time``, the
independent variable.
"""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Iterable, Mapping, Sequence
from typing import Literal
from xml.etree import ElementTree as ET

from pydantic import BaseModel, ConfigDict, Field, model_validator

from fmus.exceptions import FmuError

VarType = Literal["Float64", "Int32", "Boolean"]
Causality = Literal["parameter", "input", "output", "local", "independent"]
Variability = Literal["fixed", "tunable", "continuous", "discrete"]

#: SI base-unit exponents of every unit a telewalk FMU uses (FMI ``BaseUnit`` attributes).
UNITS: dict[str, dict[str, float]] = {
    "s": {"s": 1},
    "ms": {"s": 1, "factor": 0.001},
    "Hz": {"s": -1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N/m": {"kg": 1, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
}
#: Namespace of the instantiation tokens (GUIDs) derived from a model's description.
TOKEN_NAMESPACE = uuid.UUID("5a3c1a52-6c1e-4f0e-9a57-7e1e3a1f0b2d")
#: Log categories every telewalk FMU declares.
LOG_CATEGORIES = {
    "logStatusError": "Refused calls and failed steps, with the reason",
}
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
C_TYPES = {"Float64": "TW_FLOAT64", "Int32": "TW_INT32", "Boolean": "TW_BOOLEAN"}


class Variable(BaseModel):
    """One scalar variable of an FMU."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    type: VarType = "Float64"
    causality: Causality
    variability: Variability
    start: float | int | bool | None = None
    unit: str | None = None
    description: str

    @model_validator(mode="after")
    def _consistent(self) -> Variable:
        if self.unit is not None and self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} is not in fmus.description.UNITS")
        if self.type != "Float64" and self.variability == "continuous":
            raise ValueError(f"{self.name}: only Float64 variables can be continuous")
        needs_start = self.causality in ("parameter", "input")
        if needs_start and self.start is None:
            raise ValueError(f"{self.name}: a {self.causality} needs a start value")
        if self.causality in ("output", "independent") and self.start is not None:
            raise ValueError(f"{self.name}: a calculated {self.causality} has no start value")
        if self.causality == "parameter" and self.variability not in ("fixed", "tunable"):
            raise ValueError(f"{self.name}: a parameter is fixed or tunable")
        if self.causality in ("input", "output") and self.variability in ("fixed", "tunable"):
            raise ValueError(f"{self.name}: an {self.causality} is continuous or discrete")
        return self


TIME = Variable(
    name="time",
    causality="independent",
    variability="continuous",
    unit="s",
    description="Simulation time",
)


class ModelSpec(BaseModel):
    """An FMU: its identifier, documentation, variables and C sources.

    ``sources`` are paths relative to ``fmus/c`` (model C and what it calls);
    ``generated`` names a code generator (see :mod:`fmus.build`) whose output
    files join the sources.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    identifier: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")
    description: str
    variables: tuple[Variable, ...]
    default_step_s: float = Field(gt=0)
    default_stop_s: float = Field(gt=0)
    sources: tuple[str, ...]
    generated: tuple[str, ...] = ()

    @model_validator(mode="after")
    def _unique_names(self) -> ModelSpec:
        names = [v.name for v in self.variables]
        if not names or names[0] != "time":
            raise ValueError(f"{self.identifier}: variable 0 must be time")
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"{self.identifier}: duplicate variables {dupes}")
        return self

    def vr(self, name: str) -> int:
        """The value reference of variable ``name``."""
        for i, v in enumerate(self.variables):
            if v.name == name:
                return i
        raise FmuError(f"{self.identifier} has no variable {name!r}")

    def variable(self, name: str) -> Variable:
        """The variable called ``name``."""
        return self.variables[self.vr(name)]

    def by_causality(self, *causalities: Causality) -> list[Variable]:
        """The variables with one of ``causalities``, in value-reference order."""
        return [v for v in self.variables if v.causality in causalities]

    def with_starts(self, starts: Mapping[str, float | int | bool]) -> ModelSpec:
        """A copy with the start values of some parameters or inputs replaced.

        Raises:
            FmuError: naming the variable when it does not exist or has no start value.
        """
        known = {v.name: v for v in self.variables}
        for name in starts:
            if name not in known:
                raise FmuError(f"{self.identifier} has no variable {name!r}")
            if known[name].causality not in ("parameter", "input"):
                raise FmuError(f"{self.identifier}.{name} is an {known[name].causality}")
        variables = tuple(
            v.model_copy(update={"start": starts[v.name]}) if v.name in starts else v
            for v in self.variables
        )
        return self.model_copy(update={"variables": variables})

    def token(self, source_digest: str) -> str:
        """The instantiation token (GUID): a hash of the description and the sources."""
        doc = json.dumps(self.model_dump(mode="json"), sort_keys=True) + source_digest
        return "{" + str(uuid.uuid5(TOKEN_NAMESPACE, doc)) + "}"


def source_digest(contents: Iterable[bytes]) -> str:
    """A digest of source files' contents (part of the instantiation token)."""
    h = hashlib.sha256()
    for data in contents:
        h.update(hashlib.sha256(data).digest())
    return h.hexdigest()


# -- XML ----------------------------------------------------------------------------------------


def _fmt(value: float | int | bool) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    return repr(float(value))


def _units(spec: ModelSpec, parent: ET.Element) -> None:
    used = sorted({v.unit for v in spec.variables if v.unit is not None})
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name in used:
        unit = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: f"{e:g}" for k, e in sorted(UNITS[name].items())})


def _log_categories(parent: ET.Element) -> None:
    cats = ET.SubElement(parent, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", name=name, description=text)


def _experiment(spec: ModelSpec, parent: ET.Element) -> None:
    ET.SubElement(
        parent,
        "DefaultExperiment",
        startTime="0.0",
        stopTime=_fmt(spec.default_stop_s),
        stepSize=_fmt(spec.default_step_s),
    )


def _initial(v: Variable) -> str | None:
    if v.causality == "output":
        return "calculated"
    if v.causality == "parameter":
        return "exact"
    return None


def _variable_attrs(vr: int, v: Variable) -> dict[str, str]:
    """Attributes every FMI version gives a variable element."""
    attrs = {
        "name": v.name,
        "valueReference": str(vr),
        "description": v.description,
        "causality": v.causality,
        "variability": v.variability,
    }
    initial = _initial(v)
    if initial is not None:
        attrs["initial"] = initial
    return attrs


def _value_attrs(v: Variable) -> dict[str, str]:
    """Start value and unit (on the type element in FMI 2.0, the variable in FMI 3.0)."""
    attrs: dict[str, str] = {}
    if v.start is not None:
        attrs["start"] = _fmt(v.start)
    if v.unit is not None:
        attrs["unit"] = v.unit
    return attrs


def _to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _fmi2_variables(spec: ModelSpec) -> list[tuple[int, Variable]]:
    """(value reference, variable) of the FMI 2.0 description: all but ``time``.

    FMI 2.0 makes the independent variable optional, and some importers (the FMI
    Library under libcosim) refuse one without a start value, which the standard
    forbids it to have; so FMI 2.0 descriptions leave it out (value reference 0 stays
    reserved for it, as in FMI 3.0).
    """
    return [(vr, v) for vr, v in enumerate(spec.variables) if v.causality != "independent"]


def fmi2_model_description(
    spec: ModelSpec, token: str, source_files: Sequence[str], generation_tool: str
) -> str:
    """``modelDescription.xml`` of the FMI 2.0 Co-Simulation FMU."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0",
        modelName=spec.identifier,
        guid=token,
        description=spec.description,
        generationTool=generation_tool,
        variableNamingConvention="flat",
        numberOfEventIndicators="0",
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=spec.identifier,
        canHandleVariableCommunicationStepSize="true",
        canInterpolateInputs="false",
        canBeInstantiatedOnlyOncePerProcess="false",
        canNotUseMemoryManagementFunctions="true",
        canGetAndSetFMUstate="false",
        canSerializeFMUstate="false",
        providesDirectionalDerivative="false",
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    _units(spec, root)
    _log_categories(root)
    _experiment(spec, root)
    mv = ET.SubElement(root, "ModelVariables")
    listed = _fmi2_variables(spec)
    for vr, v in listed:
        sv = ET.SubElement(mv, "ScalarVariable", _variable_attrs(vr, v))
        ET.SubElement(sv, FMI2_TYPES[v.type], _value_attrs(v))
    ms = ET.SubElement(root, "ModelStructure")
    # ModelStructure indices are 1-based positions in ModelVariables.
    outputs = [i + 1 for i, (_, v) in enumerate(listed) if v.causality == "output"]
    if outputs:
        out = ET.SubElement(ms, "Outputs")
        for index in outputs:
            ET.SubElement(out, "Unknown", index=str(index))
        init = ET.SubElement(ms, "InitialUnknowns")
        for index in outputs:
            ET.SubElement(init, "Unknown", index=str(index))
    return _to_text(root)


def fmi3_model_description(spec: ModelSpec, token: str, generation_tool: str) -> str:
    """``modelDescription.xml`` of the FMI 3.0 Co-Simulation FMU."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="3.0",
        modelName=spec.identifier,
        instantiationToken=token,
        description=spec.description,
        generationTool=generation_tool,
        variableNamingConvention="flat",
    )
    ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=spec.identifier,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUState="false",
        canSerializeFMUState="false",
        providesDirectionalDerivatives="false",
        providesAdjointDerivatives="false",
        hasEventMode="false",
    )
    _units(spec, root)
    _log_categories(root)
    _experiment(spec, root)
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(spec.variables):
        ET.SubElement(mv, v.type, _variable_attrs(vr, v) | _value_attrs(v))
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(spec.variables) if v.causality == "output"]
    for vr in outputs:
        ET.SubElement(ms, "Output", valueReference=str(vr))
    for vr in outputs:
        ET.SubElement(ms, "InitialUnknown", valueReference=str(vr))
    return _to_text(root)


def build_description(
    spec: ModelSpec, source_files: Sequence[str], defines: Mapping[str, str] | None = None
) -> str:
    """``sources/buildDescription.xml`` of an FMI 3.0 FMU (how to rebuild it from source)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=spec.identifier)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name, value in sorted((defines or {}).items()):
        ET.SubElement(files, "PreprocessorDefinition", name=name, value=value)
    for name in source_files:
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(config, "Library", name="m")
    return _to_text(root)


# -- C ------------------------------------------------------------------------------------------


def _c_string(text: str) -> str:
    return json.dumps(text)  # a valid C string literal for ASCII text


def c_variable_table(spec: ModelSpec, token: str) -> tuple[str, str]:
    """``tw_vars.h`` and ``tw_vars.c``: value-reference macros, counts and the variable table."""
    header = [
        f"/* tw_vars.h - variables of {spec.identifier}; generated by fmus/description.py */",
        "#ifndef TW_VARS_H",
        "#define TW_VARS_H",
        f"#define TW_MODEL_IDENTIFIER {_c_string(spec.identifier)}",
        f"#define TW_INSTANTIATION_TOKEN {_c_string(token)}",
        f"#define TW_N_VARS {len(spec.variables)}",
    ]
    header += [f"#define VR_{v.name} {vr}" for vr, v in enumerate(spec.variables)]
    header += ["#endif", ""]
    rows = []
    for v in spec.variables:
        start = 0.0 if v.start is None else float(v.start)
        rows.append(
            f"    {{{_c_string(v.name)}, {C_TYPES[v.type]}, TW_{v.causality.upper()}, "
            f"TW_{v.variability.upper()}, {start!r}}},"
        )
    source = [
        f"/* tw_vars.c - variable table of {spec.identifier}; generated by fmus/description.py */",
        '#include "tw_fmu.h"',
        "",
        "const tw_var TW_VARS[TW_N_VARS] = {",
        *rows,
        "};",
        "",
    ]
    return "\n".join(header), "\n".join(source)
