"""``telewalk table RUN…``: the metrics of several runs side by side (docs/measures.md).

A RUN is a run folder (``telewalk run --out DIR``) or its ``run.mcap``. Each run's metrics
are its ``metrics.json``, beside the recording, or, when there is none, computed from the
recording by :mod:`orchestrator.report` (nothing is written). :func:`markdown_table` makes
one row per metric, one column per run; :func:`plot_overlay` draws the runs' x positions.
A bad input raises :class:`TableError` naming it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.report import BODY, HAND_RIGHT, METRIC_KEYS, WORLD_OFFSET, RunData
from sides.units import NS_PER_S

RECORDING = "run.mcap"
METRICS = "metrics.json"
NULL = "—"


class TableError(Exception):
    """A RUN that is not a run, or whose files cannot be read (the message names it)."""


def _fixed(digits: int) -> Callable[[float], str]:
    return lambda v: f"{v:.{digits}f}"


def _significant(v: float) -> str:
    return f"{v:.3g}"


def _scientific(v: float) -> str:
    return f"{v:.2e}"


def _integer(v: float) -> str:
    return f"{round(v):d}"


#: The rows: metric key → (its name with the unit, how its value is written). Keys not
#: listed here (added later) are shown by their key, at three significant digits.
ROWS: dict[str, tuple[str, Callable[[float], str]]] = {
    "sim_time_s": ("sim time [s]", _fixed(1)),
    "wall_time_s": ("wall time [s]", _fixed(1)),
    "realtime_factor": ("realtime factor", _fixed(2)),
    "fell": ("fell", lambda v: "yes" if v else "no"),
    "ee_tracking_rms_m": ("right-hand tracking RMS, same time [m]", _fixed(4)),
    "ee_tracking_rms_delay_removed_m": ("right-hand tracking RMS, delay removed [m]", _fixed(4)),
    "force_tracking_rms_N": ("right-hand force tracking RMS, delay removed [N]", _fixed(2)),
    "body_deviation_rms_m": ("body deviation RMS, horizontal [m]", _fixed(3)),
    "body_velocity_opposite_share": ("bodies moving opposite ways [share]", _fixed(3)),
    "body_oscillation_band_power_m2": ("robot body oscillation 0.1–1 Hz [m²]", _scientific),
    "body_oscillation_band_power_master_m2": (
        "operator body oscillation 0.1–1 Hz [m²]",
        _scientific,
    ),
    "walking_speed_m_s": ("robot walking speed [m/s]", _fixed(3)),
    "steps_taken": ("steps taken", _integer),
    "walk_distance_m": ("waist path length [m]", _fixed(2)),
    "waist_travel_out_m": ("waist travel out [m]", _fixed(2)),
    "waist_travel_back_m": ("waist travel back [m]", _fixed(2)),
    "zmp_margin_min_m": ("ZMP margin, smallest [m]", _fixed(4)),
    "passivity_energy_min_J": ("link energy, smallest [J]", _significant),
    "passivity_negative_share": ("link energy negative [share of time]", _fixed(3)),
    "passivity_energy_min_master_J": ("master port energy, smallest [J]", _significant),
    "passivity_energy_min_robot_J": ("robot port energy, smallest [J]", _significant),
    "loss_measured": ("link loss measured [share]", _fixed(4)),
    "rtt_measured_ms": ("round trip measured [ms]", _fixed(1)),
    "sot_solve_ms_p99": ("SoT solve p99 [ms]", _fixed(3)),
    "pg_solve_ms_p99": ("pattern generator p99 [ms]", _fixed(3)),
    "deadlines_missed": ("deadlines missed", _integer),
    "deadlines_missed_master": ("deadlines missed, master", _integer),
    "deadlines_missed_slave": ("deadlines missed, robot", _integer),
    "deadlines_missed_network": ("deadlines missed, network", _integer),
    "late_ms_max": ("tick late, largest [ms]", _fixed(2)),
    "late_ms_p999": ("tick late p99.9 [ms]", _fixed(2)),
    "delivery_late_ms_max": ("delivery late, largest [ms]", _fixed(2)),
    "camera_frames_sent": ("camera frames sent", _integer),
    "camera_frames_received": ("camera frames received by the operator's display", _integer),
    "camera_frames_rejected": ("camera frames the display could not show", _integer),
}


@dataclass
class Run:
    """One column: where the run is, its name, its metrics, and its recording if it has one."""

    path: Path
    name: str
    metrics: dict[str, Any]
    recording: Path | None
    _data: RunData | None = field(default=None, repr=False)

    def data(self) -> RunData:
        """The recording, read once (the plot needs it)."""
        if self._data is None:
            if self.recording is None:
                raise TableError(f"{self.path}: no {RECORDING} to plot from")
            self._data = _read(self.recording)
        return self._data


def _read(recording: Path) -> RunData:
    from orchestrator.report import read_run

    try:
        return read_run(recording)
    except Exception as exc:  # a broken file is bad input, not a crash: re-raised as such
        raise TableError(f"{recording}: cannot be read as a telewalk recording: {exc}") from exc


def _scenario_name(recording: Path) -> str | None:
    from mcap.reader import make_reader

    try:
        with recording.open("rb") as fh:
            for record in make_reader(fh).iter_metadata():
                if record.name == "scenario":
                    return record.metadata.get("name") or None
    except Exception:  # noqa: BLE001 - the name is a courtesy: the metrics say if it is broken
        return None
    return None


def load_run(path: Path) -> Run:
    """The run at ``path`` (a run folder, or a ``run.mcap``/any ``.mcap`` file)."""
    if path.is_dir():
        folder, recording = path, path / RECORDING
    elif path.is_file() and path.suffix == ".mcap":
        folder, recording = path.parent, path
    elif path.exists():
        raise TableError(f"{path}: not a run (give a run folder or its {RECORDING})")
    else:
        raise TableError(f"{path}: no such run folder or recording")
    found = recording if recording.is_file() else None
    metrics_file = folder / METRICS
    if metrics_file.is_file() and (found is None or recording.name == RECORDING):
        try:
            metrics = json.loads(metrics_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise TableError(f"{metrics_file}: not a readable metrics file: {exc}") from exc
        if not isinstance(metrics, dict):
            raise TableError(f"{metrics_file}: not a metrics file (not a JSON object)")
        run = Run(path, folder.name, metrics, found)
    elif found is not None:
        from orchestrator.report import compute_metrics

        data = _read(found)
        run = Run(path, folder.name, compute_metrics(data), found, data)
    else:
        raise TableError(f"{path}: not a run (no {METRICS} or {RECORDING} in {folder})")
    if found is not None and (scenario := _scenario_name(found)) and scenario != run.name:
        run.name = f"{run.name} ({scenario})"
    return run


def _cell(key: str, value: Any) -> str:
    if value is None:
        return NULL
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        _, fmt = ROWS.get(key, (key, _significant))
        return fmt(float(value))
    return str(value)


def _escape(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(runs: Sequence[Run]) -> str:
    """The runs' metrics as a Markdown table: the outcome, then every key of
    :data:`~orchestrator.report.METRIC_KEYS` (in :data:`ROWS`' order) and any other number
    the runs have."""
    keys = [k for k in ROWS if k in METRIC_KEYS] + [k for k in METRIC_KEYS if k not in ROWS]
    for run in runs:
        keys += [
            k
            for k, v in run.metrics.items()
            if k not in keys and isinstance(v, int | float) and not isinstance(v, bool)
        ]
    header = ["measure", *(_escape(r.name) for r in runs)]
    rows = [header, ["---"] + ["---:"] * len(runs)]
    rows.append(["outcome", *(_escape(str(r.metrics.get("outcome") or NULL)) for r in runs)])
    for key in keys:
        label = ROWS[key][0] if key in ROWS else key
        rows.append([_escape(label), *(_cell(key, r.metrics.get(key)) for r in runs)])
    return "".join("| " + " | ".join(row) + " |\n" for row in rows)


def _x_series(data: RunData, name: str, dx: float) -> tuple[np.ndarray, np.ndarray] | None:
    samples = sorted(data.telemetry.get("slave", {}).get(name, []), key=lambda s: s[0])
    if not samples:
        return None
    t = np.array([s[0] for s in samples], dtype=float) / NS_PER_S
    x = np.array([s[1][0] for s in samples], dtype=float) + dx
    return t, x


def plot_overlay(runs: Sequence[Run], path: Path) -> None:
    """The runs' robot x position over time, the body dashed and the right hand solid, one
    colour per run, in the master's world (as tracking.png)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datas = [run.data() for run in runs]  # every recording read before anything is drawn
    fig, ax = plt.subplots(figsize=(9, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    drawn = False
    for i, (run, data) in enumerate(zip(runs, datas, strict=True)):
        colour = colours[i % len(colours)]
        offsets = data.telemetry.get("master", {}).get(WORLD_OFFSET, [])
        dx = float(offsets[-1][1][0]) if offsets else 0.0
        for name, style, what in ((HAND_RIGHT, "-", "right hand"), (BODY, "--", "body")):
            series = _x_series(data, name, dx)
            if series is not None:
                ax.plot(*series, style, color=colour, label=f"{run.name}: {what}")
                drawn = True
    ax.set_xlabel("time in s")
    ax.set_ylabel("position x in m")
    ax.set_title("The robot's body (dashed) and right hand (solid), per run")
    if drawn:
        ax.legend(loc="best", fontsize="small")
    else:
        ax.text(0.5, 0.5, "no robot telemetry recorded", ha="center", transform=ax.transAxes)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=120)
    except (OSError, ValueError) as exc:
        raise TableError(f"{path}: cannot write the plot: {exc}") from exc
    finally:
        plt.close(fig)


def table(paths: Sequence[Path], out: Path | None = None, plot: Path | None = None) -> str:
    """The table of the runs at ``paths`` (written to ``out`` too), and their overlay plot at
    ``plot``; returns the table."""
    runs = [load_run(p) for p in paths]
    text = markdown_table(runs)
    if out is not None:
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise TableError(f"{out}: cannot write the table: {exc}") from exc
    if plot is not None:
        plot_overlay(runs, plot)
    return text
