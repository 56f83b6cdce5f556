"""Metrics and plots of a run, computed from its recording alone (DESIGN.md §4).

``telewalk report RUN.mcap`` and the end of ``telewalk run`` both call
:func:`write_outputs`, so a report can be made again from any recording.

Every key of the contract is present; a key whose part does not exist in
the run (no walking robot, no Stack of Tasks yet) is ``null``, never made up.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

from orchestrator.measures import MEASURE_KEYS
from sides.bus import keys
from sides.bus.messages import Batch, Decoder, LinkStats, MasterOut, SlaveOut, Telemetry, Timing
from sides.units import NS_PER_MS, NS_PER_S

#: The keys of metrics.json (DESIGN.md §4), in the order they are written.
METRIC_KEYS: tuple[str, ...] = (
    "sim_time_s",
    "wall_time_s",
    "realtime_factor",
    "fell",
    "ee_tracking_rms_m",
    "body_deviation_rms_m",
    "steps_taken",
    "walk_distance_m",
    "zmp_margin_min_m",
    "loss_measured",
    "rtt_measured_ms",
    "sot_solve_ms_p99",
    "pg_solve_ms_p99",
    "waist_travel_out_m",
    "waist_travel_back_m",
    "deadlines_missed",
    "deadlines_missed_master",
    "deadlines_missed_slave",
    "deadlines_missed_network",
    "late_ms_max",
    "late_ms_p999",
    "delivery_late_ms_max",
    "camera_frames_sent",
    "camera_frames_received",
    "camera_frames_rejected",
    *MEASURE_KEYS,
)
#: The sites whose realtime deadlines the metrics count (``deadlines_missed_<site>``).
REALTIME_SITES = ("master", "slave", "network")
P999 = 99.9
#: Telemetry signal names the report reads (each site publishes them in its world frame).
HAND_RIGHT = "hand_right_position"
BODY = "body_position"
#: The robot site's telemetry: 1 once it has fallen (0 before), and the ZMP's distance inside
#: the support polygon (m, negative outside).
FELL = "fell"
ZMP_MARGIN = "zmp_margin_m"
#: The robot site's telemetry while walking is on: the steps completed so far.
STEPS_TAKEN = "steps_taken"
#: The waist's path is measured on its mean over this window, s: the body sways sideways by
#: about ±5 cm over each pair of steps (2 × 0.8 s), which is no distance walked.
WALK_SMOOTHING_S = 1.6
#: The robot stands facing world +x at t = 0 (its model): the direction of "out" and "back".
ROBOT_FORWARD_XY = (1.0, 0.0)
#: The master's telemetry: the offset from the robot's world to the master's (DESIGN.md §2:
#: computed once, when the first hand poses arrive); absent when the two worlds coincide.
WORLD_OFFSET = "world_offset"
#: Timing signals (wall clock, ``<site>/timing``) whose p99 the metrics report.
SOT_SOLVE = "sot_solve_ms"
PG_SOLVE = "pg_solve_ms"
P99 = 99.0
#: The robot site's head-camera topics (``slave/camera/left``, ``…/right``).
CAMERA_TOPIC_PREFIX = "slave/camera/"
#: The master's timing counters of the frames its head-mounted display decoded and refused.
FRAMES_RECEIVED = "frames_received"
FRAMES_REJECTED = "frames_rejected"
#: Link keys whose loss is the measured loss of the link (control traffic, not camera frames).
CONTROL_LINK_KEYS = (keys.MASTER_OUT, keys.SLAVE_OUT)
MASTER_COLOR = "black"
ROBOT_COLOR = "0.55"


@dataclass
class RunData:
    """What the report needs from a recording."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    #: site -> signal -> list of (t_ns, value)
    telemetry: dict[str, dict[str, list[tuple[int, Any]]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )
    #: site -> timing signal -> values (wall clock)
    timing: dict[str, dict[str, list[float]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )
    #: site -> per-tick timing series (``Timing.samples``) -> values, in order
    samples: dict[str, dict[str, list[float]]] = field(
        default_factory=lambda: defaultdict(lambda: defaultdict(list))
    )
    link_stats: LinkStats | None = None
    #: round trips seen by the master: arrival of slave/out minus the master sample it answers
    round_trips_ns: list[int] = field(default_factory=list)
    #: master/out as the master sent it, and as the robot received it: (due_ns, message)
    master_out: list[MasterOut] = field(default_factory=list)
    master_out_delivered: list[tuple[int, MasterOut]] = field(default_factory=list)
    #: head-camera frames the robot site sent (``slave/camera/<eye>`` messages recorded)
    camera_frames_sent: int = 0
    last_t_ns: int = 0


def read_run(mcap_path: Path) -> RunData:
    """Read the parts of a recording the report uses."""
    data = RunData()
    decoder = Decoder()
    with mcap_path.open("rb") as fh:
        reader = make_reader(fh)
        for record in reader.iter_metadata():
            data.metadata[record.name] = dict(record.metadata)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            topic = channel.topic
            data.last_t_ns = max(data.last_t_ns, message.log_time)
            if topic.startswith(CAMERA_TOPIC_PREFIX):
                data.camera_frames_sent += 1
            elif topic.endswith("/telemetry"):
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, Telemetry):
                    for name, value in msg.values.items():
                        data.telemetry[msg.site][name].append((msg.t_ns, value))
            elif topic.endswith("/timing"):
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, Timing):
                    for name, value in msg.values.items():
                        data.timing[msg.site][name].append(float(value))
                    for name, series in msg.samples.items():
                        data.samples[msg.site][name].extend(series)
            elif topic == keys.NETWORK_STATS:
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, LinkStats):
                    data.link_stats = msg
            elif topic == keys.to_site("master"):
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, Batch):
                    for item in msg.items:
                        if item.key != keys.SLAVE_OUT:
                            continue
                        inner = decoder.decode(item.key, item.payload)
                        if isinstance(inner, SlaveOut) and inner.master_t_ns >= 0:
                            data.round_trips_ns.append(item.due_ns - inner.master_t_ns)
            elif topic == keys.MASTER_OUT:
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, MasterOut):
                    data.master_out.append(msg)
            elif topic == keys.to_site("slave"):
                msg = decoder.decode(topic, message.data)
                if isinstance(msg, Batch):
                    for item in msg.items:
                        if item.key != keys.MASTER_OUT:
                            continue
                        inner = decoder.decode(item.key, item.payload)
                        if isinstance(inner, MasterOut):
                            data.master_out_delivered.append((item.due_ns, inner))
    return data


