"""The ``telewalk`` command."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, cast

from sides.registry import ROLES

if TYPE_CHECKING:
    from fmus.build import FmiVersion
    from sides.bus.session import BusConfig

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

DESCRIPTION = """\
telewalk — a distributed co-simulation of intercontinental bilateral
tele-cooperation with a walking humanoid (the Munich–Tsukuba experiment).

A run is four processes talking over Zenoh: the master site (operator and
haptic interface), the slave site (the robot), the network (the emulated
link) and the orchestrator (`telewalk run`), which starts the others
locally unless told they run elsewhere.
"""

EPILOG = """\
examples:
  telewalk validate scenarios/examples/bilateral-1dof.yaml
  telewalk run scenarios/examples/bilateral-1dof.yaml --out runs/b1
  telewalk run scenarios/examples/bilateral-1dof.yaml --seed 7 --mode realtime
  telewalk report runs/b1/run.mcap
  telewalk compare runs/b1/run.mcap runs/b2/run.mcap

two machines (the slave site in Tsukuba, the rest in Munich):
  tsukuba$ telewalk site slave --run-id exp1 --listen tcp/0.0.0.0:7447 \\
               --connect tcp/munich.example.org:7447
  munich$  telewalk run scenario.yaml --run-id exp1 --attach slave \\
               --listen tcp/0.0.0.0:7447

