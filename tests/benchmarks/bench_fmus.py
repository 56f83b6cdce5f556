"""Cost of one doStep of each FMU, in C alone and through fmpy; prints a table.

    .venv/bin/python tests/benchmarks/bench_fmus.py [--steps 200000]

"C alone" is ``fmu_dostep.c``: the FMU's shared library loaded with dlopen,
one fmi2SetReal + fmi2DoStep per step, timed in C. "fmpy" is
:class:`fmus.stepper.FmuStepper` (what the sites use): FMI 2.0 through
fmpy's ctypes bindings, inputs set and outputs read every step. Target:
≤ 5 µs per doStep in C.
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


def c_cost_us(exe: Path, name: str, steps: int, folder: Path) -> float:
    spec = MODELS[name]
    fmu = ensure_fmu(spec, 2)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder / name)
        xml = zf.read("modelDescription.xml").decode()
    guid = xml.split('guid="', 1)[1].split('"', 1)[0]
    lib = folder / name / "binaries" / "linux64" / f"{name}.so"
    first_input = spec.vr(spec.by_causality("input")[0].name)
    args = [str(lib), guid, repr(spec.default_step_s), str(steps), str(first_input)]
    done = subprocess.run([str(exe), *args], capture_output=True, text=True, check=True)
    return float(done.stdout.strip())


def fmpy_cost_us(name: str, steps: int) -> float:
    spec = MODELS[name]
    with FmuStepper(spec, step_s=spec.default_step_s) as fmu:
        inputs = [0.0] * len(fmu.inputs)
        began = time.perf_counter()
        for k in range(steps):
            inputs[0] = (k % 100) * 0.01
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
        for name in sorted(MODELS):
            n_inputs = len(MODELS[name].by_causality("input"))
            c_us = c_cost_us(exe, name, args.steps, folder)
            py_us = fmpy_cost_us(name, max(1, args.steps // 20))
            table.add_row(name, str(n_inputs), f"{c_us:.3f}", f"{py_us:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
