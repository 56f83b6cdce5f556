"""Tests of the admittance and person dynamics and their generated C (fmus/dynamics).

The master (eq. (8)) and slave (eq. (4)) steps are checked against scipy's ``expm`` of
the continuous systems and against closed-form responses; the person against its
formula; the generated C, compiled with gcc and called through ctypes, against the
CasADi functions.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from fmus.dynamics import (
    MAX_NORM_AH,
    N_AXES,
    N_STATE,
    N_TRANSLATIONS,
    N_UPPER,
    master_admittance_step,
    person_force,
    slave_admittance_step,
)
from fmus.dynamics.admittance import TAYLOR_DEGREE, THETA_TAYLOR, expm1_sx, phi_functions
from fmus.dynamics.codegen import MODELS, generate_all, generate_c
from fmus.dynamics.person import person_reference

#: The step sizes [s] of the brief: 1 ms and 0.1 ms.
STEPS_S = (1e-3, 1e-4)
#: Accuracy of a trajectory, relative to the peak of the response (the brief's bound).
PEAK_TOL = 1e-9
#: Agreement of one step with scipy's expm, relative to the size of the result.
EXPM_TOL = 1e-12
#: Agreement of the generated C with the CasADi functions.
C_TOL = 1e-12
DURATION_S = 0.5
SINE_HZ = 2.0
SEED = 20240611

# One axis per case of eq. (8): (m, b, k). Critical damping b² = 4 m k holds exactly.
UNDER = (2.0, 8.0, 400.0)
CRITICAL = (2.0, 20.0, 50.0)
OVER = (1.5, 60.0, 90.0)
SPRING_FREE = (3.0, 12.0, 0.0)
UNDER_ROT = (0.05, 0.2, 5.0)
OVER_ROT = (0.02, 1.0, 0.5)
MASTER_CASES = (UNDER, CRITICAL, OVER, SPRING_FREE, UNDER_ROT, OVER_ROT)
MASTER_M, MASTER_B, MASTER_K = (np.array(column) for column in zip(*MASTER_CASES, strict=True))
MASTER_FORCE = np.array([10.0, -5.0, 3.0, 2.0, 0.3, -0.1])

GCC_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra")
#: The one warning CasADi's output triggers: work arguments its functions do not use.
KNOWN_WARNING = re.compile(r"warning: unused parameter ‘(iw|w|mem)’ \[-Wunused-parameter\]")


def as_array(value: ca.DM) -> np.ndarray:
    return np.array(value, dtype=float).ravel()


# --- references ------------------------------------------------------------------------


def master_matrices(m: np.ndarray, b: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.zeros((N_STATE, N_STATE))
    a[:N_AXES, N_AXES:] = np.eye(N_AXES)
    a[N_AXES:, :N_AXES] = -np.diag(k / m)
    a[N_AXES:, N_AXES:] = -np.diag(b / m)
    b_u = np.vstack([np.zeros((N_AXES, N_AXES)), np.diag(1 / m)])
    return a, b_u


def slave_matrices(m: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m_inv = np.linalg.inv(m)
    a = np.zeros((N_STATE, N_STATE))
    a[:N_AXES, N_AXES:] = np.eye(N_AXES)
    a[N_AXES:, N_AXES:] = -m_inv @ np.diag(b)
    b_u = np.vstack([np.zeros((N_AXES, N_AXES)), m_inv])
    return a, b_u


def zoh_by_scipy(a: np.ndarray, b_u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A h}, ∫₀ʰ e^{A s} ds B_u)`` from scipy's expm of the augmented matrix."""
    n, n_u = b_u.shape
    z = np.zeros((n + n_u, n + n_u))
    z[:n, :n], z[:n, n:] = a, b_u
    e = scipy.linalg.expm(z * h)
    return e[:n, :n], e[:n, n:]


def upper_row_major(m: np.ndarray) -> np.ndarray:
    return np.array([m[i, j] for i in range(N_AXES) for j in range(i, N_AXES)])


def random_spd(rng: np.random.Generator, eigenvalues: np.ndarray) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((N_AXES, N_AXES)))
    m = q @ np.diag(eigenvalues) @ q.T
    return (m + m.T) / 2


