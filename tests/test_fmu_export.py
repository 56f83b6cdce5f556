"""``telewalk fmu export``: the scenario's loop as FMUs and an SSP another tool runs.

The second, independent importer is the Open Simulation Platform's libcosim
(``libcosimpy``): it loads the exported SSP and FMI 2.0 FMUs, runs the bilateral
loop, and must give telewalk's own stepping of the same FMUs to 1e-9.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu

from fmus.stepper import FmuStepper
from orchestrator.export import CONNECTIONS, SSP_NAME, Exported, instances
from sides.scenario import load_scenario
from tests.conftest import EXAMPLE, telewalk

#: Agreement required between libcosim and telewalk's own stepping.
CROSS_CHECK_TOL = 1e-9
STEP_S = 0.001
STEPS = 4000  # 4 s: the link's delay is crossed many times both ways
WATCH = (
    ("Operator", "f_x"),
    ("Master", "x_d_x"),
    ("ToSlave", "y_1"),
    ("Slave", "r_x"),
    ("Collaborator", "f_x"),
    ("ToMaster", "y_1"),
)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Exported:
    """The example's loop exported once by the command a user runs."""
    out = tmp_path_factory.mktemp("export")
    done = telewalk("fmu", "export", "--scenario", str(EXAMPLE), "--out", str(out))
    assert done.returncode == 0, done.stderr
    names = [p.name for p in instances(load_scenario(EXAMPLE))]
    fmus = {(name, v): out / f"fmi{v}" / f"{name}.fmu" for name in names for v in (2, 3)}
    return Exported(fmus=fmus, ssp=out / SSP_NAME)


def test_every_exported_fmu_is_valid(exported: Exported) -> None:
    assert len(exported.fmus) == 12  # six instances, FMI 2.0 and 3.0
    for path in exported.fmus.values():
        assert validate_fmu(str(path)) == [], path


def test_start_values_come_from_the_scenario(exported: Exported) -> None:
    sc = load_scenario(EXAMPLE)
    for version in (2, 3):
        md = read_model_description(str(exported.fmus["Master", version]))
        starts = {v.name: v.start for v in md.modelVariables}
        assert float(starts["K_x"]) == sc.master.admittance.stiffness_N_per_m
        assert float(starts["M_y"]) == sc.master.admittance.mass_kg
        link = read_model_description(str(exported.fmus["ToSlave", version]))
        starts = {v.name: v.start for v in link.modelVariables}
        assert float(starts["delay_ms"]) == sc.network.master_to_slave.delay_ms
        assert float(starts["loss"]) == sc.network.master_to_slave.loss
        op = read_model_description(str(exported.fmus["Operator", version]))
        starts = {v.name: v.start for v in op.modelVariables}
        assert float(starts["K_x"]) == sc.master.operator.stiffness_N_per_m


def test_ssp_is_valid_and_wires_the_loop(exported: Exported) -> None:
    ssd = read_ssd(str(exported.ssp), validate=True)
    names = {c.name for c in ssd.system.elements}
    assert names == {p.name for p in instances(load_scenario(EXAMPLE))}
    wired = {
        (c.startElement, c.startConnector, c.endElement, c.endConnector)
        for c in ssd.system.connections
    }
    assert wired == set(CONNECTIONS)
    with zipfile.ZipFile(exported.ssp) as zf:
        assert {f"resources/{n}.fmu" for n in names} <= set(zf.namelist())


def _libcosim_run(ssp: Path) -> np.ndarray:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(STEP_S * 1e9))
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    where = []
    for name, var in WATCH:
        index = ex.slave_index_from_instance_name(name)
        ref = next(v.reference for v in ex.slave_variables(index) if v.name.decode() == var)
        where.append((index, ref))
    rows = []
    for _ in range(STEPS):
        assert ex.step()
        rows.append([observer.last_real_values(i, [ref])[0] for i, ref in where])
    return np.asarray(rows)


def _telewalk_run(exported: Exported) -> np.ndarray:
    """The same FMUs stepped by FmuStepper, connections applied between steps (Jacobi)."""
    parts = {
        p.name: FmuStepper(p.spec, step_s=STEP_S, fmu=exported.fmus[p.name, 2], name=p.name)
        for p in instances(load_scenario(EXAMPLE))
    }
    rows = []
    try:
        for _ in range(STEPS):
            inputs: dict[str, dict[str, float]] = {name: {} for name in parts}
            for a, out, b, inp in CONNECTIONS:
                inputs[b][inp] = parts[a].output(out)
            for name, part in parts.items():
                part.step(inputs[name])
            rows.append([parts[name].output(var) for name, var in WATCH])
    finally:
        for part in parts.values():
            part.close()
    return np.asarray(rows)


def test_libcosim_runs_the_ssp_as_telewalk_steps_the_fmus(exported: Exported) -> None:
    theirs = _libcosim_run(exported.ssp)
    ours = _telewalk_run(exported)
    peak = np.abs(ours).max(axis=0)
    assert np.all(peak > 0)  # every watched signal moved: the loop is closed both ways
    assert np.abs(theirs - ours).max() <= CROSS_CHECK_TOL * max(1.0, peak.max())
    # Forces go one way, positions come back, each through the ~140 ms link.
    force, force_at_slave = ours[:, 0], ours[:, 2]
    first_sent = np.argmax(np.abs(force) > 0)
    first_received = np.argmax(np.abs(force_at_slave) > 0)
    assert 0.13 <= (first_received - first_sent) * STEP_S <= 0.16


def test_export_command_writes_every_file_and_refuses_a_missing_scenario(
    exported: Exported, tmp_path: Path
) -> None:
    folder = exported.ssp.parent
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()) == [
        "bilateral.ssp",
        *sorted(f"fmi{v}/{name}.fmu" for name, v in exported.fmus),
    ]
    bad = telewalk(
        "fmu", "export", "--scenario", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)
    )
    assert bad.returncode == 2 and "no such scenario file" in bad.stderr
