"""``telewalk fmu export``: a scenario's models as FMUs, and the bilateral loop as an SSP.

From a scenario this writes, into ``OUT``:

    fmi2/<Instance>.fmu, fmi3/<Instance>.fmu   one FMU per instance below, its start
                                               values taken from the scenario
    bilateral.ssp                              SSP 1.0: SystemStructure.ssd wiring the
                                               FMI 2.0 FMUs (in resources/) into the loop

The loop is the paper's force–position bilateral coupling along one axis (x),
the same one the example scenario runs (Sec. II; eq. (4), (8), (9)):

    Operator (Person) ──f──▶ Master (MasterAdmittance, eq. 8) ──x_d──▶ Operator.p
         │                        ▲ x_s (eq. 9)
         └──f──▶ ToSlave (Channel) ──y──▶ Slave (SlaveAdmittance, eq. 4).f_ref
                                          Slave.r ──▶ Collaborator (Person) ──f──▶ Slave.f_meas
                                          Slave.r ──▶ ToMaster (Channel) ──y──▶ Master.x_s

Forces go one way, positions come back, each through its own delayed, lossy
channel. The persons' intended paths are straight lines: the operator's
starts at the first waypoint of ``master.operator.path`` with the velocity of
its first segment, the collaborator holds the first waypoint of
``slave.collaborator.path`` (the FMU's path has no waypoints; the sites run
the full paths).
"""

from __future__ import annotations

import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.build import FMI_VERSIONS, ZIP_DATE, FmuRequest, build_fmus
from fmus.description import ModelSpec
from fmus.models.channel import SPEC as CHANNEL
from fmus.models.master_admittance import SPEC as MASTER
from fmus.models.person import SPEC as PERSON
from fmus.models.slave_admittance import SPEC as SLAVE
from sides.scenario import LinkDirection, PathPoint, Scenario

SSP_NAME = "bilateral.ssp"
SSD_NAMESPACE = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NAMESPACE = "http://ssp-standard.org/SSP1/SystemStructureCommon"
#: Largest seed an FMU's Int32 ``seed`` parameter takes.
INT32_MAX = 2**31 - 1
#: The link key whose rate applies to each direction (DESIGN.md §2).
TO_SLAVE_KEY, TO_MASTER_KEY = "master/out", "slave/out"
FMI_TYPE_NAMES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}


@dataclass(frozen=True)
class Instance:
    """One component of the loop: a model and its start values."""

    name: str
    spec: ModelSpec
    starts: dict[str, float | int | bool]


#: The loop's connections: (from instance, output) → (to instance, input).
CONNECTIONS: tuple[tuple[str, str, str, str], ...] = (
    ("Operator", "f_x", "Master", "f_x"),
    ("Master", "x_d_x", "Operator", "p_x"),
    ("Master", "v_delta_x", "Operator", "v_x"),
    ("Operator", "f_x", "ToSlave", "u_1"),
    ("ToSlave", "y_1", "Slave", "f_ref_x"),
    ("Slave", "r_x", "Collaborator", "p_x"),
    ("Slave", "rdot_x", "Collaborator", "v_x"),
    ("Collaborator", "f_x", "Slave", "f_meas_x"),
    ("Slave", "r_x", "ToMaster", "u_1"),
    ("ToMaster", "y_1", "Master", "x_s_x"),
)


def _first_segment(path: list[PathPoint]) -> tuple[float, float]:
    """(x at t = 0, velocity of the first segment) of a waypoint path."""
    if len(path) < 2:
        return path[0].x, 0.0
    a, b = path[0], path[1]
    return a.x, (b.x - a.x) / (b.t - a.t)


def _link(d: LinkDirection, rate_hz: float, seed: int) -> dict[str, float | int | bool]:
    return {
        "rate_hz": rate_hz,
        "delay_ms": d.delay_ms,
        "jitter_ms": d.jitter_ms,
        "loss": d.loss,
        "burst_length": d.burst_length,
        "seed": seed,
    }