def closed_form(
    m: float, b: float, k: float, x0: float, v0: float, f: float, t: float
) -> tuple[float, float]:
    """Position and velocity at ``t`` of ``m ẍ + b ẋ + k x = f`` (constant f) from ``(x0, v0)``."""
    if k == 0.0:
        v_ss, rate = f / b, b / m
        x = x0 + v_ss * t - (v0 - v_ss) / rate * math.expm1(-rate * t)
        return x, v_ss + (v0 - v_ss) * math.exp(-rate * t)
    y0 = x0 - f / k
    omega = math.sqrt(k / m)
    zeta = b / (2 * math.sqrt(k * m))
    sigma = zeta * omega
    if zeta < 1.0:
        omega_d = omega * math.sqrt(1 - zeta**2)
        c, s, decay = math.cos(omega_d * t), math.sin(omega_d * t), math.exp(-sigma * t)
        y = decay * (y0 * c + (v0 + sigma * y0) / omega_d * s)
        v = decay * (v0 * c - (omega**2 * y0 + sigma * v0) / omega_d * s)
    elif zeta == 1.0:
        decay = math.exp(-omega * t)
        y = (y0 + (v0 + omega * y0) * t) * decay
        v = (v0 - omega * (v0 + omega * y0) * t) * decay
    else:
        spread = omega * math.sqrt(zeta**2 - 1)
        slow, fast = -sigma + spread, -sigma - spread
        c_slow = (v0 - fast * y0) / (slow - fast)
        c_fast = y0 - c_slow
        y = c_slow * math.exp(slow * t) + c_fast * math.exp(fast * t)
        v = slow * c_slow * math.exp(slow * t) + fast * c_fast * math.exp(fast * t)
    return y + f / k, v


def closed_form_axes(state: np.ndarray, f: np.ndarray, t: float) -> np.ndarray:
    """:func:`closed_form` on the six master axes; ``state = (x[6], v[6])``."""
    out = np.empty(N_STATE)
    for i, (m, b, k) in enumerate(MASTER_CASES):
        out[i], out[N_AXES + i] = closed_form(m, b, k, state[i], state[N_AXES + i], f[i], t)
    return out


def step_force(_t: float) -> np.ndarray:
    return MASTER_FORCE


def sine_force(t: float) -> np.ndarray:
    return MASTER_FORCE * math.sin(2 * math.pi * SINE_HZ * t)


def master_trajectory(force: Callable[[float], np.ndarray], h: float) -> np.ndarray:
    """States at ``0, h, 2h, …`` from rest under ``force`` held over each step."""
    step = master_admittance_step()
    n = round(DURATION_S / h)
    out = np.zeros((n + 1, N_STATE))
    for i in range(n):
        out[i + 1] = as_array(step(out[i], force(i * h), MASTER_M, MASTER_B, MASTER_K, h))
    return out


def assert_peak_relative(got: np.ndarray, ref: np.ndarray, tol: float = PEAK_TOL) -> None:
    """Each state component's error over the trajectory is within ``tol`` of its peak."""
    peak = np.max(np.abs(ref), axis=0)
    error = np.max(np.abs(got - ref), axis=0)
    assert np.all(peak > 0)
    assert np.all(error <= tol * peak), (error / peak).max()


# --- the matrix exponential ------------------------------------------------------------


def expm1_numeric(x: np.ndarray) -> np.ndarray:
    """:func:`expm1_sx` evaluated at the numeric matrix ``x``."""
    sym = ca.SX.sym("x", *x.shape)
    return np.array(ca.Function("expm1", [sym], [expm1_sx(sym)])(x), dtype=float)


#: Terms kept of the backward-error series (the next one is below 1e-80 at θ₁₆).
N_SERIES_TERMS = 100
UNIT_ROUNDOFF = 2.0**-53


