"""Tests of the ZMP preview controller (:mod:`sides.slave.walking.preview`)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from sides.slave.walking.preview import (
    PreviewController,
    SupportPoint,
    ZmpReferenceWindow,
    augmented_system,
    cart_table,
    preview_gains,
    zmp_reference,
    zmp_reference_at,
)

G_M_S2 = 9.81
DT_S = 0.005
PREVIEW_S = 1.6
N_PREVIEW = 320

# Published gains of jrl-walkgen: repository jrl-umi3218/jrl-walkgen, file
# src/data/PreviewControlParameters.ini (commit d48485e878516251174f43d40257381ac52b25d8).
# Its layout (read by PreviewControl::ReadPrecomputedFile): z_c = 0.814 m, T = 0.005 s,
# preview 1.6 s, Kx (3 numbers), Ks, then the N = 320 preview weights F. jrl-walkgen applies
# u = −Kx x + Ks Σ(p_ref − p) + Σ_i F(i) p_ref(k + i + 1), i.e. Kx = Gx, Ks = Gi and
# F(i) = −Gd(i + 1) in Kajita's convention. The file does not state Q and R; our gains with
# Q = 1, R = 1e-6 reproduce every number to its 5 significant digits.
JRL_ZC_M = 0.814
JRL_KX = (72719.0, 21550.0, 177.01)
JRL_KS = 618.7
# fmt: off
JRL_F = (
    618.7, 777.51, 952.26, 1082.3, 1155.3, 1181.4, 1177, 1156.5, 1130.1, 1103.3, 1078.6, 1056.5,
    1036.5, 1018, 1000.5, 983.51, 966.87, 950.46, 934.24, 918.24, 902.46, 886.93, 871.66, 856.65,
    841.9, 827.41, 813.17, 799.17, 785.42, 771.9, 758.62, 745.57, 732.74, 720.13, 707.74, 695.56,
    683.59, 671.83, 660.26, 648.9, 637.74, 626.76, 615.98, 605.38, 594.96, 584.72, 574.66, 564.77,
    555.05, 545.5, 536.11, 526.89, 517.82, 508.91, 500.15, 491.55, 483.09, 474.77, 466.6, 458.58,
    450.68, 442.93, 435.31, 427.82, 420.45, 413.22, 406.11, 399.12, 392.25, 385.5, 378.87, 372.35,
    365.94, 359.64, 353.45, 347.37, 341.39, 335.52, 329.75, 324.07, 318.5, 313.01, 307.63, 302.33,
    297.13, 292.02, 286.99, 282.06, 277.2, 272.43, 267.74, 263.14, 258.61, 254.16, 249.78, 245.49,
    241.26, 237.11, 233.03, 229.02, 225.08, 221.21, 217.4, 213.66, 209.98, 206.37, 202.82, 199.33,
    195.9, 192.53, 189.21, 185.96, 182.76, 179.61, 176.52, 173.48, 170.5, 167.56, 164.68, 161.85,
    159.06, 156.32, 153.63, 150.99, 148.39, 145.84, 143.33, 140.86, 138.44, 136.06, 133.72,
    131.41, 129.15, 126.93, 124.75, 122.6, 120.49, 118.42, 116.38, 114.38, 112.41, 110.47, 108.57,
    106.7, 104.87, 103.06, 101.29, 99.547, 97.834, 96.15, 94.496, 92.87, 91.272, 89.701, 88.157,
    86.64, 85.149, 83.684, 82.244, 80.829, 79.438, 78.071, 76.727, 75.407, 74.11, 72.834, 71.581,
    70.349, 69.139, 67.949, 66.78, 65.63, 64.501, 63.391, 62.3, 61.228, 60.175, 59.139, 58.121,
    57.121, 56.138, 55.172, 54.223, 53.29, 52.373, 51.471, 50.586, 49.715, 48.86, 48.019, 47.193,
    46.381, 45.582, 44.798, 44.027, 43.27, 42.525, 41.793, 41.074, 40.367, 39.673, 38.99, 38.319,
    37.659, 37.011, 36.375, 35.749, 35.133, 34.529, 33.935, 33.351, 32.777, 32.213, 31.658,
    31.114, 30.578, 30.052, 29.535, 29.027, 28.527, 28.036, 27.554, 27.08, 26.614, 26.156, 25.706,
    25.263, 24.829, 24.401, 23.981, 23.569, 23.163, 22.765, 22.373, 21.988, 21.609, 21.238,
    20.872, 20.513, 20.16, 19.813, 19.472, 19.137, 18.808, 18.484, 18.166, 17.853, 17.546, 17.244,
    16.948, 16.656, 16.369, 16.088, 15.811, 15.539, 15.271, 15.008, 14.75, 14.496, 14.247, 14.002,
    13.761, 13.524, 13.291, 13.063, 12.838, 12.617, 12.4, 12.186, 11.977, 11.771, 11.568, 11.369,
    11.173, 10.981, 10.792, 10.606, 10.424, 10.245, 10.068, 9.895, 9.7247, 9.5573, 9.3929, 9.2312,
    9.0724, 8.9163, 8.7628, 8.612, 8.4639, 8.3182, 8.1751, 8.0344, 7.8961, 7.7603, 7.6267, 7.4955,
    7.3665, 7.2397, 7.1151, 6.9927, 6.8724, 6.7541, 6.6379, 6.5237, 6.4114, 6.3011, 6.1926,
    6.0861, 5.9813, 5.8784, 5.7773, 5.6778, 5.5801, 5.4841, 5.3897, 5.297, 5.2058, 5.1163, 5.0282,
)
# fmt: on


def _half_unit_5th_digit(value: float) -> float:
    """Half a unit of the 5th significant digit of ``value`` (its rounding tolerance)."""
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - 4)


def test_cart_table_matrices():
    a, b, c = cart_table(0.01, 0.8, G_M_S2)
    np.testing.assert_allclose(a, [[1.0, 0.01, 5e-5], [0.0, 1.0, 0.01], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(b, [1e-6 / 6.0, 5e-5, 0.01])
    np.testing.assert_allclose(c, [1.0, 0.0, -0.8 / G_M_S2])
    # Exact integration of a constant jerk: c = j t³/6 after one period from rest.
    x = a @ np.zeros(3) + b * 2.0
    assert x[0] == pytest.approx(2.0 * 0.01**3 / 6.0)


def test_gains_at_zc_0809_match_probe():
    """The probe on this machine: Gi ≈ 619.6, Gx ≈ (72607, 21453, 176.6) (u = −Gi Σe − Gx x)."""
    gains = preview_gains(DT_S, 0.809, G_M_S2, PREVIEW_S, 1.0, 1e-6)
    print("zc=0.809: Gi", gains.integral, "Gx", gains.state, "Gd[:3]", gains.preview[:3])
    assert gains.n_preview == N_PREVIEW
    assert abs(gains.integral - 619.6) <= 0.05
    for got, want, half_unit in zip(
        gains.state, (72607.0, 21453.0, 176.6), (0.5, 0.5, 0.05), strict=True
    ):
        assert abs(got - want) <= half_unit
    assert gains.preview[0] == -gains.integral


def test_gains_at_zc_0814_match_jrl_walkgen():
    """Gi, Gx and all 320 Gd equal jrl-walkgen's stored values to 5 significant digits."""
    gains = preview_gains(DT_S, JRL_ZC_M, G_M_S2, PREVIEW_S, 1.0, 1e-6)
    print("zc=0.814: Gi", gains.integral, "Gx", gains.state, "Gd[:3]", gains.preview[:3])
    assert len(JRL_F) == N_PREVIEW == gains.n_preview
    assert abs(gains.integral - JRL_KS) <= _half_unit_5th_digit(JRL_KS)
    for got, want in zip(gains.state, JRL_KX, strict=True):
        assert abs(got - want) <= _half_unit_5th_digit(want)
    published_gd = -np.array(JRL_F)
    tolerance = np.array([_half_unit_5th_digit(v) for v in JRL_F])
    assert np.all(np.abs(gains.preview - published_gd) <= tolerance)


