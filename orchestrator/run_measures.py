"""The measures of docs/measures.md from a run: the series out of a recording, into
:mod:`orchestrator.measures`.

:func:`measure_run` gives the metrics.json keys of :data:`MEASURE_KEYS`, each None
(``null``) when the run lacks what it needs (no robot, no link statistics, no walking, too
short a recording).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from orchestrator import measures
from orchestrator.measures import MEASURE_KEYS
from orchestrator.report import (
    BODY,
    HAND_RIGHT,
    ROBOT_FORWARD_XY,
    STEPS_TAKEN,
    WORLD_OFFSET,
    RunData,
)
from sides.bus import keys
from sides.units import NS_PER_MS, NS_PER_S

#: The robot's telemetry: the right wrist's measured force, world, the environment's on the
#: hand (sides/slave/site.py).
HAND_FORCE_RIGHT = "hand_force_right"


def series(data: RunData, site: str, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """A telemetry signal as (times s, values (n, k)), in time order; None if absent."""
    samples = data.telemetry.get(site, {}).get(name, [])
    if not samples:
        return None
    samples = sorted(samples, key=lambda s: s[0])
    times = np.array([t for t, _ in samples], dtype=float) / NS_PER_S
    values = np.array([np.atleast_1d(np.asarray(v, dtype=float)) for _, v in samples])
    keep = np.concatenate([[True], np.diff(times) > 0])  # one sample per time
    return times[keep], values[keep]


def one_way_delay_s(data: RunData, direction: str, key: str) -> float | None:
    """The measured mean one-way delay of ``key`` in ``direction`` (the last link
    statistics), s; None without statistics for it."""
    if data.link_stats is None:
        return None
    for entry in data.link_stats.links:
        if entry.direction == direction and entry.key == key and entry.delay_mean_ms is not None:
            return float(entry.delay_mean_ms) * NS_PER_MS / NS_PER_S
    return None


def _world_offset(data: RunData) -> np.ndarray:
    offsets = data.telemetry.get("master", {}).get(WORLD_OFFSET, [])
    return np.asarray(offsets[-1][1], dtype=float) if offsets else np.zeros(3)


def _sent_forces(data: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """The right hand's reference force as the master sent it: (times s, (n, 3))."""
    sent = sorted(data.master_out, key=lambda m: (m.t_ns, m.seq))
    if not sent:
        return None
    times = np.array([m.t_ns for m in sent], dtype=float) / NS_PER_S
    forces = np.array([m.right.wrench[:3] for m in sent], dtype=float)
    keep = np.concatenate([[True], np.diff(times) > 0])
    return times[keep], forces[keep]


def _received_forces(data: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """The right hand's reference force as the robot received it: (due times s, (n, 3));
    of two due at once, the later sample (what the robot applies last)."""
    got = sorted(data.master_out_delivered, key=lambda d: (d[0], d[1].t_ns))
    if not got:
        return None
    times = np.array([due for due, _ in got], dtype=float) / NS_PER_S
    forces = np.array([m.right.wrench[:3] for _, m in got], dtype=float)
    keep = np.concatenate([np.diff(times) > 0, [True]])  # the last of each due time
    return times[keep], forces[keep]


def _passivity(data: RunData) -> dict[str, float | None]:
    out: dict[str, float | None] = {
        "passivity_energy_min_J": None,
        "passivity_negative_share": None,
        "passivity_energy_min_master_J": None,
        "passivity_energy_min_robot_J": None,
    }
    master_hand = series(data, "master", HAND_RIGHT)
    robot_hand = series(data, "slave", HAND_RIGHT)
    sent = _sent_forces(data)
    received = _received_forces(data)
    if master_hand is None or robot_hand is None or sent is None or received is None:
        return out
    t_m, x_m = master_hand
    t_s, x_s = robot_hand
    po = measures.passivity_observer(
        t_m,
        measures.hold_last(*sent, t_m),
        x_m[:, :3],
        t_s,
        measures.hold_last(*received, t_s),
        x_s[:, :3],
    )
    if po is None:
        return out
    total = po.total_J
    out["passivity_energy_min_J"] = float(np.min(total))
    out["passivity_negative_share"] = measures.negative_share(po.times_s, total)
    out["passivity_energy_min_master_J"] = float(np.min(po.master_J))
    out["passivity_energy_min_robot_J"] = float(np.min(po.robot_J))
    return out


def measure_run(data: RunData) -> dict[str, Any]:
    """The keys of :data:`MEASURE_KEYS` from a run (docs/measures.md)."""
    out: dict[str, Any] = dict.fromkeys(MEASURE_KEYS)
    offset = _world_offset(data)
    master_hand = series(data, "master", HAND_RIGHT)
    robot_hand = series(data, "slave", HAND_RIGHT)
    back = one_way_delay_s(data, "slave_to_master", keys.SLAVE_OUT)
    if master_hand is not None and robot_hand is not None and back is not None:
        robot_in_master_world = robot_hand[1][:, :3] + offset
        out["ee_tracking_rms_delay_removed_m"] = measures.delayed_rms(
            master_hand[0], master_hand[1][:, :3], robot_hand[0], robot_in_master_world, back
        )
    there = one_way_delay_s(data, "master_to_slave", keys.MASTER_OUT)
    hand_force = series(data, "slave", HAND_FORCE_RIGHT)
    sent = _sent_forces(data)
    if sent is not None and hand_force is not None and there is not None:
        out["force_tracking_rms_N"] = measures.delayed_rms(
            sent[0], sent[1], hand_force[0], -hand_force[1][:, :3], -there
        )
    out |= _passivity(data)
    master_body = series(data, "master", BODY)
    robot_body = series(data, "slave", BODY)
    direction = np.array(ROBOT_FORWARD_XY)
    if master_body is not None and robot_body is not None:
        out["body_velocity_opposite_share"] = measures.opposite_velocity_share(
            master_body[0],
            measures.along(master_body[1], direction),
            robot_body[0],
            measures.along(robot_body[1], direction),
        )
    if robot_body is not None:
        out["body_oscillation_band_power_m2"] = measures.band_power_m2(
            robot_body[0], measures.along(robot_body[1], direction)
        )
    if master_body is not None:
        out["body_oscillation_band_power_master_m2"] = measures.band_power_m2(
            master_body[0], measures.along(master_body[1], direction)
        )
    if robot_body is not None and data.telemetry.get("slave", {}).get(STEPS_TAKEN):
        out["walking_speed_m_s"] = measures.walking_speed_m_s(robot_body[0], robot_body[1][:, :2])
    return out
