"""The measures of bilateral teleoperation, as plain functions of arrays (docs/measures.md).

Times are in s, positions in m, forces in N, energies in J (the unit is in each name); a
series is a 1-D array of times, strictly increasing, and an array of values with one row
per time. Nothing here knows a recording: :mod:`orchestrator.run_measures` takes the series
out of one, so each measure can be tested on signals with a known answer and used on any
data. A measure that has nothing to measure returns None (``null`` in metrics.json).

The constants are the definitions fixed in docs/measures.md before any run was measured.
"""

# The names carry their SI units with their capitals (force_N, energy_J), as the scenario
# format's fields do (pyproject: N815).
# ruff: noqa: N802, N803

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

#: The keys :func:`orchestrator.run_measures.measure_run` fills, in metrics.json's order.
MEASURE_KEYS: tuple[str, ...] = (
    "ee_tracking_rms_delay_removed_m",
    "force_tracking_rms_N",
    "passivity_energy_min_J",
    "passivity_negative_share",
    "passivity_energy_min_master_J",
    "passivity_energy_min_robot_J",
    "body_velocity_opposite_share",
    "body_oscillation_band_power_m2",
    "body_oscillation_band_power_master_m2",
    "walking_speed_m_s",
)

FloatArray = npt.NDArray[np.float64]

#: The bodies' positions are smoothed over this window (centred), s: one pair of 0.8 s steps,
#: the waist's surge and sway of each step (the window ``walk_distance_m`` uses).
BODY_SMOOTHING_S = 1.6
#: A body moves when its smoothed speed exceeds this, m/s: a third of the slowest walking the
#: scenarios script (0.03 m/s), far above a standing body.
MOVING_DEAD_BAND_M_S = 0.01
#: The band of the body's oscillation, Hz: above the walk's scripted segments (≥ 8 s), below
#: the steps' rate (1.25 Hz).
OSCILLATION_BAND_HZ = (0.1, 1.0)
#: The smoothed path is the position's content below this, Hz (the deviation from it: the
#: position high-passed by a zero-phase Butterworth filter of OSCILLATION_FILTER_ORDER).
OSCILLATION_CUTOFF_HZ = 0.05
OSCILLATION_FILTER_ORDER = 4
#: The filter's transients are cut at each end, s (three of its time constants 1/(2π fc)).
OSCILLATION_TRIM_S = 10.0
#: Welch's segments, s (Hann window, half overlapping): 0.025 Hz resolution, the main lobe
#: ±0.05 Hz, so the band's lower edge is two half-lobes above the cut-off.
WELCH_SEGMENT_S = 40.0
#: An energy below minus this is negative, J (above it is rounding).
NEGATIVE_ENERGY_TOLERANCE_J = 1e-6


def _times(times_s: npt.ArrayLike) -> FloatArray:
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1 or (len(t) > 1 and not np.all(np.diff(t) > 0)):
        raise ValueError("times must be a 1-D, strictly increasing array")
    return t


def _values(values: npt.ArrayLike, n: int) -> FloatArray:
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or len(v) != n:
        raise ValueError(f"values must have one row per time ({n}), not shape {v.shape}")
    return v


def interpolate(times_s: npt.ArrayLike, values: npt.ArrayLike, at_s: npt.ArrayLike) -> FloatArray:
    """``values`` (one row per time) interpolated linearly at ``at_s``, column by column
    (no extrapolation: the ends are held; callers keep ``at_s`` within the times)."""
    t = _times(times_s)
    v = _values(values, len(t))
    at = np.asarray(at_s, dtype=float)
    return np.column_stack([np.interp(at, t, v[:, i]) for i in range(v.shape[1])])


def hold_last(
    event_times_s: npt.ArrayLike, values: npt.ArrayLike, at_s: npt.ArrayLike
) -> FloatArray:
    """Zero-order hold: at each of ``at_s`` the latest of ``values`` whose event time is at or
    before it, zeros before the first (a force not sent yet is no force)."""
    t = _times(event_times_s)
    v = _values(values, len(t))
    at = np.asarray(at_s, dtype=float)
    idx = np.searchsorted(t, at, side="right") - 1
    held = np.zeros((len(at), v.shape[1]))
    known = idx >= 0
    held[known] = v[idx[known]]
    return held


def delayed_rms(
    times_s: npt.ArrayLike,
    values: npt.ArrayLike,
    other_times_s: npt.ArrayLike,
    other_values: npt.ArrayLike,
    lag_s: float,
) -> float | None:
    """RMS over ``times_s`` of ‖a(t) − b(t − lag_s)‖, with b (``other_*``) interpolated
    linearly; times whose t − lag_s lies outside b's times are left out. None if none is left.

    The master's hand against the robot's with the way back's delay d: ``lag_s = d``; the
    operator's reference force against the robot's hand force d later: ``lag_s = −d``.
    """
    t = _times(times_s)
    a = _values(values, len(t))
    t_b = _times(other_times_s)
    b = _values(other_values, len(t_b))
    if len(t) == 0 or len(t_b) == 0:
        return None
    at = t - lag_s
    inside = (at >= t_b[0]) & (at <= t_b[-1])
    if not inside.any():
        return None
    err = a[inside] - interpolate(t_b, b, at[inside])
    return float(math.sqrt(float(np.mean(np.sum(err**2, axis=1)))))