exit codes: 0 the run completed, 1 it ran but failed (a lost site, a fall),
2 bad input (the message names the field).
"""


def _add_bus_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("bus (Zenoh)")
    g.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)",
    )
    g.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="endpoint of a peer to connect to, e.g. tcp/10.0.0.2:7447 (repeatable)",
    )
    g.add_argument(
        "--bus-config",
        type=Path,
        metavar="FILE",
        help="a Zenoh JSON5 config file (TLS, access control); the flags above override it",
    )
    g.add_argument(
        "--multicast-scouting",
        action="store_true",
        help="also find peers by UDP multicast on the local network (off by default)",
    )


def _bus(args: argparse.Namespace) -> BusConfig:
    from sides.bus.session import BusConfig

    return BusConfig(
        listen=args.listen,
        connect=args.connect,
        config_file=args.bus_config,
        multicast_scouting=args.multicast_scouting,
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``telewalk`` command."""
    parser = argparse.ArgumentParser(
        prog="telewalk",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING or ERROR")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "run",
        help="run a scenario: launch (or attach) the sites, record, report",
        description="Run a YAML scenario and write DIR/run.mcap, metrics.json, tracking.png.",
    )
    p.add_argument("scenario", type=Path, help="the scenario file (YAML)")
    p.add_argument("--out", type=Path, help="output folder (default: runs/<scenario name>)")
    p.add_argument("--mode", choices=("lockstep", "realtime"), help="override the scenario's mode")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument(
        "--attach",
        action="append",
        default=[],
        choices=ROLES,
        metavar="ROLE",
        help="do not start this site: wait for one already running (repeatable)",
    )
    p.add_argument(
        "--run-id",
        help="the run's id (default: the scenario name, plus a random "
        "suffix when every site is local)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--start-timeout-s",
        type=float,
        default=60.0,
        help="fail the run if a site (local or attached) is not up within this wall time",
    )
    p.add_argument(
        "--step-timeout-s",
        type=float,
        default=30.0,
        help="fail the run if one lockstep step takes longer (wall time)",
    )
    _add_bus_flags(p)

    p = sub.add_parser(
        "site",
        help="run one site process (the orchestrator does this for local runs)",
        description="Run one site; it fetches the scenario from the orchestrator of --run-id.",
    )
    p.add_argument("role", choices=ROLES, help="which site: " + ", ".join(ROLES))
    p.add_argument("--run-id", required=True, help="the id of the run to join")
    p.add_argument(
        "--config-timeout-s",
        type=float,
        default=60.0,
        help="how long to wait for the orchestrator's scenario",
    )
    _add_bus_flags(p)

    p = sub.add_parser(
        "validate",
        help="check scenario files against the schema",
        description="Validate scenario files; exit 2 naming each bad field.",
    )
    p.add_argument("files", type=Path, nargs="+", help="scenario files")

    p = sub.add_parser("report", help="metrics.json and tracking.png from a recording")
    p.add_argument("recording", type=Path, help="a run.mcap")
    p.add_argument("--out", type=Path, help="output folder (default: beside the recording)")

    p = sub.add_parser(
        "table",
        help="the metrics of several runs side by side (Markdown), and an overlay plot",
        description="Print the runs' metrics as a Markdown table (docs/measures.md).",
    )
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="run folders or run.mcap")
    p.add_argument("--out", type=Path, help="also write the table to this file")
    p.add_argument("--plot", type=Path, help="the runs' x position over time, to this image")

    p = sub.add_parser(
        "render",
        help="the run as a video: both sites side by side, replayed from the recording",
        description="Replay RUN.mcap in MuJoCo, headless, both sites side by side with the "
        "time and the forces written over them, into an MP4 (H.264).",
    )
    p.add_argument("recording", type=Path, help="a run.mcap")
    p.add_argument("--out", type=Path, help="the video (default: run.mp4 beside the recording)")
    p.add_argument("--fps", type=int, default=25, help="frames per second (default 25)")

    p = sub.add_parser(
        "paper",
        help="run the paper's Fig. 6 and Fig. 7 scenarios and make the README's figures",
        description="Run scenarios/fig6-operator-leads.yaml and fig7-collaborator-leads.yaml, "
        "then write each tracking.png, the table of their measures and the overlay plot.",
    )
    p.add_argument("--scenarios", type=Path, default=Path("scenarios"), help="their folder")
    p.add_argument("--runs", type=Path, default=Path("runs"), help="where the runs go")
    p.add_argument(
        "--figures", type=Path, default=Path("docs/figures"), help="where the figures go"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser(
        "compare",
        help="check that two recordings hold the same messages (timing channels left out)",
    )
    p.add_argument("a", type=Path, help="a run.mcap")
    p.add_argument("b", type=Path, help="another run.mcap")

    p = sub.add_parser("schema", help="print the JSON Schema of the scenario format")
    p.add_argument(
        "--write",
        type=Path,
        nargs="?",
        const=True,
        metavar="PATH",
        help="write it to PATH instead (without PATH: the committed "
        "scenarios/schema/scenario-v1.schema.json)",
    )

    p = sub.add_parser(
        "fmu",
        help="build the FMUs (admittances, person) for other tools",
        description=(
            "Build telewalk's models as FMI 2.0 and FMI 3.0 Co-Simulation FMUs, with their "
            "C sources inside (fmpy compile rebuilds them), into OUT/fmi2 and OUT/fmi3."
        ),
    )
    fmu_sub = p.add_subparsers(dest="fmu_command", required=True, metavar="ACTION")
    b = fmu_sub.add_parser("build", help="build every FMU from source")
    b.add_argument("--out", type=Path, default=Path("fmus-built"), help="output folder")
    b.add_argument(
        "--fmi", choices=("2", "3", "both"), default="both", help="FMI version(s) to build"
    )
    b.add_argument("--model", action="append", help="only this model (repeatable)")
    e = fmu_sub.add_parser(
        "export",
        help="a scenario's loop as FMUs with its start values, and an SSP wiring them",
        description=(
            "Write OUT/fmi2/*.fmu and OUT/fmi3/*.fmu (operator and collaborator persons, "
            "master and slave admittances, the two link channels; start values from the "
            "scenario) and OUT/bilateral.ssp, the paper's force-position loop along one "
            "axis, which any SSP tool (e.g. libcosim) runs without telewalk."
        ),
    )
    e.add_argument("--scenario", type=Path, required=True, help="a scenario file")
    e.add_argument("--out", type=Path, required=True, help="output folder")
    return parser


def _cmd_validate(args: argparse.Namespace) -> int:
    from sides.registry import validation_context
    from sides.scenario import ScenarioError, load_scenario

    code = EXIT_OK
    context = validation_context()
    for path in args.files:
        try:
            sc = load_scenario(path, context=context)
        except ScenarioError as exc:
            print(f"{path}: invalid\n{exc}", file=sys.stderr)
            code = EXIT_BAD_INPUT
            continue
        line = f"{path}: ok ({sc.name}, {sc.duration_s:g} s, {sc.mode}, {sc.n_steps} steps"
        if sc.mode == "lockstep":
            line += (
                f" of {sc.step_ms} ms; smallest one-way delay {sc.smallest_delay_ms:g} ms, "
                f"lookahead {sc.lookahead_steps} step(s)"
            )
        print(line + ")")
    return code


def _cmd_run(args: argparse.Namespace) -> int:
    from orchestrator.run import RunOptions, run_scenario
    from sides.registry import validation_context
    from sides.scenario import ScenarioError, load_scenario_text

    try:
        scenario, text = load_scenario_text(args.scenario, context=validation_context())
        scenario = scenario.with_overrides(mode=args.mode, seed=args.seed)
    except ScenarioError as exc:
        print(f"{args.scenario}: invalid\n{exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    attach = tuple(args.attach) + tuple(r for r in ROLES if getattr(scenario.launch, r) == "attach")
    run_id = args.run_id
    if run_id is None:
        run_id = scenario.name if attach else f"{scenario.name}-{uuid.uuid4().hex[:8]}"
    try:
        from sides.bus.keys import check_run_id

        check_run_id(run_id)
    except ValueError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    out = args.out or Path("runs") / scenario.name
    overrides = {k: str(v) for k, v in (("mode", args.mode), ("seed", args.seed)) if v is not None}
    opts = RunOptions(
        scenario=scenario,
        scenario_text=text,
        out_dir=out,
        attach=attach,
        bus=_bus(args),
        run_id=run_id,
        progress=not args.no_progress,
        log_level=args.log_level,
        step_timeout_s=args.step_timeout_s,
        start_timeout_s=args.start_timeout_s,
        extra_metadata={"overrides": overrides} if overrides else {},
    )
    return run_scenario(opts)


def _cmd_site(args: argparse.Namespace) -> int:
    import faulthandler

    from sides.runtime import limit_native_threads

    limit_native_threads()  # before the site's modules import numpy

    from sides.logs import setup_logging
    from sides.runtime import Runtime

    faulthandler.enable()  # a native crash (MuJoCo, an FMU) leaves its stack in the site's log
    setup_logging(args.role, args.log_level)
    return Runtime(
        args.role,
        _bus(args),
        args.run_id,
        config_timeout_s=args.config_timeout_s,
    ).run()


def _cmd_report(args: argparse.Namespace) -> int:
    from orchestrator.report import write_outputs

    if not args.recording.is_file():
        print(f"{args.recording}: no such recording", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        metrics = write_outputs(args.recording, args.out or args.recording.parent)
    except Exception as exc:  # noqa: BLE001 - a broken file is bad input, not a crash
        print(f"{args.recording}: cannot be read as a telewalk recording: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(json.dumps(metrics, indent=2))
    return EXIT_OK


def _cmd_table(args: argparse.Namespace) -> int:
    from orchestrator.table import TableError, table

    try:
        text = table(args.runs, out=args.out, plot=args.plot)
    except TableError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    sys.stdout.write(text)
    return EXIT_OK


def _cmd_render(args: argparse.Namespace) -> int:
    from orchestrator.render import RenderError, render

    out = args.out or args.recording.with_name("run.mp4")
    if args.fps <= 0:
        print(f"--fps must be > 0, got {args.fps}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        frames = render(args.recording, out, fps=args.fps)
    except RenderError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{out}: {frames} frames at {args.fps} fps")
    return EXIT_OK


def _cmd_paper(args: argparse.Namespace) -> int:
    from orchestrator.paper import main as paper

    return paper(args.scenarios, args.runs, args.figures, progress=not args.no_progress)


def _cmd_compare(args: argparse.Namespace) -> int:
    from orchestrator.compare import compare_recordings, version_differences

    for path in (args.a, args.b):
        if not path.is_file():
            print(f"{path}: no such recording", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        differences = compare_recordings(args.a, args.b)
        versions = version_differences(args.a, args.b)
    except Exception as exc:  # noqa: BLE001 - a broken file is bad input, not a crash
        print(f"cannot compare {args.a} and {args.b}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if versions:
        # Said first, because it may explain the result: the exit code stays the content's.
        changed = ", ".join(f"{name} {x} vs {y}" for name, (x, y) in versions.items())
        print(f"warning: recorded with different package versions: {changed}", file=sys.stderr)
    for line in differences:
        print(line)
    print("same" if not differences else f"different: {len(differences)} channel(s)")
    return EXIT_OK if not differences else EXIT_FAILED


def _cmd_schema(args: argparse.Namespace) -> int:
    from sides.scenario import SCHEMA_PATH, scenario_json_schema_text

    text = scenario_json_schema_text()  # the same text as scenarios/schema/'s
    if args.write:
        out: Path = SCHEMA_PATH if args.write is True else args.write
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return EXIT_OK


def _cmd_fmu(args: argparse.Namespace) -> int:
    from fmus.build import build_all
    from fmus.exceptions import FmuError
    from fmus.models import MODELS

    if args.fmu_command == "export":
        return _fmu_export(args)

    names = args.model or list(MODELS)
    unknown = [n for n in names if n not in MODELS]
    if unknown:
        print(f"unknown model(s) {unknown}; known: {sorted(MODELS)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    # 2 or 3: the choices of --fmi
    versions: tuple[FmiVersion, ...] = (
        (2, 3) if args.fmi == "both" else (cast("FmiVersion", int(args.fmi)),)
    )
    try:
        built = build_all(args.out, [MODELS[n] for n in names], versions)
    except FmuError as exc:
        print(f"building the FMUs failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    for path in built:
        print(path)
    return EXIT_OK


def _fmu_export(args: argparse.Namespace) -> int:
    from fmus.exceptions import FmuError
    from orchestrator.export import export
    from sides.registry import validation_context
    from sides.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario, context=validation_context())
    except ScenarioError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        done = export(scenario, args.out)
    except FmuError as exc:
        print(f"exporting {args.scenario} failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    for path in sorted(done.fmus.values()):
        print(path)
    print(done.ssp)
    return EXIT_OK


COMMANDS = {
    "run": _cmd_run,
    "site": _cmd_site,
    "validate": _cmd_validate,
    "report": _cmd_report,
    "table": _cmd_table,
    "paper": _cmd_paper,
    "render": _cmd_render,
    "compare": _cmd_compare,
    "schema": _cmd_schema,
    "fmu": _cmd_fmu,
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``telewalk`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command != "site":
        from sides.logs import setup_logging

        setup_logging("orchestrator", args.log_level)
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        logging.getLogger(__name__).warning("interrupted")
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
