"""The measures of docs/measures.md on signals with a known answer (orchestrator/measures.py),
and from a small recording through the report (orchestrator/run_measures.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from orchestrator import measures
from orchestrator.recorder import Recorder
from orchestrator.report import METRIC_KEYS, compute_metrics, read_run
from orchestrator.run_measures import MEASURE_KEYS
from sides.bus import keys
from sides.bus.messages import (
    ArmReference,
    Batch,
    Delivery,
    LinkStats,
    LinkStatsEntry,
    MasterOut,
    Telemetry,
)

DT = 0.02  # the telemetry's 50 Hz
T = np.arange(0.0, 60.0, DT)


def _sine(amplitude: float, hz: float, t: np.ndarray = T) -> np.ndarray:
    return amplitude * np.sin(2 * math.pi * hz * t)


# -- tracking with a delay removed --------------------------------------------------------------


def test_a_pure_delay_has_no_delay_removed_error_and_a_plain_one() -> None:
    d = 0.14
    robot = np.column_stack([_sine(0.2, 0.25), np.zeros_like(T), 0.9 + _sine(0.05, 0.5)])
    master = np.column_stack(
        [_sine(0.2, 0.25, T - d), np.zeros_like(T), 0.9 + _sine(0.05, 0.5, T - d)]
    )
    removed = measures.delayed_rms(T, master, T, robot, d)
    plain = measures.delayed_rms(T, master, T, robot, 0.0)
    assert removed is not None and plain is not None
    assert removed < 1e-3  # linear interpolation between 20 ms samples only
    # |x(t) - x(t - d)| of a sine is 2 A sin(pi f d): about 0.043 m RMS here
    assert plain > 0.03


def test_the_delay_removed_error_keeps_an_offset_and_leaves_out_what_has_no_partner() -> None:
    robot = np.column_stack([T * 0.05, np.zeros_like(T), np.zeros_like(T)])
    master = robot + np.array([0.0, 0.03, 0.04])  # 5 cm off everywhere
    assert measures.delayed_rms(T, master, T, robot, 0.0) == pytest.approx(0.05)
    assert measures.delayed_rms(T, master, T, robot, 100.0) is None  # nothing to compare


def test_force_tracking_compares_the_reference_with_the_force_one_delay_later() -> None:
    d = 0.14
    reference = np.column_stack([_sine(10.0, 0.2), np.zeros_like(T), np.zeros_like(T)])
    exerted_late = np.column_stack([_sine(10.0, 0.2, T - d), np.zeros_like(T), np.zeros_like(T)])
    # the robot exerts the reference exactly, d later: no error with the delay removed
    removed = measures.delayed_rms(T, reference, T, exerted_late, -d)
    same_time = measures.delayed_rms(T, reference, T, exerted_late, 0.0)
    assert removed is not None and removed < 0.05
    assert same_time is not None and same_time > 1.0


# -- the passivity observer ----------------------------------------------------------------------


def test_a_spring_damper_port_takes_energy_and_a_negative_damper_gives_it() -> None:
    k, b = 300.0, 30.0
    x = np.column_stack([_sine(0.1, 0.3), np.zeros_like(T), np.zeros_like(T)])
    v = np.gradient(x, T, axis=0)
    passive = measures.port_energy_J(T, k * x + b * v, x)
    active = measures.port_energy_J(T, k * x - b * v, x)
    assert passive[0] == 0.0
    assert passive.min() >= -1e-6
    assert passive[-1] > 1.0  # b ∫ v² dt: about 30 · 0.5 · (0.19 m/s)² · 60 s ≈ 16 J
    assert active.min() < -1.0
    assert measures.negative_share(T, passive) == 0.0
    share = measures.negative_share(T, active)
    assert share is not None and share > 0.9


def test_a_spring_alone_stores_exactly_half_k_x_squared() -> None:
    k = 200.0
    x = _sine(0.1, 0.4)[:, None]
    energy = measures.port_energy_J(T, k * x, x)
    assert energy == pytest.approx(0.5 * k * x[:, 0] ** 2, abs=1e-12)


def test_a_lossless_link_has_no_total_energy_and_a_delayed_one_makes_some() -> None:
    x = np.column_stack([_sine(0.1, 0.3), np.zeros_like(T), np.zeros_like(T)])
    f = np.column_stack([_sine(20.0, 0.3) + 5.0, np.zeros_like(T), np.zeros_like(T)])
    po = measures.passivity_observer(T, f, x, T, f, x)
    assert po is not None
    assert np.abs(po.total_J).max() < 1e-9
    assert po.master_J.min() < -0.01  # each port alone swings both ways
    # the force forward and the motion back each 140 ms late (the master's hand is the robot's
    # d ago), with a force that opposes the motion: the link makes energy, on average
    # ½ F A ω sin(2 ω d) ≈ 0.95 W here
    d = 0.14
    f = np.column_stack([-_sine(20.0, 0.3), np.zeros_like(T), np.zeros_like(T)])
    f_late = np.column_stack([-_sine(20.0, 0.3, T - d), np.zeros_like(T), np.zeros_like(T)])
    x_early = np.column_stack([_sine(0.1, 0.3, T + d), np.zeros_like(T), np.zeros_like(T)])
    po = measures.passivity_observer(T, f, x, T, f_late, x_early)
    assert po is not None
    assert po.total_J[-1] == pytest.approx(-0.5 * 20.0 * 0.1 * 0.6 * math.pi * math.sin(
        1.2 * math.pi * d) * T[-1], rel=0.05)  # fmt: skip
    share = measures.negative_share(po.times_s, po.total_J)
    assert share is not None and share > 0.5


def test_hold_last_is_zero_before_the_first_value_and_holds_through_gaps() -> None:
    held = measures.hold_last([1.0, 2.0], [[1.0], [2.0]], [0.5, 1.0, 1.5, 2.0, 9.0])
    assert held[:, 0].tolist() == [0.0, 1.0, 1.0, 2.0, 2.0]


# -- bodies moving apart, oscillating, walking ---------------------------------------------------


def test_bodies_in_antiphase_move_in_opposite_directions_beyond_the_dead_band() -> None:
    operator = _sine(0.5, 0.1)
    robot = -_sine(0.5, 0.1)
    share = measures.opposite_velocity_share(T, operator, T, robot)
    assert share == pytest.approx(1.0)
    assert measures.opposite_velocity_share(T, operator, T, operator) == 0.0
    # both slower than the dead band (0.31 mm/s peak): never both moving
    assert measures.opposite_velocity_share(T, _sine(0.0005, 0.1), T, -_sine(0.0005, 0.1)) is None


def test_a_robot_an_eighth_period_late_moves_against_the_operator_a_quarter_of_the_time() -> None:
    operator = _sine(0.5, 0.05)
    robot = _sine(0.5, 0.05, T - 2.5)  # an eighth of a 20 s period late: 45° of 180°
    share = measures.opposite_velocity_share(T, operator, T, robot)
    assert share is not None and 0.2 < share < 0.3


def test_a_sine_inside_the_band_has_half_its_amplitude_squared_outside_nearly_nothing() -> None:
    t = np.arange(0.0, 100.0, DT)
    walk = np.clip((t - 13.0) * 0.057, 0.0, 1.7)  # a walk with its corners, like walk-together
    inside = measures.band_power_m2(t, _sine(0.02, 0.3, t))
    assert inside == pytest.approx(0.02**2 / 2, rel=0.05)
    above = measures.band_power_m2(t, _sine(0.02, 2.5, t))  # faster than the steps
    below = measures.band_power_m2(t, _sine(0.02, 0.02, t))  # the walk's own pace
    assert above is not None and above < 0.01 * inside
    assert below is not None and below < 0.05 * inside
    with_walk = measures.band_power_m2(t, walk + _sine(0.02, 0.3, t))
    assert with_walk == pytest.approx(inside, rel=0.25)
    assert measures.band_power_m2(t[:1000], _sine(0.02, 0.3, t[:1000])) is None  # 20 s: short


def test_the_walking_speed_counts_only_the_time_spent_walking() -> None:
    t = np.arange(0.0, 60.0, DT)
    # stands 10 s, walks 1 m along x in 20 s (0.05 m/s), stands 30 s
    x = np.clip((t - 10.0) * 0.05, 0.0, 1.0)
    sway = 0.05 * np.sin(2 * math.pi * 0.625 * t)  # the waist's sideways sway: no walking
    speed = measures.walking_speed_m_s(t, np.column_stack([x, sway]))
    # the 1.6 s smoothing turns each corner into a ramp, part of it above the dead band
    assert speed is not None and 0.045 < speed < 0.05
    assert measures.walking_speed_m_s(t, np.column_stack([x, np.zeros_like(t)])) == (
        pytest.approx(speed, rel=0.05)  # what is left of the sway after the smoothing
    )
    assert measures.walking_speed_m_s(t, np.zeros((len(t), 2))) is None


def test_times_must_increase() -> None:
    with pytest.raises(ValueError, match="increasing"):
        measures.port_energy_J([0.0, 0.0], [[1.0], [1.0]], [[0.0], [1.0]])


# -- from a recording ----------------------------------------------------------------------------


def _arm(fx: float) -> ArmReference:
    return ArmReference(wrench=(fx, 0.0, 0.0, 0.0, 0.0, 0.0), gripper=1.0)


def _stats(delay_ms: float) -> LinkStats:
    def entry(direction: str, key: str) -> LinkStatsEntry:
        return LinkStatsEntry.model_validate(
            dict(
                direction=direction, key=key, offered=1, sent=1, thinned=0, late=0, lost=0,
                delivered=1, stale=0, loss_bursts=0, mean_burst_length=None,
                delay_mean_ms=delay_ms, delay_std_ms=0.0, histogram_lo_ms=0.0,
                histogram_bin_ms=1.0, histogram=[],
            )
        )  # fmt: skip

    return LinkStats(
        t_ns=0,
        seq=0,
        links=[entry("master_to_slave", keys.MASTER_OUT), entry("slave_to_master", keys.SLAVE_OUT)],
    )


def _recording(path: Path, n: int = 2000, delay_steps: int = 7) -> Path:
    """A run of 40 s: the robot's hand moves along a sine, the master's follows it 7 steps
    (140 ms) late; the operator's force is a sine that the robot's wrist measures pressing back
    7 steps later (a perfect force tracking); the robot's waist walks 1 m."""
    step_ns = 20_000_000
    rec = Recorder(path, {})
    for k in range(n):
        t_ns = k * step_ns
        t = k * 0.02
        late = max(k - delay_steps, 0) * 0.02
        f = 10.0 * math.sin(2 * math.pi * 0.2 * t)
        f_late = 10.0 * math.sin(2 * math.pi * 0.2 * late)
        hand_robot = [0.3 + 0.1 * math.sin(2 * math.pi * 0.2 * t), -0.2, 0.9]
        hand_master = [0.3 + 0.1 * math.sin(2 * math.pi * 0.2 * late), -0.2, 0.9]
        body_x = min(max((t - 5.0) * 0.05, 0.0), 1.0)
        slave = {
            "hand_right_position": hand_robot,
            "hand_force_right": [-f_late, 0.0, 0.0],
            "body_position": [body_x, 0.0, 0.0],
            "steps_taken": float(k // 40),
        }
        master = {"hand_right_position": hand_master, "body_position": [body_x, 0.0, 0.0]}
        for site, values in (("slave", slave), ("master", master)):
            msg = Telemetry(t_ns=t_ns, seq=k, site=site, values=values)
            rec.write(keys.telemetry(site), msg, msg.encode())
        out = MasterOut(t_ns=t_ns, seq=k, right=_arm(f), left=_arm(0.0))
        rec.write(keys.MASTER_OUT, out, out.encode())
        if k >= delay_steps:
            sent = MasterOut(t_ns=(k - delay_steps) * step_ns, seq=k - delay_steps,
                             right=_arm(f_late), left=_arm(0.0))  # fmt: skip
            batch = Batch(
                t_ns=t_ns,
                seq=k,
                step=k,
                items=[Delivery(key=keys.MASTER_OUT, due_ns=t_ns, payload=sent.encode().decode())],
            )
            rec.write(keys.to_site("slave"), batch, batch.encode())
    stats = _stats(140.0)
    rec.write(keys.NETWORK_STATS, stats, stats.encode())
    rec.close()
    return path


def test_the_new_keys_follow_the_contracts_keys() -> None:
    assert set(MEASURE_KEYS) <= set(METRIC_KEYS)
    where = [METRIC_KEYS.index(k) for k in MEASURE_KEYS]
    assert where == sorted(where) and where[0] > METRIC_KEYS.index("delivery_late_ms_max")


def test_a_recording_gives_every_measure(tmp_path: Path) -> None:
    m = compute_metrics(read_run(_recording(tmp_path / "run.mcap")))
    assert m["ee_tracking_rms_m"] > 0.01  # the plain one sees the delay
    assert m["ee_tracking_rms_delay_removed_m"] < 1e-6
    assert m["force_tracking_rms_N"] < 1e-6
    for key in MEASURE_KEYS:
        assert key in m
    assert m["passivity_energy_min_J"] is not None and m["passivity_energy_min_J"] <= 0.0
    assert 0.0 <= m["passivity_negative_share"] <= 1.0
    assert m["passivity_energy_min_master_J"] <= 0.0 and m["passivity_energy_min_robot_J"] <= 0.0
    assert m["body_velocity_opposite_share"] == 0.0  # the same walk
    assert m["walking_speed_m_s"] == pytest.approx(0.05, rel=0.05)
    assert m["body_oscillation_band_power_m2"] == pytest.approx(
        m["body_oscillation_band_power_master_m2"]
    )


def test_without_the_parts_the_measures_are_null(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "empty.mcap", {})
    rec.close()
    m = compute_metrics(read_run(tmp_path / "empty.mcap"))
    assert all(m[key] is None for key in MEASURE_KEYS)