def test_gains_match_independent_scipy_computation():
    """Same gains from scipy's DARE and an explicit Ãc power series, to 1e-9 relative."""
    zc = JRL_ZC_M
    gains = preview_gains(DT_S, zc, G_M_S2, PREVIEW_S, 1.0, 1e-6)
    a, b, c = cart_table(DT_S, zc, G_M_S2)
    a_aug, b_aug, i_aug = augmented_system(a, b, c)
    p = scipy.linalg.solve_discrete_are(a_aug, b_aug, i_aug @ i_aug.T, np.array([[1e-6]]))
    s = 1e-6 + (b_aug.T @ p @ b_aug).item()
    k = (b_aug.T @ p @ a_aug).ravel() / s
    a_closed = a_aug - np.outer(b_aug, k)
    gd = [-k[0]] + [
        (b_aug.T @ np.linalg.matrix_power(a_closed.T, j) @ (-a_closed.T @ p @ i_aug)).item() / s
        for j in range(N_PREVIEW - 1)
    ]
    np.testing.assert_allclose(gains.integral, k[0], rtol=1e-9)
    np.testing.assert_allclose(gains.state, k[1:], rtol=1e-9)
    np.testing.assert_allclose(gains.preview, gd, rtol=1e-9, atol=1e-9 * abs(gd[0]))