def _series(data: RunData, site: str, name: str) -> dict[int, np.ndarray]:
    return {t: np.asarray(v, dtype=float) for t, v in data.telemetry.get(site, {}).get(name, [])}


def _rms_at_same_time(
    a: dict[int, np.ndarray], b: dict[int, np.ndarray], dims: slice
) -> float | None:
    common = sorted(set(a) & set(b))
    if not common:
        return None
    err = [np.linalg.norm(a[t][dims] - b[t][dims]) for t in common]
    return float(math.sqrt(float(np.mean(np.square(err)))))


def _smoothed_xy(series: dict[int, np.ndarray], window_s: float) -> np.ndarray:
    """The horizontal positions of ``series`` (time order), each the mean over the
    ``window_s`` centred on it; (n, 2)."""
    times = np.array(sorted(series), dtype=float) / NS_PER_S
    xy = np.array([series[t][:2] for t in sorted(series)])
    if len(times) < 2:
        return xy
    dt = float(np.median(np.diff(times)))
    half = max(round(window_s / dt / 2), 0)
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    padded = np.pad(xy, ((half, half), (0, 0)), mode="edge")
    return np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)])


def walking_metrics(body: dict[int, np.ndarray], heading_xy: np.ndarray) -> dict[str, float]:
    """From the robot's waist positions (t_ns → (3,), world): the path length of its mean
    over WALK_SMOOTHING_S (``walk_distance_m``), its farthest excursion from the start along
    ``heading_xy`` (``waist_travel_out_m``) and how far it came back from there by the end
    (``waist_travel_back_m``)."""
    xy = _smoothed_xy(body, WALK_SMOOTHING_S)
    along = (xy - xy[0]) @ (heading_xy / np.linalg.norm(heading_xy))
    far = int(np.argmax(along))
    return {
        "walk_distance_m": float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))),
        "waist_travel_out_m": float(along[far]),
        "waist_travel_back_m": float(along[far] - along[-1]),
    }