def port_energy_J(
    times_s: npt.ArrayLike, force_N: npt.ArrayLike, position_m: npt.ArrayLike
) -> FloatArray:
    """E(t_n) = Σ_k ½ (f(t_k−1) + f(t_k)) · (x(t_k) − x(t_k−1)), E(t_0) = 0: the work of
    ``force_N`` on the motion of ``position_m`` (Σ f · v Δt, v by differences of the positions,
    the force by the trapezoid, which keeps a spring's energy exact)."""
    t = _times(times_s)
    f = _values(force_N, len(t))
    x = _values(position_m, len(t))
    if f.shape != x.shape:
        raise ValueError(f"force {f.shape} and position {x.shape} differ in shape")
    if len(t) == 0:
        return np.zeros(0)
    work = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(work)])


@dataclass(frozen=True)
class PassivityObserver:
    """The energies through the link's two ports (docs/measures.md: into the link positive),
    J, on the master's times ``times_s`` (the robot's interpolated there)."""

    times_s: FloatArray
    master_J: FloatArray
    robot_J: FloatArray

    @property
    def total_J(self) -> FloatArray:
        """The energy the link has taken in, both ports."""
        return self.master_J + self.robot_J


def passivity_observer(
    master_times_s: npt.ArrayLike,
    master_force_N: npt.ArrayLike,
    master_position_m: npt.ArrayLike,
    robot_times_s: npt.ArrayLike,
    robot_force_N: npt.ArrayLike,
    robot_position_m: npt.ArrayLike,
) -> PassivityObserver | None:
    """Hannaford & Ryu's passivity observer of a force-forward, position-back link.

    At the master the link takes the force the master sends (``master_force_N``) and moves
    the master's hand (``master_position_m``): energy in ∫ f_m · v_m. At the robot it applies
    the force as received (``robot_force_N``) on the robot's hand (``robot_position_m``):
    energy out, so in −∫ f_s · v_s. Both by :func:`port_energy_J`, each on its own times; the
    result on the master's times within the robot's span. None when they do not overlap.
    """
    t_m = _times(master_times_s)
    t_s = _times(robot_times_s)
    if len(t_m) < 2 or len(t_s) < 2:
        return None
    e_m = port_energy_J(t_m, master_force_N, master_position_m)
    e_s = -port_energy_J(t_s, robot_force_N, robot_position_m)
    inside = (t_m >= t_s[0]) & (t_m <= t_s[-1])
    if inside.sum() < 2:
        return None
    return PassivityObserver(
        times_s=t_m[inside], master_J=e_m[inside], robot_J=np.interp(t_m[inside], t_s, e_s)
    )


def negative_share(
    times_s: npt.ArrayLike,
    energy_J: npt.ArrayLike,
    tolerance_J: float = NEGATIVE_ENERGY_TOLERANCE_J,
) -> float | None:
    """The share of the time ``energy_J`` is below −``tolerance_J``: the sample intervals whose
    end value is, over the span of the series. None for fewer than two samples."""
    t = _times(times_s)
    e = np.asarray(energy_J, dtype=float)
    if len(t) < 2:
        return None
    dt = np.diff(t)
    return float(np.sum(dt[e[1:] < -tolerance_J]) / (t[-1] - t[0]))


def sample_period_s(times_s: npt.ArrayLike) -> float:
    """The median interval of a series, s."""
    t = _times(times_s)
    if len(t) < 2:
        raise ValueError("a sample period needs two samples")
    return float(np.median(np.diff(t)))