def instances(scenario: Scenario) -> list[Instance]:
    """The loop's components with start values from ``scenario``."""
    adm = scenario.master.admittance
    master: dict[str, float | int | bool] = {}
    for axis in ("x", "y", "z"):
        master |= {
            f"M_{axis}": adm.mass_kg,
            f"B_{axis}": adm.damping_Ns_per_m,
            f"K_{axis}": adm.stiffness_N_per_m,
        }
    for axis in ("rx", "ry", "rz"):
        master |= {
            f"M_{axis}": adm.inertia_kgm2,
            f"B_{axis}": adm.damping_Nms_per_rad,
            f"K_{axis}": adm.stiffness_Nm_per_rad,
        }
    slave: dict[str, float | int | bool] = {}
    hand = scenario.slave.hand_admittance
    one_dof = scenario.slave.mass_1dof if scenario.slave.robot == "mass_1dof" else None
    for axis in ("x", "y", "z"):
        slave[f"B_{axis}"] = one_dof.damping_Ns_per_m if one_dof else hand.damping_Ns_per_m
        if one_dof:
            slave[f"M_{axis}"] = one_dof.mass_kg
    for axis in ("rx", "ry", "rz"):
        slave[f"B_{axis}"] = hand.damping_Nms_per_rad
    op = scenario.master.operator
    x0, v0 = _first_segment(op.path)
    operator = {
        "K_x": op.stiffness_N_per_m,
        "D_x": op.damping_Ns_per_m,
        "p0_x": x0,
        "v_path_x": v0,
    }
    co = scenario.slave.collaborator
    collaborator = {
        "K_x": co.stiffness_N_per_m,
        "D_x": co.damping_Ns_per_m,
        "p0_x": co.path[0].x,
    }
    net = scenario.network
    seed = scenario.seed % INT32_MAX
    to_slave = _link(net.master_to_slave, net.rates_hz.get(TO_SLAVE_KEY, net.rate_hz), seed)
    to_master = _link(
        net.slave_to_master, net.rates_hz.get(TO_MASTER_KEY, net.rate_hz), (seed + 1) % INT32_MAX
    )
    return [
        Instance("Operator", PERSON, operator),
        Instance("Master", MASTER, master),
        Instance("ToSlave", CHANNEL, to_slave),
        Instance("Slave", SLAVE, slave),
        Instance("Collaborator", PERSON, collaborator),
        Instance("ToMaster", CHANNEL, to_master),
    ]


def system_structure(scenario: Scenario, parts: list[Instance]) -> str:
    """``SystemStructure.ssd`` of the loop (SSP 1.0), components in ``resources/``."""
    ET.register_namespace("ssd", SSD_NAMESPACE)
    ET.register_namespace("ssc", SSC_NAMESPACE)
    ssd, ssc = f"{{{SSD_NAMESPACE}}}", f"{{{SSC_NAMESPACE}}}"
    root = ET.Element(f"{ssd}SystemStructureDescription", version="1.0", name=scenario.name)
    system = ET.SubElement(root, f"{ssd}System", name="bilateral")
    elements = ET.SubElement(system, f"{ssd}Elements")
    used: dict[str, set[str]] = {p.name: set() for p in parts}
    for a, out, b, inp in CONNECTIONS:
        used[a].add(out)
        used[b].add(inp)
    for part in parts:
        comp = ET.SubElement(
            elements,
            f"{ssd}Component",
            name=part.name,
            source=f"resources/{part.name}.fmu",
            type="application/x-fmu-sharedlibrary",
        )
        connectors = ET.SubElement(comp, f"{ssd}Connectors")
        for v in part.spec.variables:
            if v.name in used[part.name]:
                c = ET.SubElement(connectors, f"{ssd}Connector", name=v.name, kind=v.causality)
                ET.SubElement(c, f"{ssc}{FMI_TYPE_NAMES[v.type]}")
    connections = ET.SubElement(system, f"{ssd}Connections")
    for a, out, b, inp in CONNECTIONS:
        ET.SubElement(
            connections,
            f"{ssd}Connection",
            startElement=a,
            startConnector=out,
            endElement=b,
            endConnector=inp,
        )
    ET.SubElement(
        root, f"{ssd}DefaultExperiment", startTime="0.0", stopTime=repr(scenario.duration_s)
    )
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


@dataclass(frozen=True)
class Exported:
    """What :func:`export` wrote."""

    fmus: dict[tuple[str, int], Path]  # (instance, FMI version) → FMU
    ssp: Path


def export(scenario: Scenario, out_dir: Path) -> Exported:
    """Write the loop's FMUs (FMI 2.0 and 3.0) and its SSP into ``out_dir``.

    Raises:
        BuildError: when an FMU cannot be built.
        FmuError: when a start value does not fit a model.
    """
    parts = instances(scenario)
    fmus: dict[tuple[str, int], Path] = {}
    requests = [
        FmuRequest(part.spec, fmi, out_dir / f"fmi{fmi}" / part.name, part.starts)
        for fmi in FMI_VERSIONS
        for part in parts
    ]
    for request, built in zip(requests, build_fmus(requests), strict=True):
        target = request.out_dir.parent / f"{request.out_dir.name}.fmu"
        shutil.move(built, target)
        request.out_dir.rmdir()
        fmus[request.out_dir.name, request.fmi] = target
    ssp = out_dir / SSP_NAME
    tmp = ssp.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        info = zipfile.ZipInfo("SystemStructure.ssd", date_time=ZIP_DATE)
        zf.writestr(info, system_structure(scenario, parts))
        for part in parts:
            info = zipfile.ZipInfo(f"resources/{part.name}.fmu", date_time=ZIP_DATE)
            zf.writestr(info, fmus[part.name, 2].read_bytes())
    tmp.replace(ssp)
    return Exported(fmus=fmus, ssp=ssp)