@pytest.fixture(scope="module")
def gains():
    return preview_gains(DT_S, 0.81, G_M_S2, PREVIEW_S, 1.0, 1e-6)


def _simulate(gains, footprints, duration_s, double_support_ratio, com0=(0.0, 0.0)):
    """(times of x(k+1), CoM, cart-table ZMP, ZMP reference at those times)."""
    controller = PreviewController(gains, com0)
    n = controller.reference_length
    times, coms, zmps, refs = [], [], [], []
    for k in range(round(duration_s / DT_S)):
        t = k * DT_S
        ref = zmp_reference(
            footprints, t, dt_s=DT_S, n_samples=n, double_support_ratio=double_support_ratio
        )
        com, _, _, zmp = controller.step(ref)
        times.append(t + DT_S)
        coms.append(com)
        zmps.append(zmp)
        refs.append(ref[1])  # p_ref(k + 1), the reference of the returned state
    return np.array(times), np.array(coms), np.array(zmps), np.array(refs)


def test_zmp_step_is_tracked_with_preview(gains):
    step_time_s, step_m = 2.0, 0.1
    footprints = [SupportPoint(0.0, 0.0, 0.0), SupportPoint(step_time_s, step_m, 0.0)]
    t, com, zmp, ref = _simulate(gains, footprints, 5.0, 0.0)
    settled = t >= step_time_s + 0.5
    rms_m = np.sqrt(np.mean((zmp[settled, 0] - ref[settled, 0]) ** 2))
    assert rms_m < 0.005
    assert com[-1, 0] == pytest.approx(step_m, abs=1e-4)
    before = np.searchsorted(t, step_time_s - 0.1)
    assert com[before, 0] > 0.01  # the CoM moves ahead of the ZMP step: preview
    assert np.all(com[t < step_time_s - PREVIEW_S - 0.1, 0] == pytest.approx(0.0, abs=1e-6))
    np.testing.assert_allclose(com[:, 1], 0.0, atol=1e-12)