def backward_error_bound(degree: int, theta: float) -> float:
    """``Σ_k |c_k| θ^{k−1}``, ``c_k`` the exact coefficients of ``log(e^{−x} T_degree(x))``."""
    n = N_SERIES_TERMS
    # e^{−x} T_m(x) = 1 + g(x), g starting at x^{m+1}.
    g = [Fraction(0)] * (n + 1)
    for k in range(degree + 1, n + 1):
        g[k] = sum(
            Fraction((-1) ** (k - j), math.factorial(j) * math.factorial(k - j))
            for j in range(degree + 1)
        )
    log_series = [Fraction(0)] * (n + 1)
    power = [Fraction(1)] + [Fraction(0)] * n
    for order in range(1, n // (degree + 1) + 1):  # log(1 + g) = Σ (−1)^{j+1} g^j / j
        product = [Fraction(0)] * (n + 1)
        for i, coefficient in enumerate(power):
            if coefficient:
                for j in range(degree + 1, n + 1 - i):
                    product[i + j] += coefficient * g[j]
        power = product
        for i in range(n + 1):
            log_series[i] += Fraction((-1) ** (order + 1), order) * power[i]
    return sum(abs(float(c)) * theta ** (k - 1) for k, c in enumerate(log_series) if k)


def test_theta_is_the_double_precision_backward_error_bound() -> None:
    assert backward_error_bound(TAYLOR_DEGREE, THETA_TAYLOR) <= UNIT_ROUNDOFF * (1 + 1e-12)
    assert backward_error_bound(TAYLOR_DEGREE, THETA_TAYLOR * (1 + 1e-6)) > UNIT_ROUNDOFF
    assert MAX_NORM_AH >= 50.0


@pytest.mark.parametrize("norm", [1.0, 10.0, 50.0, 0.99 * MAX_NORM_AH])
def test_expm1_of_a_rotation_generator_is_double_precision(norm: float) -> None:
    """A skew-symmetric ``X`` (norm = spectral radius, nothing decays) up to ``MAX_NORM_AH``."""
    rng = np.random.default_rng(SEED)
    g = rng.standard_normal((4, 4))
    x = g - g.T
    x *= norm / np.linalg.norm(x, 1)
    got = expm1_numeric(x)
    ref = scipy.linalg.expm(x) - np.eye(4)
    assert np.linalg.norm(got - ref, 1) <= 1e-12 * np.linalg.norm(ref + np.eye(4), 1)


def test_expm1_keeps_small_increments_to_full_precision() -> None:
    """``exp(X) − I`` for ``‖X‖ = 1e-10`` to relative 1e-14 (no ``I + tiny`` cancellation)."""
    rng = np.random.default_rng(SEED)
    x = 1e-10 * rng.standard_normal((5, 5))
    ref = x + x @ x / 2  # the next term is below 1e-31
    got = expm1_numeric(x)
    assert np.linalg.norm(got - ref) <= 1e-14 * np.linalg.norm(ref)


# --- master, eq. (8) -------------------------------------------------------------------


def test_master_cases_cover_all_dampings() -> None:
    zeta = [b / (2 * math.sqrt(k * m)) if k else math.inf for m, b, k in MASTER_CASES]
    assert min(zeta) < 1.0 and 1.0 in zeta and any(1.0 < z < math.inf for z in zeta)
    assert MASTER_K[3] == 0.0


@pytest.mark.parametrize("h", STEPS_S)
@pytest.mark.parametrize("force", [step_force, sine_force], ids=["step", "sine"])
def test_master_matches_scipy_expm(h: float, force: Callable[[float], np.ndarray]) -> None:
    phi, gamma = zoh_by_scipy(*master_matrices(MASTER_M, MASTER_B, MASTER_K), h)
    got = master_trajectory(force, h)
    ref = np.zeros_like(got)
    for i in range(len(ref) - 1):
        ref[i + 1] = phi @ ref[i] + gamma @ force(i * h)
    assert_peak_relative(got, ref)


@pytest.mark.parametrize("h", STEPS_S)
def test_master_step_force_matches_closed_form(h: float) -> None:
    got = master_trajectory(step_force, h)
    times = h * np.arange(len(got))
    ref = np.array([closed_form_axes(np.zeros(N_STATE), MASTER_FORCE, t) for t in times])
    assert_peak_relative(got, ref)


@pytest.mark.parametrize("h", STEPS_S)
def test_master_held_sine_matches_closed_form(h: float) -> None:
    got = master_trajectory(sine_force, h)
    ref = np.zeros_like(got)
    for i in range(len(ref) - 1):
        ref[i + 1] = closed_form_axes(ref[i], sine_force(i * h), h)
    assert_peak_relative(got, ref)


def test_master_spring_free_axis_reaches_f_over_b() -> None:
    final = master_trajectory(step_force, 1e-3)[-1, N_AXES + 3]
    expected = closed_form(*SPRING_FREE, 0.0, 0.0, MASTER_FORCE[3], DURATION_S)[1]
    assert final == pytest.approx(expected, rel=1e-12)
    assert abs(final - MASTER_FORCE[3] / MASTER_B[3]) > 1e-2 * abs(final)  # still on its way
    h_long = 0.25
    assert np.linalg.norm(master_matrices(MASTER_M, MASTER_B, MASTER_K)[0] * h_long, 1) <= (
        MAX_NORM_AH
    )
    step = master_admittance_step()
    x = np.zeros(N_STATE)
    for _ in range(100):  # 25 s in long steps: axes 0 and 3 settle to double precision
        x = as_array(step(x, MASTER_FORCE, MASTER_M, MASTER_B, MASTER_K, h_long))
    assert x[N_AXES + 3] == pytest.approx(MASTER_FORCE[3] / MASTER_B[3], rel=1e-12)
    assert x[0] == pytest.approx(MASTER_FORCE[0] / MASTER_K[0], rel=1e-12)


#: Step norms ‖A h‖₁ up to the range the step is built for (50) and beyond it to its limit.
NORMS_AH = (1e-6, 0.5, 10.0, 50.0, 0.99 * MAX_NORM_AH)
#: Nearly undamped oscillators (‖A‖₁ = 2, |eigenvalues| 0.7 to 1.4): nothing decays within
#: a long step, so truncation errors of the exponential are not hidden by decay.
LIGHT_M = np.ones(N_AXES)
LIGHT_B = np.array([0.0, 0.01, 0.1, 0.0, 0.02, 0.5])
LIGHT_K = np.array([1.0, 1.0, 1.0, 0.5, 2.0, 1.0])


def assert_step_matches(
    got: np.ndarray,
    phi: np.ndarray,
    gamma: np.ndarray,
    x: np.ndarray,
    f: np.ndarray,
    tol: float = EXPM_TOL,
) -> None:
    """``got ≈ Φ x + Γ f`` to ``tol`` relative to the size of its two terms."""
    ref = phi @ x + gamma @ f
    scale = np.linalg.norm(phi, 1) * np.linalg.norm(x) + np.linalg.norm(gamma, 1) * (
        np.linalg.norm(f)
    )
    assert np.linalg.norm(got - ref) <= tol * scale, np.linalg.norm(got - ref) / scale


@pytest.mark.parametrize("norm_ah", NORMS_AH)
@pytest.mark.parametrize(
    "mbk",
    [(MASTER_M, MASTER_B, MASTER_K), (LIGHT_M, LIGHT_B, LIGHT_K)],
    ids=["cases", "light"],
)
def test_master_single_step_matches_scipy_up_to_large_norm(
    norm_ah: float, mbk: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> None:
    rng = np.random.default_rng(SEED)
    a, b_u = master_matrices(*mbk)
    h = norm_ah / np.linalg.norm(a, 1)
    phi, gamma = zoh_by_scipy(a, b_u, h)
    step = master_admittance_step()
    for _ in range(5):
        x, f = rng.standard_normal(N_STATE), rng.standard_normal(N_AXES)
        assert_step_matches(as_array(step(x, f, *mbk, h)), phi, gamma, x, f)


def test_master_zero_step_is_identity() -> None:
    x = np.arange(1.0, N_STATE + 1)
    got = as_array(master_admittance_step()(x, MASTER_FORCE, MASTER_M, MASTER_B, MASTER_K, 0.0))
    assert np.array_equal(got, x)


# --- slave, eq. (4) with M = Λ of eq. (7) ----------------------------------------------


def slave_parameters() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(SEED)
    m = random_spd(rng, np.array([0.8, 1.5, 3.0, 6.0, 12.0, 40.0]))
    b = rng.uniform(5.0, 30.0, N_AXES)
    return m, b


def test_slave_reference_is_full_spd() -> None:
    m, _ = slave_parameters()
    assert np.all(np.linalg.eigvalsh(m) > 0)
    assert np.all(np.abs(m[np.triu_indices(N_AXES, 1)]) > 1e-3)  # no structural zeros


@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2, 0.1])
def test_slave_matches_scipy_expm(h: float) -> None:
    rng = np.random.default_rng(SEED + 1)
    m, b = slave_parameters()
    phi, gamma = zoh_by_scipy(*slave_matrices(m, b), h)
    step = slave_admittance_step()
    for _ in range(5):
        x, f = rng.standard_normal(N_STATE), rng.standard_normal(N_AXES)
        got = as_array(step(x, f, upper_row_major(m), b, h))
        ref = phi @ x + gamma @ f
        assert np.linalg.norm(got - ref) <= EXPM_TOL * np.linalg.norm(ref)


