"""The cost of a whole run where users feel it: every process on this machine; prints tables.

    .venv/bin/python tests/benchmarks/bench_run.py [SCENARIO ...] [--duration-s S]
        [--mode lockstep|realtime] [--lookahead both|on|off] [--no-warmup]

Default scenario: the README's main job (``scenarios/walk-together.yaml``); the standing
one is ``scenarios/examples/mhi-hrp2-standing.yaml``. Each scenario runs through
``telewalk run`` (all processes local, recording on) after a short warm-up run that fills
the build cache, so no compiler runs inside the measurement. ``--lookahead both`` (the
default in lockstep) runs it twice, with and without lookahead, and prints both.

Tables, from the recording's ``<site>/timing`` channels:

1. **Ticks and cycles**, p50 and p99 over single ticks: the master's 1 ms control tick
   (``tick_ms``: operator, sensors, eq. 8, eq. 9, IK, base, ``mj_step``), the robot's
   5 ms control cycle (``control_ms``: the controller, no physics; ``cycle_ms``: with its
   five physics steps), each site's ``mj_step`` alone, with the targets beside them.
2. **Steps**: each process's wall time per 20 ms communication step (``step_ms``; the
   orchestrator's ``step_wall_ms`` is the wall time from one complete step to the next).
3. **Blocking waits** per simulated second, for a grant, a batch or a done, and the wall
   time spent in them (ms per simulated second).
4. **The run**: the realtime factor (simulated s ÷ wall s of ``telewalk run``, start-up
   included, and the recorded one of ``metrics.json``: from the first step to the last);
   in realtime mode the missed deadlines and the lateness of ``metrics.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[2]
MAIN_JOB = ROOT / "scenarios" / "walk-together.yaml"
PROCESSES = ("master", "slave", "network", "orchestrator")
#: Simulated seconds of the warm-up run (builds the FMUs and the solvers once).
WARMUP_S = 0.2

#: (site, series, what it is, target p50 ms, target p99 ms)
TICK_ROWS: tuple[tuple[str, str, str, float | None, float | None], ...] = (
    ("master", "tick_ms", "master 1 ms control tick (all of it)", 0.1, None),
    ("master", "mj_step_ms", "master mj_step", None, None),
    ("slave", "control_ms", "robot 5 ms control cycle (controller)", 0.5, 1.0),
    ("slave", "cycle_ms", "robot 5 ms cycle with its physics", None, None),
    ("slave", "mj_step_ms", "robot mj_step", None, None),
)
REALTIME_KEYS = (
    "deadlines_missed",
    "deadlines_missed_master",
    "deadlines_missed_slave",
    "deadlines_missed_network",
    "late_ms_p999",
    "late_ms_max",
    "delivery_late_ms_max",
)


@dataclass
class RunTiming:
    """What one run's recording and command say about its speed."""

    label: str
    sim_s: float
    command_wall_s: float
    metrics: dict[str, Any]
    values: dict[str, dict[str, list[float]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )
    samples: dict[str, dict[str, list[float]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )


def read_timing(run: RunTiming, mcap: Path) -> None:
    """Fill ``run`` with every timing value and per-tick sample of the recording."""
    with mcap.open("rb") as fh:
        for _schema, channel, message in make_reader(fh).iter_messages():
            if not channel.topic.endswith("/timing"):
                continue
            doc = json.loads(message.data)
            site = doc["site"]
            for name, value in doc.get("values", {}).items():
                run.values[site][name].append(float(value))
            for name, series in doc.get("samples", {}).items():
                run.samples[site][name].extend(float(v) for v in series)


def scenario_variant(source: Path, folder: Path, stem: str | None = None, **changes: Any) -> Path:
    """``source`` with top-level ``changes`` (None removes a key), events past the new
    duration left out; written into ``folder`` as ``<stem>-<changes>.yaml`` (``stem``: the
    source's by default)."""
    doc = yaml.safe_load(source.read_text())
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    duration = float(doc["duration_s"])
    doc["events"] = [e for e in doc.get("events", []) if float(e["t"]) <= duration]
    suffix = "-".join(f"{k}{v}" for k, v in changes.items())
    path = folder / f"{stem or source.stem}-{suffix}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def run_scenario(scenario: Path, out: Path, mode: str | None, label: str) -> RunTiming:
    """Run ``scenario`` through ``telewalk run``; its timing, from the recording."""
    cmd = [sys.executable, "-m", "orchestrator.cli", "--log-level", "WARNING", "run"]
    cmd += [str(scenario), "--out", str(out), "--no-progress"]
    if mode is not None:
        cmd += ["--mode", mode]
    began = time.perf_counter()
    result = subprocess.run(cmd, cwd=ROOT, check=False)
    wall_s = time.perf_counter() - began
    if result.returncode not in (0, 1):
        raise SystemExit(f"{scenario}: telewalk run exited {result.returncode}")
    metrics = json.loads((out / "metrics.json").read_text())
    run = RunTiming(label, float(metrics["sim_time_s"]), wall_s, metrics)
    read_timing(run, out / "run.mcap")
    return run


def _ms(values: list[float], q: float) -> str:
    return f"{np.percentile(values, q):.3f}" if values else "–"


def tick_table(runs: list[RunTiming]) -> Table:
    table = Table(title="ticks and cycles, over single ticks (ms)")
    table.add_column("run")
    table.add_column("what")
    for name in ("p50", "p99", "mean", "target p50", "target p99", "n"):
        table.add_column(name, justify="right")
    for run in runs:
        for site, series, what, p50, p99 in TICK_ROWS:
            values = run.samples[site].get(series, [])
            table.add_row(
                run.label,
                what,
                _ms(values, 50),
                _ms(values, 99),
                f"{np.mean(values):.3f}" if values else "–",
                "–" if p50 is None else f"{p50:g}",
                "–" if p99 is None else f"{p99:g}",
                str(len(values)),
            )
    return table


def step_table(runs: list[RunTiming]) -> Table:
    table = Table(title="wall time per communication step (ms)")
    table.add_column("run")
    table.add_column("process")
    for name in ("p50", "p99", "mean", "main-thread CPU mean"):
        table.add_column(name, justify="right")
    for run in runs:
        for process in PROCESSES:
            series = "step_wall_ms" if process == "orchestrator" else "step_ms"
            values = run.values[process].get(series, [])
            cpu = run.values[process].get("cpu_ms", [])
            table.add_row(
                run.label,
                process,
                _ms(values, 50),
                _ms(values, 99),
                f"{np.mean(values):.2f}" if values else "–",
                f"{np.mean(cpu):.2f}" if cpu else "–",
            )
    return table


def wait_table(runs: list[RunTiming]) -> Table:
    table = Table(title="blocking waits per simulated second")
    table.add_column("run")
    table.add_column("process")
    for name in ("waits / s", "for a grant", "for a batch", "for a done", "blocked ms / s"):
        table.add_column(name, justify="right")
    for run in runs:
        for process in PROCESSES:
            v = run.values[process]

            def per_s(name: str, v: dict[str, list[float]] = v, run: RunTiming = run) -> str:
                return f"{sum(v[name]) / run.sim_s:.1f}" if name in v else "–"

            table.add_row(
                run.label,
                process,
                per_s("waits"),
                per_s("waits_grant"),
                per_s("waits_batch"),
                per_s("waits_done"),
                per_s("wait_ms"),
            )
    return table


def run_table(runs: list[RunTiming]) -> Table:
    table = Table(title="the run")
    table.add_column("run")
    table.add_column("sim s", justify="right")
    table.add_column("wall s (telewalk run)", justify="right")
    table.add_column("realtime factor", justify="right")
    table.add_column("recorded factor", justify="right")
    for key in REALTIME_KEYS:
        table.add_column(key, justify="right")
    for run in runs:
        recorded = run.metrics.get("realtime_factor")
        row = [
            run.label,
            f"{run.sim_s:g}",
            f"{run.command_wall_s:.1f}",
            f"{run.sim_s / run.command_wall_s:.2f}",
            f"{recorded:.2f}" if isinstance(recorded, float) else "–",
        ]
        for key in REALTIME_KEYS:
            value = run.metrics.get(key)
            row.append("–" if value is None else f"{value:g}")
        table.add_row(*row)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", type=Path, default=[MAIN_JOB])
    parser.add_argument("--duration-s", type=float, help="shorten each scenario to this")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), help="override the mode")
    parser.add_argument(
        "--lookahead",
        choices=("both", "on", "off"),
        default="both",
        help="lockstep: run with lookahead, without, or both (default)",
    )
    parser.add_argument("--no-warmup", action="store_true", help="skip the warm-up run")
    parser.add_argument("--out", type=Path, help="keep the runs here (default: a temp dir)")
    args = parser.parse_args()
    console = Console(width=200)
    with tempfile.TemporaryDirectory(prefix="bench-run-") as tmp:
        folder = args.out or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        runs: list[RunTiming] = []
        stems = [scenario.stem for scenario in args.scenarios]
        for index, scenario in enumerate(args.scenarios):
            # two files of one name (a scenario and its edited copy) get their own runs
            stem = (
                scenario.stem if stems.count(scenario.stem) == 1 else f"{index + 1}-{scenario.stem}"
            )
            doc = yaml.safe_load(scenario.read_text())
            mode = args.mode or doc.get("mode", "lockstep")
            base: dict[str, Any] = {}
            if args.duration_s is not None:
                base["duration_s"] = args.duration_s
            if not args.no_warmup:
                warm = scenario_variant(scenario, folder, stem, duration_s=WARMUP_S)
                run_scenario(warm, folder / f"{stem}-warmup", "lockstep", "warm-up")
            settings = ["on", "off"] if args.lookahead == "both" else [args.lookahead]
            if mode != "lockstep":
                settings = ["on"]
            for setting in settings:
                variant = scenario_variant(
                    scenario, folder, stem, **base, lookahead=setting == "on"
                )
                label = f"{stem} {mode}" + (f", lookahead {setting}" if mode == "lockstep" else "")
                console.print(f"running {label} …")
                runs.append(run_scenario(variant, folder / variant.stem, mode, label))
        for table in (tick_table(runs), step_table(runs), wait_table(runs), run_table(runs)):
            console.print(table)


if __name__ == "__main__":
    main()