def _float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None


def realtime_metrics(data: RunData) -> dict[str, Any]:
    """The deadlines of a realtime run (``null`` in lockstep): the ticks that started more
    than one tick period late, per site and in all; the ticks' lateness (largest, and
    p99.9 over every tick of every site); the largest delay from a message's due time to
    the tick that applied it."""
    out: dict[str, Any] = {}
    for site in REALTIME_SITES:
        missed = data.timing.get(site, {}).get("deadlines_missed")
        out[f"deadlines_missed_{site}"] = int(sum(missed)) if missed is not None else None
    counted = [v for k, v in out.items() if v is not None]
    out["deadlines_missed"] = sum(counted) if counted else None
    late = [v for site in data.timing.values() for v in site.get("late_ms_max", [])]
    out["late_ms_max"] = max(late) if late else None
    ticks = [v for site in data.samples.values() for v in site.get("late_ms", [])]
    out["late_ms_p999"] = float(np.percentile(ticks, P999)) if ticks else None
    delivery = [v for site in data.timing.values() for v in site.get("delivery_late_ms_max", [])]
    out["delivery_late_ms_max"] = max(delivery) if delivery else None
    return out


def compute_metrics(data: RunData) -> dict[str, Any]:
    """The metrics of DESIGN.md §4 from what the recording holds."""
    outcome = data.metadata.get("outcome", {})
    sim_s = _float(outcome, "sim_time_s")
    if sim_s is None:
        sim_s = data.last_t_ns / NS_PER_S
    wall_s = _float(outcome, "wall_time_s")
    metrics: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    metrics["sim_time_s"] = sim_s
    metrics["wall_time_s"] = wall_s
    metrics["realtime_factor"] = sim_s / wall_s if wall_s else None
    offsets = data.telemetry.get("master", {}).get(WORLD_OFFSET, [])
    offset = np.asarray(offsets[-1][1], dtype=float) if offsets else np.zeros(3)
    robot_hand = {t: v + offset for t, v in _series(data, "slave", HAND_RIGHT).items()}
    metrics["ee_tracking_rms_m"] = _rms_at_same_time(
        _series(data, "master", HAND_RIGHT), robot_hand, slice(0, 3)
    )
    robot_body = {
        t: np.concatenate([v[:2] + offset[:2], v[2:]])
        for t, v in _series(data, "slave", BODY).items()
    }
    metrics["body_deviation_rms_m"] = _rms_at_same_time(
        _series(data, "master", BODY), robot_body, slice(0, 2)
    )
    fell = [v for _, v in data.telemetry.get("slave", {}).get(FELL, [])]
    metrics["fell"] = any(float(v) > 0 for v in fell) if fell else None
    steps = data.telemetry.get("slave", {}).get(STEPS_TAKEN, [])
    if steps:  # the robot's walking is on
        metrics["steps_taken"] = int(steps[-1][1])
        waist = _series(data, "slave", BODY)
        metrics |= walking_metrics(waist, np.array(ROBOT_FORWARD_XY))
    margins = [float(v) for _, v in data.telemetry.get("slave", {}).get(ZMP_MARGIN, [])]
    metrics["zmp_margin_min_m"] = min(margins) if margins else None
    for key, signal in (("sot_solve_ms_p99", SOT_SOLVE), ("pg_solve_ms_p99", PG_SOLVE)):
        values = [v for site in data.timing.values() for v in site.get(signal, [])]
        metrics[key] = float(np.percentile(values, P99)) if values else None
    if data.link_stats is not None:
        control = [e for e in data.link_stats.links if e.key in CONTROL_LINK_KEYS]
        sent = sum(e.sent for e in control)
        metrics["loss_measured"] = sum(e.lost for e in control) / sent if sent else None
    if data.round_trips_ns:
        metrics["rtt_measured_ms"] = float(np.median(data.round_trips_ns)) / NS_PER_MS
    if data.metadata.get("run", {}).get("mode") == "realtime":
        metrics |= realtime_metrics(data)
    if data.camera_frames_sent:  # the cameras were on: what reached the operator's display
        master = data.timing.get("master", {})
        metrics["camera_frames_sent"] = data.camera_frames_sent
        for key, counter in (
            ("camera_frames_received", FRAMES_RECEIVED),
            ("camera_frames_rejected", FRAMES_REJECTED),
        ):
            counts = master.get(counter, [])
            metrics[key] = int(max(counts)) if counts else None
    from orchestrator.run_measures import measure_run  # it imports this module's names

    metrics |= measure_run(data)
    metrics["outcome"] = outcome.get("outcome")
    if outcome.get("failure"):
        metrics["failure"] = outcome["failure"]
    try:
        metrics["rejected_messages"] = json.loads(outcome.get("rejected_messages", "{}"))
    except ValueError:
        metrics["rejected_messages"] = None
    return metrics