@pytest.mark.parametrize("norm_ah", NORMS_AH)
@pytest.mark.parametrize("damping", [1.0, 0.01], ids=["damped", "light"])
def test_slave_single_step_matches_scipy_up_to_large_norm(norm_ah: float, damping: float) -> None:
    rng = np.random.default_rng(SEED + 2)
    m, b = slave_parameters()
    b = damping * b
    a, b_u = slave_matrices(m, b)
    h = norm_ah / np.linalg.norm(a, 1)
    phi, gamma = zoh_by_scipy(a, b_u, h)
    step = slave_admittance_step()
    for _ in range(5):
        x, f = rng.standard_normal(N_STATE), rng.standard_normal(N_AXES)
        assert_step_matches(as_array(step(x, f, upper_row_major(m), b, h)), phi, gamma, x, f)


def phi_by_scipy(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e^Y − I, φ₁(Y), φ₂(Y))`` from scipy's expm of ``[[Y, I, 0], [0, 0, I], [0, 0, 0]]``."""
    n = len(y)
    z = np.zeros((3 * n, 3 * n))
    z[:n, :n], z[:n, n : 2 * n], z[n : 2 * n, 2 * n :] = y, np.eye(n), np.eye(n)
    e = scipy.linalg.expm(z)
    return e[:n, :n] - np.eye(n), e[:n, n : 2 * n], e[:n, 2 * n :]