def moving_average(values: npt.ArrayLike, window: int) -> FloatArray:
    """The centred mean over ``window`` samples (made odd: 2 h + 1) of each column, the ends
    padded with the end values."""
    v = np.asarray(values, dtype=float)
    one_d = v.ndim == 1
    v2 = v[:, None] if one_d else v
    half = max(int(window) // 2, 0)
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    padded = np.pad(v2, ((half, half), (0, 0)), mode="edge")
    out = np.column_stack(
        [np.convolve(padded[:, i], kernel, mode="valid") for i in range(v2.shape[1])]
    )
    return out[:, 0] if one_d else out


def _window_samples(times_s: FloatArray, window_s: float) -> int:
    return 2 * round(window_s / sample_period_s(times_s) / 2) + 1


def along(position_xy_m: npt.ArrayLike, direction_xy: npt.ArrayLike) -> FloatArray:
    """The horizontal positions ((n, 2) or more columns: x, y first) along ``direction_xy``."""
    p = np.asarray(position_xy_m, dtype=float)
    d = np.asarray(direction_xy, dtype=float)[:2]
    return np.asarray(p[:, :2] @ (d / np.linalg.norm(d)), dtype=float)


def smoothed_velocity_m_s(
    times_s: npt.ArrayLike, position_m: npt.ArrayLike, smoothing_s: float = BODY_SMOOTHING_S
) -> FloatArray:
    """The velocity of a 1-D position series: its centred moving average over ``smoothing_s``
    (ends padded), differentiated by central differences."""
    t = _times(times_s)
    x = np.asarray(position_m, dtype=float)
    smooth = moving_average(x, _window_samples(t, smoothing_s))
    return np.asarray(np.gradient(smooth, t), dtype=float)


def opposite_velocity_share(
    times_s: npt.ArrayLike,
    position_m: npt.ArrayLike,
    other_times_s: npt.ArrayLike,
    other_position_m: npt.ArrayLike,
    *,
    smoothing_s: float = BODY_SMOOTHING_S,
    dead_band_m_s: float = MOVING_DEAD_BAND_M_S,
) -> float | None:
    """Among the samples (on ``times_s``, the other's velocity interpolated) where both
    bodies' smoothed speeds (:func:`smoothed_velocity_m_s`, positions along the walk, 1-D)
    exceed ``dead_band_m_s``, the share whose velocities have opposite signs. None when they
    never both move."""
    t_a = _times(times_s)
    t_b = _times(other_times_s)
    if len(t_a) < 3 or len(t_b) < 3:
        return None
    v_a = smoothed_velocity_m_s(t_a, position_m, smoothing_s)
    v_b = smoothed_velocity_m_s(t_b, other_position_m, smoothing_s)
    inside = (t_a >= t_b[0]) & (t_a <= t_b[-1])
    v_a = v_a[inside]
    v_b = np.interp(t_a[inside], t_b, v_b)
    moving = (np.abs(v_a) > dead_band_m_s) & (np.abs(v_b) > dead_band_m_s)
    if not moving.any():
        return None
    return float(np.mean(np.sign(v_a[moving]) != np.sign(v_b[moving])))


def band_power_m2(
    times_s: npt.ArrayLike,
    position_m: npt.ArrayLike,
    *,
    band_hz: tuple[float, float] = OSCILLATION_BAND_HZ,
    cutoff_hz: float = OSCILLATION_CUTOFF_HZ,
    trim_s: float = OSCILLATION_TRIM_S,
    segment_s: float = WELCH_SEGMENT_S,
) -> float | None:
    """The power in ``band_hz`` of a 1-D position's deviation from its smoothed path, m²: the
    position high-passed at ``cutoff_hz`` (Butterworth of order OSCILLATION_FILTER_ORDER,
    zero-phase), ``trim_s`` cut at each end, then Welch's PSD (Hann, ``segment_s`` segments
    half overlapping, mean removed per segment, one-sided density) summed over the bins in
    the band times their width: a sine of amplitude A in the band gives A²/2. Non-uniform
    times are resampled at the median period first. None when the series is shorter than
    2 ``trim_s`` + ``segment_s``."""
    # scipy.signal costs about a second to import; every `telewalk` command imports this
    # module, so only the commands that measure an oscillation pay it.
    from scipy import signal

    t = _times(times_s)
    x = np.asarray(position_m, dtype=float)
    if len(t) < 3:
        return None
    dt = sample_period_s(t)
    uniform = np.arange(t[0], t[-1] + dt / 2, dt)
    if len(uniform) != len(t) or not np.allclose(uniform, t, atol=dt * 1e-6):
        x = np.interp(uniform, t, x)
    trim = round(trim_s / dt)
    nperseg = round(segment_s / dt)
    if len(x) - 2 * trim < nperseg or nperseg < 2:
        return None
    sos = signal.butter(
        OSCILLATION_FILTER_ORDER, cutoff_hz, btype="highpass", fs=1.0 / dt, output="sos"
    )
    deviation = signal.sosfiltfilt(sos, x)[trim : len(x) - trim]
    freqs, psd = signal.welch(
        deviation,
        fs=1.0 / dt,
        window="hann",
        nperseg=nperseg,
        noverlap=nperseg // 2,
        detrend="constant",
        scaling="density",
    )
    lo, hi = band_hz
    in_band = (freqs >= lo) & (freqs <= hi)
    return float(np.sum(psd[in_band]) * (freqs[1] - freqs[0]))


def walking_speed_m_s(
    times_s: npt.ArrayLike,
    position_xy_m: npt.ArrayLike,
    *,
    smoothing_s: float = BODY_SMOOTHING_S,
    dead_band_m_s: float = MOVING_DEAD_BAND_M_S,
) -> float | None:
    """The mean horizontal speed while walking: the positions ((n, 2): x, y) smoothed over
    ``smoothing_s`` (centred, ends padded); a sample interval is walking when its speed
    exceeds ``dead_band_m_s``; their distance over their duration. None if none is."""
    t = _times(times_s)
    if len(t) < 3:
        return None
    xy = _values(position_xy_m, len(t))[:, :2]
    smooth = moving_average(xy, _window_samples(t, smoothing_s))
    dist = np.linalg.norm(np.diff(smooth, axis=0), axis=1)
    dt = np.diff(t)
    walking = dist / dt > dead_band_m_s
    if not walking.any():
        return None
    return float(np.sum(dist[walking]) / np.sum(dt[walking]))
