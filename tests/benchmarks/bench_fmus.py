"""Cost of one doStep of each FMU, in C alone and through fmpy; prints a table.

    .venv/bin/python tests/benchmarks/bench_fmus.py [--steps 200000]

"C alone" is ``fmu_dostep.c``: the FMU's shared library loaded with dlopen,
one fmi2SetReal (of the case's changing inputs) + fmi2DoStep per step, timed
in C. "fmpy" is :class:`fmus.stepper.FmuStepper` (what the sites use): FMI 2.0
through fmpy's ctypes bindings, all inputs set and outputs read every step.
Target: ≤ 5 µs per doStep in C.

Each model is timed with its first input changing every step; SlaveAdmittance
also in the Stack-of-Tasks case of eq. (7): ``inertia_from_input`` true and the
apparent inertia Λ changing every step (``Lambda_11`` and ``Lambda_12`` with
the first input), so the step's 6×6 inertia is new each time.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from dataclasses import dataclass, field  # noqa: E402

from fmus.build import C_DIR, ensure_fmu  # noqa: E402
from fmus.models import MODELS  # noqa: E402
from fmus.stepper import FmuStepper  # noqa: E402

HARNESS = Path(__file__).with_name("fmu_dostep.c")
TARGET_US = 5.0


def _harness(folder: Path) -> Path:
    exe = folder / "fmu_dostep"
    cmd = ["gcc", "-O2", "-std=c99", "-I", str(C_DIR / "include"), str(HARNESS), "-o", str(exe)]
    subprocess.run([*cmd, "-ldl"], check=True)
    return exe


@dataclass(frozen=True)
class Case:
    """One benchmarked configuration of a model.

    ``varied`` maps the real inputs changed every step (besides the model's first input)
    to their base values (input = base + (k % 100) * 0.01 at step k); ``switch`` names a
    Boolean parameter set true before initialization.
    """

    label: str
    model: str
    varied: dict[str, float] = field(default_factory=dict)
    switch: str | None = None


#: Diagonal entries of Λ around SlaveAdmittance's default inertia keep Λ positive definite.
SOT_LAMBDA = {"Lambda_11": 8.0, "Lambda_12": 0.5}
CASES = [Case(name, name) for name in sorted(MODELS)] + [
    Case(
        "SlaveAdmittance (Λ per step)",
        "SlaveAdmittance",
        varied=SOT_LAMBDA,
        switch="inertia_from_input",
    )
]


def c_cost_us(exe: Path, case: Case, steps: int, folder: Path) -> float:
    spec = MODELS[case.model]
    fmu = ensure_fmu(spec, 2)
    unzipped = folder / case.model
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
        xml = zf.read("modelDescription.xml").decode()
    guid = xml.split('guid="', 1)[1].split('"', 1)[0]
    lib = unzipped / "binaries" / "linux64" / f"{case.model}.so"
    first_input = spec.by_causality("input")[0].name
    varied = {first_input: 0.0, **case.varied}
    inputs = ",".join(f"{spec.vr(name)}={base!r}" for name, base in varied.items())
    args = [str(lib), guid, repr(spec.default_step_s), str(steps), inputs]
    if case.switch is not None:
        args.append(str(spec.vr(case.switch)))
    done = subprocess.run([str(exe), *args], capture_output=True, text=True, check=True)
    return float(done.stdout.strip())


def fmpy_cost_us(case: Case, steps: int) -> float:
    spec = MODELS[case.model]
    parameters = {case.switch: True} if case.switch is not None else {}
    with FmuStepper(spec, step_s=spec.default_step_s, parameters=parameters) as fmu:
        starts = {v.name: v.start for v in spec.by_causality("input")}
        inputs = [float(starts[name] or 0.0) for name in fmu.inputs]
        varied = {fmu.inputs[0]: 0.0, **case.varied}
        index = {name: fmu.inputs.index(name) for name in varied}
        began = time.perf_counter()
        for k in range(steps):
            u = (k % 100) * 0.01
            for name, base in varied.items():
                inputs[index[name]] = base + u
            fmu.step_vector(inputs)
        return (time.perf_counter() - began) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="doSteps timed in C")
    args = parser.parse_args()
    table = Table(title=f"FMU doStep cost (µs per step; target in C ≤ {TARGET_US:g})")
    for col in ("FMU", "inputs", "C alone", "fmpy (FmuStepper)"):
        table.add_column(col, justify="left" if col == "FMU" else "right")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        exe = _harness(folder)
        for case in CASES:
            n_inputs = len(MODELS[case.model].by_causality("input"))
            c_us = c_cost_us(exe, case, args.steps, folder)
            py_us = fmpy_cost_us(case, max(1, args.steps // 20))
            table.add_row(case.label, str(n_inputs), f"{c_us:.3f}", f"{py_us:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