@pytest.mark.parametrize("norm", [1e-8, 0.5, 10.0, 50.0, 0.99 * MAX_NORM_AH])
def test_phi_functions_match_scipy(norm: float) -> None:
    """``e^Y − I, φ₁, φ₂`` of a symmetric negative-definite ``Y`` up to ``MAX_NORM_AH``."""
    rng = np.random.default_rng(SEED + 3)
    y = -random_spd(rng, np.array([1e-3, 0.1, 0.5, 1.0, 3.0, 10.0]))
    y *= norm / np.linalg.norm(y, 1)
    got = [np.array(v, dtype=float) for v in phi_functions()(y)]
    for g, ref, exact_size in zip(got, phi_by_scipy(y), (np.eye(N_AXES), 0, 0), strict=True):
        scale = np.linalg.norm(ref + exact_size, 1)
        assert np.linalg.norm(g - ref, 1) <= EXPM_TOL * scale, np.linalg.norm(g - ref, 1) / scale
        assert np.array_equal(g, g.T)


def test_phi_of_tiny_y_keeps_full_relative_precision() -> None:
    rng = np.random.default_rng(SEED)
    y = -1e-10 * random_spd(rng, np.arange(1.0, N_AXES + 1))
    e, phi1, phi2 = (np.array(v, dtype=float) for v in phi_functions()(y))
    assert np.linalg.norm(e - (y + y @ y / 2)) <= 1e-14 * np.linalg.norm(y)
    assert np.linalg.norm(phi1 - (np.eye(N_AXES) + y / 2)) <= 1e-15
    assert np.linalg.norm(phi2 - (np.eye(N_AXES) / 2 + y / 6)) <= 1e-15


def test_slave_with_inertia_changing_every_step_matches_scipy() -> None:
    """The Stack-of-Tasks case: a new SPD ``M = Λ`` (eq. (7)) at every step, nothing cached."""
    m0, b = slave_parameters()
    step = slave_admittance_step()
    h, x = 5e-3, np.zeros(N_STATE)
    got, ref = [], []
    x_ref = x.copy()
    for i in range(200):
        m = m0 + (0.5 + 0.4 * math.sin(0.1 * i)) * np.eye(N_AXES)
        f = np.sin(0.05 * i + np.arange(N_AXES))
        x = as_array(step(x, f, upper_row_major(m), b, h))
        phi, gamma = zoh_by_scipy(*slave_matrices(m, b), h)
        x_ref = phi @ x_ref + gamma @ f
        got.append(x)
        ref.append(x_ref)
        assert not np.array_equal(m, m0)
    assert_peak_relative(np.array(got), np.array(ref))


def test_slave_upper_triangle_is_row_major() -> None:
    m, b = slave_parameters()
    h, x, f = 1e-2, np.zeros(N_STATE), np.ones(N_AXES)
    step = slave_admittance_step()
    column_major = np.array([m[i, j] for j in range(N_AXES) for i in range(j + 1)])
    assert len(column_major) == N_UPPER
    right = as_array(step(x, f, upper_row_major(m), b, h))
    wrong = as_array(step(x, f, column_major, b, h))
    _, gamma = zoh_by_scipy(*slave_matrices(m, b), h)
    assert np.allclose(right, gamma @ f, rtol=1e-12, atol=0)
    assert not np.allclose(wrong, right, rtol=1e-6, atol=0)


def test_slave_constant_force_settles_to_b_inverse_f() -> None:
    """``M r̈ + B ṙ = f`` from rest: ``M ṙ + B r = f t`` at every step, and ``ṙ → B⁻¹ f``."""
    m, b = slave_parameters()
    f = np.array([3.0, -1.0, 0.5, 0.2, -0.4, 0.1])
    slowest = np.min(np.linalg.eigvals(np.linalg.solve(m, np.diag(b))).real)
    h = 0.05
    n = math.ceil(40.0 / slowest / h)  # e^{-40}: settled to double precision
    step = slave_admittance_step()
    x = np.zeros(N_STATE)
    for i in range(1, n + 1):
        x = as_array(step(x, f, upper_row_major(m), b, h))
        momentum = m @ x[N_AXES:] + b * x[:N_AXES]
        assert np.allclose(momentum, f * i * h, rtol=1e-12, atol=1e-12 * np.abs(f).max())
    assert np.allclose(x[N_AXES:], f / b, rtol=1e-12, atol=0)