def plot_tracking(
    data: RunData,
    path: Path,
    rtt_ms: float | None = None,
    loss: float | None = None,
) -> None:
    """The paper's Fig. 6/7: x of body (dashed), right hand (solid); master black, robot grey;
    the link's measured round trip ``rtt_ms`` and loss (a share) in the title when known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    drawn = False
    offsets = data.telemetry.get("master", {}).get(WORLD_OFFSET, [])
    robot_dx = float(offsets[-1][1][0]) if offsets else 0.0  # the robot in the master's world
    for site, color, who in (("master", MASTER_COLOR, "operator"), ("slave", ROBOT_COLOR, "robot")):
        for name, style, what in ((HAND_RIGHT, "-", "right hand"), (BODY, "--", "body")):
            series = data.telemetry.get(site, {}).get(name, [])
            if not series:
                continue
            t = np.array([s[0] for s in series], dtype=float) / NS_PER_S
            x = np.array([s[1][0] for s in series], dtype=float)
            if site == "slave":
                x = x + robot_dx
            ax.plot(t, x, style, color=color, label=f"{who} {what}")
            drawn = True
    ax.set_xlabel("time in s")
    ax.set_ylabel("position x in m")
    name = data.metadata.get("scenario", {}).get("name", "")
    link = []
    if rtt_ms is not None and math.isfinite(rtt_ms):
        link.append(f"round trip {rtt_ms:.0f} ms")
    if loss is not None and math.isfinite(loss):
        link.append(f"loss {100.0 * loss:.1f} %")
    title = f"Position tracking of body and end-effectors — {name}"
    ax.set_title(title + (f"\n({', '.join(link)})" if link else ""))
    if drawn:
        ax.legend(loc="best")
    else:
        ax.text(0.5, 0.5, "no position telemetry recorded", ha="center", transform=ax.transAxes)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(mcap_path: Path, out_dir: Path) -> dict[str, Any]:
    """Write ``metrics.json`` and ``tracking.png`` for a recording; returns the metrics."""
    data = read_run(mcap_path)
    metrics = compute_metrics(data)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    plot_tracking(
        data, out_dir / "tracking.png", metrics.get("rtt_measured_ms"), metrics.get("loss_measured")
    )
    return metrics