def test_walking_pattern_from_six_footprints(gains):
    """Standing 1.2 s (the preview must see the start coming), six steps, standing."""
    period_s, width_m, stride_m = 0.8, 0.19, 0.2
    half = width_m / 2.0
    feet = [(0.0, -half), (stride_m, half), (2 * stride_m, -half), (3 * stride_m, half)]
    feet += [(4 * stride_m, -half), (4 * stride_m, half)]
    start_s = 1.2
    footprints = [SupportPoint(start_s, 0.0, 0.0)]
    footprints += [
        SupportPoint(start_s + (i + 1) * period_s, x, y) for i, (x, y) in enumerate(feet)
    ]
    footprints.append(SupportPoint(start_s + 7 * period_s, 4 * stride_m, 0.0))
    _, com, zmp, ref = _simulate(gains, footprints, 9.0, 0.2)
    assert len(feet) == 6
    assert np.all(np.abs(com[:, 1]) < half)
    assert np.max(np.abs(com[:, 1])) > 0.03  # it does sway towards the supports
    assert np.max(np.abs(zmp - ref)) < 0.05
    assert com[-1] == pytest.approx([4 * stride_m, 0.0], abs=1e-3)
    assert np.all(np.diff(com[:, 0]) > -1e-4)  # no walking backwards


def test_zmp_reference_double_support_is_linear():
    prints = [SupportPoint(0.0, 0.0, 0.0), SupportPoint(1.0, 0.2, -0.1)]
    ref = zmp_reference(prints, -0.5, dt_s=0.1, n_samples=21, double_support_ratio=0.2)
    t = -0.5 + 0.1 * np.arange(21)
    assert ref.shape == (21, 2)
    np.testing.assert_allclose(ref[t < 0.79], 0.0)  # standing on footprint 0 until 0.8 s
    np.testing.assert_allclose(ref[np.isclose(t, 0.9)], [[0.1, -0.05]], atol=1e-12)
    np.testing.assert_allclose(ref[t > 0.99], [[0.2, -0.1]] * int(np.sum(t > 0.99)))


def _random_supports(rng: np.random.Generator, start_s: float, count: int) -> list[SupportPoint]:
    """``count`` support points from ``start_s``, 0.3–0.9 s apart, within ±0.3 m."""
    times = start_s + np.cumsum(rng.uniform(0.3, 0.9, count))
    xy = rng.uniform(-0.3, 0.3, (count, 2))
    return [SupportPoint(float(t), float(x), float(y)) for t, (x, y) in zip(times, xy, strict=True)]


@pytest.mark.parametrize("ratio", [0.0, 0.2, 1.0])
def test_the_shifted_window_is_the_recomputed_reference_bit_for_bit(ratio: float) -> None:
    """Shifted by one sample per period while the supports stay, recomputed when they change
    (a point appended, the list replaced) or the period jumps: the window is, to the last
    bit, the reference computed from scratch at t_i = (k + i) dt."""
    rng = np.random.default_rng(7)
    n = N_PREVIEW + 1
    window = ZmpReferenceWindow(DT_S, n, ratio)
    supports = _random_supports(rng, 0.5, 4)
    shifted = 0
    k = 0
    while k < 2400:
        if rng.random() < 0.004:
            supports = supports + _random_supports(rng, supports[-1].time_s, 1)
        elif rng.random() < 0.002:
            supports = _random_supports(rng, k * DT_S - 0.5, 5)
        before = window._first, window._supports  # what it held
        ref = window.at(supports, k)
        shifted += before == (k - 1, tuple(supports))
        expected = zmp_reference_at(
            supports, DT_S * np.arange(k, k + n), double_support_ratio=ratio
        )
        np.testing.assert_array_equal(ref, expected)
        k += 1 if rng.random() < 0.995 else 7
    assert shifted > 2000  # the shift was taken, not only the recomputation