def test_slave_singular_inertia_gives_nan_not_an_error() -> None:
    m, b = slave_parameters()
    singular = np.diag([1.0, 2.0, 0.0, 1.0, 1.0, 1.0])
    got = as_array(
        slave_admittance_step()(
            np.zeros(N_STATE), np.ones(N_AXES), upper_row_major(singular), b, 1e-3
        )
    )
    assert not np.any(np.isfinite(got))
    regular = as_array(
        slave_admittance_step()(np.zeros(N_STATE), np.ones(N_AXES), upper_row_major(m), b, 1e-3)
    )
    assert np.all(np.isfinite(regular))


# --- person ----------------------------------------------------------------------------

PERSON_K = np.array([300.0, 150.0, 500.0])
PERSON_D = np.array([20.0, 15.0, 40.0])
PERSON_P0 = np.array([0.4, -0.1, 1.0])
PERSON_V_PATH = np.array([0.2, 0.0, -0.05])
PERSON_A = np.array([0.05, 0.1, 0.02])
PERSON_FREQ_HZ = 0.7
PERSON_PHASE_RAD = 0.3


def person(t: float, p: np.ndarray, v: np.ndarray, k: np.ndarray, d: np.ndarray) -> np.ndarray:
    return as_array(
        person_force()(
            t, p, v, k, d, PERSON_P0, PERSON_V_PATH, PERSON_A, PERSON_FREQ_HZ, PERSON_PHASE_RAD
        )
    )


def test_person_force_is_the_formula() -> None:
    rng = np.random.default_rng(SEED)
    for t in (0.0, 0.37, 12.5):
        p, v = rng.standard_normal(N_TRANSLATIONS), rng.standard_normal(N_TRANSLATIONS)
        angle = 2 * math.pi * PERSON_FREQ_HZ * t + PERSON_PHASE_RAD
        p_ref = PERSON_P0 + PERSON_V_PATH * t + PERSON_A * math.sin(angle)
        v_ref = PERSON_V_PATH + 2 * math.pi * PERSON_FREQ_HZ * PERSON_A * math.cos(angle)
        expected = PERSON_K * (p_ref - p) + PERSON_D * (v_ref - v)
        got = person(t, p, v, PERSON_K, PERSON_D)
        assert np.allclose(got, expected, rtol=1e-13, atol=1e-13 * np.abs(expected).max())


def test_person_reference_velocity_is_the_derivative() -> None:
    zero, one = np.zeros(N_TRANSLATIONS), np.ones(N_TRANSLATIONS)
    delta = 1e-5
    for t in (0.0, 0.37, 12.5):
        # K = 1, D = 0 at p = 0 gives p_ref; K = 0, D = 1 at v = 0 gives ṗ_ref.
        central = person(t + delta, zero, zero, one, zero) - person(
            t - delta, zero, zero, one, zero
        )
        v_ref = person(t, zero, zero, zero, one)
        assert np.allclose(central / (2 * delta), v_ref, rtol=1e-8, atol=1e-9)
    t, p0, v_path, a = (
        ca.SX.sym(name, n) for name, n in [("t", 1), ("p0", 3), ("vp", 3), ("a", 3)]
    )
    freq, phase = ca.SX.sym("freq"), ca.SX.sym("phase")
    p_ref, v_ref = person_reference(t, p0, v_path, a, freq, phase)
    derivative = ca.Function("d", [t, p0, v_path, a, freq, phase], [ca.jacobian(p_ref, t) - v_ref])
    residual = as_array(derivative(0.37, PERSON_P0, PERSON_V_PATH, PERSON_A, PERSON_FREQ_HZ, 0.3))
    assert np.allclose(residual, 0.0, atol=1e-14)


# --- generated C -----------------------------------------------------------------------

C_INT = ctypes.c_longlong
C_REAL_P = ctypes.POINTER(ctypes.c_double)
#: The contract: name -> (input names and sizes, output names and sizes).
CONTRACT: dict[str, tuple[list[tuple[str, int]], list[tuple[str, int]]]] = {
    "tw_master_admittance_step": (
        [("x", 12), ("f", 6), ("m", 6), ("b", 6), ("k", 6), ("h", 1)],
        [("x_next", 12)],
    ),
    "tw_slave_admittance_step": (
        [("x", 12), ("f", 6), ("m_upper", 21), ("b", 6), ("h", 1)],
        [("x_next", 12)],
    ),
    "tw_person_force": (
        [
            ("t", 1),
            ("p", 3),
            ("v", 3),
            ("k", 3),
            ("d", 3),
            ("p0", 3),
            ("v_path", 3),
            ("a", 3),
            ("freq_hz", 1),
            ("phase_rad", 1),
        ],
        [("f", 3)],
    ),
}
#: The Python builders of the same functions.
BUILDERS: dict[str, Callable[[], ca.Function]] = {
    "tw_master_admittance_step": master_admittance_step,
    "tw_slave_admittance_step": slave_admittance_step,
    "tw_person_force": person_force,
}


class CompiledDynamics:
    """The generated C compiled with gcc into a shared library, called through ctypes."""

    def __init__(self, library: Path, warnings: str) -> None:
        self.lib = ctypes.CDLL(str(library))
        self.warnings = warnings

    def symbol(self, name: str, restype: object, *argtypes: object) -> Callable[..., object]:
        fn = getattr(self.lib, name)
        fn.restype, fn.argtypes = restype, list(argtypes)
        return fn

    def work(self, name: str) -> tuple[int, int, int, int]:
        sizes = [C_INT() for _ in range(4)]
        fn = self.symbol(f"{name}_work", ctypes.c_int, *[ctypes.POINTER(C_INT)] * 4)
        assert fn(*[ctypes.byref(s) for s in sizes]) == 0
        sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
        return sz_arg, sz_res, sz_iw, sz_w

    def sparsity_in(self, name: str, i: int) -> tuple[int, int, bool]:
        fn = self.symbol(f"{name}_sparsity_in", ctypes.POINTER(C_INT), C_INT)
        sp = fn(i)
        n_row, n_col = sp[0], sp[1]
        return n_row, n_col, bool(sp[2])

    def name_in(self, name: str, i: int) -> str:
        return self.symbol(f"{name}_name_in", ctypes.c_char_p, C_INT)(i).decode()

    def call(self, name: str, *inputs: np.ndarray | float) -> list[np.ndarray]:
        sz_arg, sz_res, sz_iw, sz_w = self.work(name)
        n_out = self.symbol(f"{name}_n_out", C_INT)()
        out_sizes = [size for _, size in CONTRACT[name][1]]
        buffers_in = [np.ascontiguousarray(np.atleast_1d(v), dtype=float) for v in inputs]
        buffers_out = [np.full(size, np.nan) for size in out_sizes]
        arg = (C_REAL_P * max(sz_arg, 1))(*[b.ctypes.data_as(C_REAL_P) for b in buffers_in])
        res = (C_REAL_P * max(sz_res, 1))(*[b.ctypes.data_as(C_REAL_P) for b in buffers_out])
        iw = (C_INT * max(sz_iw, 1))()
        w = (ctypes.c_double * max(sz_w, 1))()
        assert n_out == len(buffers_out)
        checkout = self.symbol(f"{name}_checkout", ctypes.c_int)
        release = self.symbol(f"{name}_release", None, ctypes.c_int)
        fn = self.symbol(
            name,
            ctypes.c_int,
            ctypes.POINTER(C_REAL_P),
            ctypes.POINTER(C_REAL_P),
            ctypes.POINTER(C_INT),
            ctypes.POINTER(ctypes.c_double),
            ctypes.c_int,
        )
        mem = checkout()
        try:
            assert fn(arg, res, iw, w, mem) == 0
        finally:
            release(mem)
        return buffers_out


#: The generated files of each model, and the one function each exports.
GENERATED_FILES = {
    "master": ("tw_master_dynamics", "tw_master_admittance_step"),
    "slave": ("tw_slave_dynamics", "tw_slave_admittance_step"),
    "person": ("tw_person_dynamics", "tw_person_force"),
}


@pytest.fixture(scope="module")
def compiled(tmp_path_factory: pytest.TempPathFactory) -> CompiledDynamics:
    """All three generated sources compiled separately and linked into one library."""
    gcc = shutil.which("gcc")
    assert gcc is not None, "gcc is needed to build the FMUs from source"
    out = tmp_path_factory.mktemp("tw_dynamics")
    paths = generate_all(out)
    assert [p.name for p in paths] == [
        f"{base}{ext}" for base, _ in GENERATED_FILES.values() for ext in (".c", ".h")
    ]
    objects, warnings = [], []
    for source in paths[::2]:
        obj = source.with_suffix(".o")
        build = subprocess.run(
            [gcc, *GCC_FLAGS, "-fPIC", "-c", str(source), "-o", str(obj)],
            capture_output=True,
            text=True,
            check=False,
            cwd=out,
        )
        assert build.returncode == 0, build.stderr
        objects.append(str(obj))
        warnings.append(build.stderr)
    library = out / "libtw_dynamics.so"
    link = subprocess.run(
        [gcc, "-shared", *objects, "-o", str(library)], capture_output=True, text=True, check=False
    )
    assert link.returncode == 0, link.stderr
    return CompiledDynamics(library, "".join(warnings))