def test_the_window_on_integer_time_is_the_reference_on_summed_time_to_round_off() -> None:
    """k dt and the running sum Σ dt of 2000 periods agree to 1e-12 s, and so do the
    references sampled at them, to round-off (the ramps' slopes times the times' gap)."""
    rng = np.random.default_rng(3)
    supports = _random_supports(rng, 0.2, 20)
    n = N_PREVIEW + 1
    window = ZmpReferenceWindow(DT_S, n, 0.2)
    t_sum = 0.0
    for k in range(2000):
        assert abs(k * DT_S - t_sum) < 1e-12
        old = zmp_reference(supports, t_sum, dt_s=DT_S, n_samples=n, double_support_ratio=0.2)
        np.testing.assert_allclose(window.at(supports, k), old, rtol=0.0, atol=1e-9)
        t_sum += DT_S


def test_at_rest_off_origin_stays_at_rest(gains):
    com0 = (0.3, -0.2)
    controller = PreviewController(gains, com0)
    ref = np.tile(com0, (controller.reference_length, 1))
    for _ in range(400):
        com, vel, _, zmp = controller.step(ref)
    np.testing.assert_allclose(com, com0, atol=1e-9)
    np.testing.assert_allclose(vel, 0.0, atol=1e-9)
    np.testing.assert_allclose(zmp, com0, atol=1e-9)


def test_set_state_replaces_position_and_velocity(gains):
    controller = PreviewController(gains)
    controller.set_state((0.01, -0.02), (0.1, 0.2))
    np.testing.assert_allclose(controller.state[:2], [[0.01, -0.02], [0.1, 0.2]])
    np.testing.assert_allclose(controller.state[2], 0.0)
    controller.set_state((0.0, 0.0), (0.0, 0.0), (1.0, -1.0))
    np.testing.assert_allclose(controller.state[2], [1.0, -1.0])


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda c: c.step(np.zeros((320, 2))), "zmp_ref_future"),
        (lambda c: c.step(np.zeros((321, 3))), "zmp_ref_future"),
        (lambda c: c.step(np.full((321, 2), np.nan)), "zmp_ref_future"),
        (lambda c: c.reset((0.0, np.inf)), "com_xy_m"),
        (lambda c: c.reset((0.0,)), "com_xy_m"),
        (lambda c: c.set_state((0.0, 0.0), (np.nan, 0.0)), "com_vel_xy_m_s"),
        (lambda c: c.set_state((0.0, 0.0, 0.0), (0.0, 0.0)), "com_xy_m"),
        (lambda c: c.set_state((0.0, 0.0), (0.0, 0.0), (1.0,)), "com_acc_xy_m_s2"),
    ],
)
def test_controller_rejects_bad_inputs(gains, call, name):
    controller = PreviewController(gains)
    state = controller.state
    with pytest.raises(ValueError, match=name):
        call(controller)
    np.testing.assert_array_equal(controller.state, state)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt_s": 0.0}, "dt_s"),
        ({"com_height_m": -0.8}, "com_height_m"),
        ({"gravity_m_s2": math.nan}, "gravity_m_s2"),
        ({"preview_s": 0.0}, "preview_s"),
        ({"q_zmp": 0.0}, "q_zmp"),
        ({"r_jerk": -1e-6}, "r_jerk"),
    ],
)
def test_preview_gains_reject_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        preview_gains(**kwargs)


@pytest.mark.parametrize(
    ("footprints", "kwargs", "name"),
    [
        ([(0.0, 0.0)], {}, "footprints"),
        ([(1.0, 0.0, 0.0), (1.0, 0.1, 0.0)], {}, "footprints"),
        ([(0.0, np.nan, 0.0)], {}, "footprints"),
        ([(0.0, 0.0, 0.0)], {"double_support_ratio": 1.5}, "double_support_ratio"),
        ([(0.0, 0.0, 0.0)], {"dt_s": -0.005}, "dt_s"),
        ([(0.0, 0.0, 0.0)], {"n_samples": 0}, "n_samples"),
    ],
)
def test_zmp_reference_rejects_bad_inputs(footprints, kwargs, name):
    arguments = {"dt_s": DT_S, "n_samples": 10} | kwargs
    with pytest.raises(ValueError, match=name):
        zmp_reference(footprints, 0.0, **arguments)