@pytest.mark.parametrize("model", list(GENERATED_FILES))
def test_generate_c_writes_one_pair_per_model_with_only_its_function(
    model: str, tmp_path: Path
) -> None:
    base, name = GENERATED_FILES[model]
    source, header = generate_c(tmp_path, model)
    assert (source.name, header.name) == (f"{base}.c", f"{base}.h")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([source.name, header.name])
    exported = set(
        re.findall(r"CASADI_SYMBOL_EXPORT int (\w+)\(const casadi_real", source.read_text())
    )
    assert exported == {name}
    others = {n for b, n in GENERATED_FILES.values() if n != name}
    assert not any(other in source.read_text() for other in others)


def test_generate_c_refuses_an_unknown_model(tmp_path: Path) -> None:
    assert set(MODELS) == set(GENERATED_FILES)
    with pytest.raises(ValueError, match="no generated dynamics"):
        generate_c(tmp_path, "robot")


def test_generated_c_compiles_with_only_casadis_unused_parameter_warnings(
    compiled: CompiledDynamics,
) -> None:
    warnings = [line for line in compiled.warnings.splitlines() if "warning:" in line]
    unexpected = [line for line in warnings if not KNOWN_WARNING.search(line)]
    assert not unexpected, "\n".join(unexpected)


def test_generated_c_types_and_contract(compiled: CompiledDynamics) -> None:
    for base, _ in GENERATED_FILES.values():
        real_size = compiled.symbol(f"{base}_casadi_real_size", ctypes.c_int)()
        assert real_size == ctypes.sizeof(ctypes.c_double)
        assert compiled.symbol(f"{base}_casadi_int_size", ctypes.c_int)() == ctypes.sizeof(C_INT)
    for name, (inputs, outputs) in CONTRACT.items():
        assert compiled.symbol(f"{name}_n_in", C_INT)() == len(inputs)
        assert compiled.symbol(f"{name}_n_out", C_INT)() == len(outputs)
        for i, (arg_name, size) in enumerate(inputs):
            assert compiled.name_in(name, i) == arg_name
            assert compiled.sparsity_in(name, i) == (size, 1, True)
        sz_arg, sz_res, _, _ = compiled.work(name)
        assert (sz_arg, sz_res) == (len(inputs), len(outputs))
        function = BUILDERS[name]()
        assert function.name() == name
        assert function.name_in() == [n for n, _ in inputs]
        assert [function.numel_in(i) for i in range(len(inputs))] == [s for _, s in inputs]
        assert function.name_out() == [n for n, _ in outputs]
        assert [function.numel_out(i) for i in range(len(outputs))] == [s for _, s in outputs]
        assert all(function.sparsity_in(i).is_dense() for i in range(len(inputs)))
        assert all(function.sparsity_out(i).is_dense() for i in range(len(outputs)))


def random_inputs(name: str, rng: np.random.Generator) -> list[np.ndarray | float]:
    if name == "tw_master_admittance_step":
        return [
            rng.standard_normal(N_STATE),
            rng.standard_normal(N_AXES),
            rng.uniform(0.1, 5.0, N_AXES),
            rng.uniform(0.1, 50.0, N_AXES),
            rng.uniform(0.0, 500.0, N_AXES),
            float(rng.choice(STEPS_S)),
        ]
    if name == "tw_slave_admittance_step":
        m = random_spd(rng, rng.uniform(0.5, 20.0, N_AXES))
        return [
            rng.standard_normal(N_STATE),
            rng.standard_normal(N_AXES),
            upper_row_major(m),
            rng.uniform(1.0, 30.0, N_AXES),
            float(rng.choice(STEPS_S)),
        ]
    return (
        [float(rng.uniform(0, 10))]
        + [rng.standard_normal(N_TRANSLATIONS) for _ in range(7)]
        + [float(rng.uniform(0.1, 2.0)), float(rng.uniform(0, 2 * math.pi))]
    )


@pytest.mark.parametrize("name", list(CONTRACT))
def test_generated_c_matches_casadi_functions(compiled: CompiledDynamics, name: str) -> None:
    function = BUILDERS[name]()
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        inputs = random_inputs(name, rng)
        (got,) = compiled.call(name, *inputs)
        expected = as_array(function(*inputs))
        assert np.all(np.isfinite(expected))
        assert np.allclose(got, expected, rtol=C_TOL, atol=C_TOL * np.abs(expected).max())
