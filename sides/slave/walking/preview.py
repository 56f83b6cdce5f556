"""ZMP preview control on the cart-table: the CoM pattern of the walking humanoid.

This is the pattern generator of Kajita et al., "Biped walking pattern generation by using
preview control of zero-moment point" (ICRA 2003), as implemented in jrl-walkgen, which the
reproduced paper used. It turns a ZMP reference (from the footprints) into a CoM trajectory
whose cart-table ZMP follows that reference, looking ``preview_s`` ahead.

Cart-table model (Kajita 2003)
==============================
Per horizontal axis, with the CoM c at the constant height z_c and gravity g, the state is
x = (c, ċ, c̈), the input is the jerk u = d³c/dt³ and the output is the ZMP

    p = c − (z_c / g) c̈ .

Holding the jerk constant over one period T gives the exact discretization

    x(k+1) = A x(k) + B u(k),   p(k) = C x(k),

    A = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],   B = [T³/6, T²/2, T]ᵀ,   C = [1, 0, −z_c/g]

(:func:`cart_table`).

Preview controller (Katayama et al., Int. J. Control 1985, as in Kajita 2003)
=============================================================================
With the ZMP error e(k) = p(k) − p_ref(k), the cost

    J = Σ_k [ Q e(k)² + R Δu(k)² ]

is minimized on the incremental system x̃(k) = (e(k), Δx(k)), Δx(k) = x(k) − x(k−1):

    x̃(k+1) = Ã x̃(k) + B̃ Δu(k) − Ĩ Δp_ref(k+1),

    Ã = [[1, CA], [0, A]],   B̃ = [CB; B],   Ĩ = [1, 0, 0, 0]ᵀ,   Q̃ = Q Ĩ Ĩᵀ .

P solves the discrete algebraic Riccati equation (DARE) of (Ã, B̃, Q̃, R) and

    K = (R + B̃ᵀ P B̃)⁻¹ B̃ᵀ P Ã = [Gi, Gx]      (Gi scalar, Gx a 1×3 row).

The preview gains, with Ãc = Ã − B̃ K, follow the recursion

    Gd(1) = −Gi,   X₁ = −Ãcᵀ P Ĩ,
    Gd(j) = (R + B̃ᵀ P B̃)⁻¹ B̃ᵀ X_{j−1},   X_j = Ãcᵀ X_{j−1}   (j = 2 … N),

and summing the incremental law over time gives the control (the integral action)

    u(k) = −Gi Σ_{i=0}^{k} e(i) − Gx x(k) − Σ_{j=1}^{N} Gd(j) p_ref(k + j)

(:func:`preview_gains`, :class:`PreviewController`). Gi > 0, Gx > 0 and Gd < 0 in this
convention. jrl-walkgen stores the same numbers as ``Ks = Gi``, ``Kx = Gx`` and
``F(i) = −Gd(i + 1)`` (its ``src/data/PreviewControlParameters.ini``, z_c = 0.814 m,
T = 5 ms, 1.6 s preview, Q = 1, R = 1e-6); :mod:`tests.test_preview` checks them.

Starting at rest
================
The preview is truncated at N samples, so Gx[0] + Σ_j Gd(j) ≠ 0 (about 287 s⁻³ for the
defaults). With a zero error sum, a robot at rest at c with p_ref = c would get the jerk
−c (Gx[0] + Σ Gd) ≠ 0. :meth:`PreviewController.reset` therefore sets the error sum to the
value that makes u = 0 at rest there, Σe = −(Gx[0] + Σ Gd) c / Gi, as if the robot had been
standing there forever. The integral keeps that bias while the robot walks.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sides.geometry import FloatArray
from sides.slave.walking.stabilizer import STANDARD_GRAVITY_M_S2, check_positive

DEFAULT_COM_HEIGHT_M: float = 0.81
"""CoM height z_c of an HRP-2 class robot [m]; pass the robot model's value."""
DEFAULT_DT_S: float = 0.005
"""Control period T of the pattern generator [s] (jrl-walkgen's 5 ms)."""
DEFAULT_PREVIEW_S: float = 1.6
"""Preview horizon [s] (N = 320 samples at 5 ms)."""
DEFAULT_Q_ZMP: float = 1.0
"""Weight Q of the squared ZMP error in the cost."""
DEFAULT_R_JERK: float = 1e-6
"""Weight R of the squared jerk increment Δu in the cost."""
DEFAULT_DOUBLE_SUPPORT_RATIO: float = 0.2
"""Share of each step period during which the ZMP reference moves between the feet."""

STATE_DIM: int = 3
"""Cart-table state per axis: (c, ċ, c̈)."""
AUGMENTED_DIM: int = STATE_DIM + 1
"""Incremental system state: (e, Δc, Δċ, Δc̈)."""
XY_DIM: int = 2
"""The pattern works on the horizontal axes x, y."""
POS, VEL, ACC = 0, 1, 2
"""Indices of the state's rows."""
FOOTPRINT_FIELDS: int = 3
"""A support point is (time_s, x_m, y_m)."""


def _finite_array(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``value`` as a float64 array of ``shape``, or ValueError naming ``name``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an array of shape {shape}, got {value!r}") from error
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def _frozen(array: FloatArray) -> FloatArray:
    """A read-only copy of ``array``."""
    copy = np.array(array, dtype=np.float64)
    copy.flags.writeable = False
    return copy


def cart_table(
    dt_s: float, com_height_m: float, gravity_m_s2: float = STANDARD_GRAVITY_M_S2
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact discretization (jerk held over ``dt_s``) of the cart-table of one axis.

    State x = (c, ċ, c̈) [m, m/s, m/s²], input the jerk u [m/s³], output the ZMP
    p = c − (z_c/g) c̈ [m]:

        A = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],  B = [T³/6, T²/2, T],  C = [1, 0, −z_c/g].

    Returns ``(A, B, C)`` with shapes (3, 3), (3,), (3,).
    """
    t = check_positive(dt_s, "dt_s")
    zc = check_positive(com_height_m, "com_height_m")
    g = check_positive(gravity_m_s2, "gravity_m_s2")
    a = np.array([[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    b = np.array([t**3 / 6.0, t * t / 2.0, t])
    c = np.array([1.0, 0.0, -zc / g])
    return a, b, c


@dataclass(frozen=True, eq=False)
class PreviewGains:
    """Gains of the preview controller u = −Gi Σe − Gx x − Σ_j Gd(j) p_ref(k+j).

    ``integral`` is Gi [s⁻³], ``state`` is Gx (3,) [s⁻³, s⁻², s⁻¹], ``preview`` is Gd (N,)
    [s⁻³] with ``preview[j − 1]`` = Gd(j), j = 1 … N. ``a``, ``b``, ``c`` are the cart-table
    matrices of :func:`cart_table` they were computed for.
    """

    dt_s: float
    com_height_m: float
    gravity_m_s2: float
    preview_s: float
    q_zmp: float
    r_jerk: float
    integral: float
    state: FloatArray
    preview: FloatArray
    a: FloatArray
    b: FloatArray
    c: FloatArray

    @property
    def n_preview(self) -> int:
        """N, the number of previewed samples p_ref(k+1) … p_ref(k+N)."""
        return int(self.preview.shape[0])


def preview_samples(dt_s: float, preview_s: float) -> int:
    """N = round(preview_s / dt_s), the number of previewed samples (at least 1)."""
    n = round(check_positive(preview_s, "preview_s") / check_positive(dt_s, "dt_s"))
    if n < 1:
        raise ValueError(f"preview_s must cover at least one dt_s, got {preview_s!r}")
    return n


def augmented_system(
    a: FloatArray, b: FloatArray, c: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ã = [[1, CA], [0, A]], B̃ = [CB; B] (4, 1) and Ĩ = [1, 0, 0, 0]ᵀ (4, 1)."""
    a_aug = np.zeros((AUGMENTED_DIM, AUGMENTED_DIM))
    a_aug[0, 0] = 1.0
    a_aug[0, 1:] = c @ a
    a_aug[1:, 1:] = a
    b_aug = np.zeros((AUGMENTED_DIM, 1))
    b_aug[0, 0] = c @ b
    b_aug[1:, 0] = b
    i_aug = np.zeros((AUGMENTED_DIM, 1))
    i_aug[0, 0] = 1.0
    return a_aug, b_aug, i_aug


def preview_gains(
    dt_s: float = DEFAULT_DT_S,
    com_height_m: float = DEFAULT_COM_HEIGHT_M,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
    preview_s: float = DEFAULT_PREVIEW_S,
    q_zmp: float = DEFAULT_Q_ZMP,
    r_jerk: float = DEFAULT_R_JERK,
) -> PreviewGains:
    """Kajita's preview gains Gi, Gx, Gd (see the module docstring for the equations).

    The DARE of (Ã, B̃, Q Ĩ Ĩᵀ, R) is solved with :func:`control.dare`; then
    K = (R + B̃ᵀPB̃)⁻¹ B̃ᵀPÃ = [Gi, Gx] and Gd(1) = −Gi, X₁ = −Ãcᵀ P Ĩ,
    Gd(j) = (R + B̃ᵀPB̃)⁻¹ B̃ᵀ X_{j−1}, X_j = Ãcᵀ X_{j−1}, Ãc = Ã − B̃K.
    ``com_height_m`` should come from the robot model (≈ 0.81 m for HRP-2).
    """
    # python-control (which loads scipy.signal and matplotlib) costs about 1.6 s to import;
    # imported here, a robot site that walks by another generator, or stands, never pays it.
    import control

    q = check_positive(q_zmp, "q_zmp")
    r = check_positive(r_jerk, "r_jerk")
    n = preview_samples(dt_s, preview_s)
    a, b, c = cart_table(dt_s, com_height_m, gravity_m_s2)
    a_aug, b_aug, i_aug = augmented_system(a, b, c)
    q_aug = q * (i_aug @ i_aug.T)
    p_mat, _, _ = control.dare(a_aug, b_aug, q_aug, np.array([[r]]))
    p_mat = np.asarray(p_mat, dtype=np.float64)
    s = r + float((b_aug.T @ p_mat @ b_aug)[0, 0])
    k = (b_aug.T @ p_mat @ a_aug)[0] / s
    gain_i = float(k[0])
    a_closed = a_aug - b_aug @ k[np.newaxis, :]
    gd = np.empty(n)
    gd[0] = -gain_i
    x_j = -a_closed.T @ p_mat @ i_aug
    for j in range(1, n):
        gd[j] = float((b_aug.T @ x_j)[0, 0]) / s
        x_j = a_closed.T @ x_j
    return PreviewGains(
        dt_s=float(dt_s),
        com_height_m=float(com_height_m),
        gravity_m_s2=float(gravity_m_s2),
        preview_s=float(preview_s),
        q_zmp=q,
        r_jerk=r,
        integral=gain_i,
        state=_frozen(k[1:]),
        preview=_frozen(gd),
        a=_frozen(a),
        b=_frozen(b),
        c=_frozen(c),
    )


class PreviewController:
    """Kajita's ZMP preview controller on the x and y cart-tables (one call per period).

    State: x (3, 2), columns the x and y axes, rows (c, ċ, c̈), and the ZMP error sum
    Σe (2,) [m]. :meth:`step` applies

        e(k) = C x(k) − p_ref(k),   Σe ← Σe + e(k),
        u(k) = −Gi Σe − Gx x(k) − Σ_{j=1}^{N} Gd(j) p_ref(k + j),
        x(k+1) = A x(k) + B u(k).
    """

    def __init__(self, gains: PreviewGains, com_xy_m: ArrayLike = (0.0, 0.0)) -> None:
        """Controller with ``gains``, at rest with its CoM at ``com_xy_m`` (see :meth:`reset`)."""
        self._gains = gains
        self._state = np.zeros((STATE_DIM, XY_DIM))
        self._error_sum_m = np.zeros(XY_DIM)
        # Σ_j Gd(j) + Gx[0]: the truncation residual (module docstring, "Starting at rest").
        self._rest_residual = float(gains.state[POS] + np.sum(gains.preview))
        self.reset(com_xy_m)

    @property
    def gains(self) -> PreviewGains:
        """The gains in use."""
        return self._gains

    @property
    def reference_length(self) -> int:
        """N + 1, the rows that :meth:`step` wants: p_ref(k) … p_ref(k+N)."""
        return self._gains.n_preview + 1

    @property
    def state(self) -> FloatArray:
        """A copy of x (3, 2): rows c [m], ċ [m/s], c̈ [m/s²]; columns x, y."""
        return self._state.copy()

    @property
    def zmp_error_sum_m(self) -> FloatArray:
        """A copy of Σe (2,) [m], the integral state."""
        return self._error_sum_m.copy()

    @property
    def zmp_m(self) -> FloatArray:
        """The cart-table ZMP C x (2,) [m] of the current state."""
        return self._gains.c @ self._state

    def reset(self, com_xy_m: ArrayLike) -> None:
        """At rest at ``com_xy_m`` (2,) [m], with Σe chosen so that u = 0 there.

        Σe = −(Gx[0] + Σ_j Gd(j)) c / Gi: the jerk is zero when p_ref = c everywhere.
        """
        com = _finite_array(com_xy_m, (XY_DIM,), "com_xy_m")
        self._state = np.zeros((STATE_DIM, XY_DIM))
        self._state[POS] = com
        self._error_sum_m = -self._rest_residual * com / self._gains.integral

    def set_state(
        self,
        com_xy_m: ArrayLike,
        com_vel_xy_m_s: ArrayLike,
        com_acc_xy_m_s2: ArrayLike | None = None,
    ) -> None:
        """Replace the model's CoM position and velocity with measured ones (2,) each.

        For the stabilizer / second stage. The acceleration is kept unless
        ``com_acc_xy_m_s2`` is given; the error sum Σe is kept.
        """
        com = _finite_array(com_xy_m, (XY_DIM,), "com_xy_m")
        vel = _finite_array(com_vel_xy_m_s, (XY_DIM,), "com_vel_xy_m_s")
        if com_acc_xy_m_s2 is not None:
            self._state[ACC] = _finite_array(com_acc_xy_m_s2, (XY_DIM,), "com_acc_xy_m_s2")
        self._state[POS] = com
        self._state[VEL] = vel

    def step(
        self, zmp_ref_future: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Advance one period.

        ``zmp_ref_future`` (N+1, 2) [m]: row 0 is p_ref(k), row j is p_ref(k+j).
        Returns (c, ċ, c̈, p) of x(k+1), each (2,): CoM [m], CoM velocity [m/s],
        CoM acceleration [m/s²] and the cart-table ZMP C x(k+1) [m].
        """
        ref = _finite_array(zmp_ref_future, (self.reference_length, XY_DIM), "zmp_ref_future")
        g = self._gains
        self._error_sum_m = self._error_sum_m + (g.c @ self._state - ref[0])
        jerk = -g.integral * self._error_sum_m - g.state @ self._state - g.preview @ ref[1:]
        self._state = g.a @ self._state + np.outer(g.b, jerk)
        return (
            self._state[POS].copy(),
            self._state[VEL].copy(),
            self._state[ACC].copy(),
            g.c @ self._state,
        )


class SupportPoint(NamedTuple):
    """A support point: from ``time_s`` on, the ZMP reference is at (``x_m``, ``y_m``)."""

    time_s: float
    x_m: float
    y_m: float


def _support_rows(footprints: Sequence[SupportPoint] | ArrayLike) -> FloatArray:
    """``footprints`` as validated rows (time_s, x_m, y_m), times strictly increasing."""
    prints = np.asarray(footprints, dtype=np.float64)
    if prints.ndim != 2 or prints.shape[1] != FOOTPRINT_FIELDS or prints.shape[0] < 1:
        raise ValueError(f"footprints must be rows (time_s, x_m, y_m), got shape {prints.shape}")
    if not np.isfinite(prints).all():
        raise ValueError("footprints must be finite")
    if np.any(np.diff(prints[:, 0]) <= 0.0):
        raise ValueError(f"footprints times must increase strictly, got {prints[:, 0]}")
    return prints


def _check_ratio(double_support_ratio: float) -> float:
    """d = ``double_support_ratio`` as a float in [0, 1], or ValueError."""
    ratio = float(double_support_ratio)
    if not (np.isfinite(ratio) and 0.0 <= ratio <= 1.0):
        raise ValueError(f"double_support_ratio must be in [0, 1], got {double_support_ratio!r}")
    return ratio


def _check_samples(n_samples: int) -> int:
    """``n_samples`` as an int ≥ 1, or ValueError."""
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    return int(n_samples)


def _reference_at(prints: FloatArray, t: NDArray[np.floating], ratio: float) -> FloatArray:
    """p_ref (len(t), 2) at the times ``t`` (:func:`zmp_reference`'s formula), for validated
    support rows ``prints``. Every sample is computed on its own (elementwise operations
    only), so a sample's bits do not depend on which other times are in ``t``."""
    times = prints[:, 0]
    points = prints[:, 1:]
    current = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
    ref = points[current].copy()
    nxt = current + 1
    has_next = (nxt < len(times)) & (t >= times[0])
    if ratio > 0.0 and np.any(has_next):
        idx = np.flatnonzero(has_next)
        i, j = current[idx], nxt[idx]
        duration = ratio * (times[j] - times[i])
        start = times[j] - duration
        share = np.clip((t[idx] - start) / duration, 0.0, 1.0)
        ref[idx] = points[i] + (points[j] - points[i]) * share[:, np.newaxis]
    return ref


def zmp_reference_at(
    footprints: Sequence[SupportPoint] | ArrayLike,
    times_s: ArrayLike,
    *,
    double_support_ratio: float = DEFAULT_DOUBLE_SUPPORT_RATIO,
) -> FloatArray:
    """ZMP reference (len(times_s), 2) [m] at the given times: :func:`zmp_reference`'s
    formula at arbitrary (finite) sample times instead of t_s + i dt_s."""
    prints = _support_rows(footprints)
    t = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if not np.isfinite(t).all():
        raise ValueError("times_s must be finite")
    return _reference_at(prints, t, _check_ratio(double_support_ratio))


def zmp_reference(
    footprints: Sequence[SupportPoint] | ArrayLike,
    t_s: float,
    *,
    dt_s: float,
    n_samples: int,
    double_support_ratio: float = DEFAULT_DOUBLE_SUPPORT_RATIO,
) -> FloatArray:
    """ZMP reference (n_samples, 2) [m] at the times t_s + i dt_s, i = 0 … n_samples − 1.

    ``footprints`` are (time_s, x_m, y_m) with strictly increasing times: footprint i becomes
    the support at t_i. Between footprints the reference sits on the current support, except
    during the last share d = ``double_support_ratio`` of each step period (double support),
    when it moves linearly from footprint i to i+1:

        p_ref(t) = p_i + (p_{i+1} − p_i) · (t − (t_{i+1} − d (t_{i+1} − t_i))) / (d (t_{i+1} − t_i))

    for t_{i+1} − d (t_{i+1} − t_i) < t < t_{i+1}. Before t_0 it is p_0, after the last time
    the last footprint. For the controller, ``n_samples`` is N + 1.

    Start the controller at least ``preview_s`` before the reference first moves: a motion
    already inside the horizon at the start cannot be prepared for, and the cart-table ZMP
    then jumps (by ~0.13 m for a 0.095 m lateral shift seen 0.8 s ahead).
    """
    prints = _support_rows(footprints)
    if not np.isfinite(t_s):
        raise ValueError(f"t_s must be finite, got {t_s!r}")
    dt = check_positive(dt_s, "dt_s")
    n = _check_samples(n_samples)
    ratio = _check_ratio(double_support_ratio)
    return _reference_at(prints, t_s + dt * np.arange(n), ratio)


class ZmpReferenceWindow:
    """The preview's ZMP reference on integer time, kept from one period to the next.

    At period k the window holds p_ref(t_i) at t_i = (k + i) dt, i = 0 … n − 1
    (:func:`zmp_reference`'s formula). The time of a sample is the product of its integer
    index and dt, never a running sum, so sample i + 1 of period k is, to the last bit,
    sample i of period k + 1: while the support points do not change, :meth:`at` moves the
    window by one sample (n − 1 rows shifted, one new row computed at t = (k + n) dt)
    instead of computing all n. Any other change (other support points, another k than the
    next) recomputes the window. The result equals the recomputed window bit for bit: each
    sample is the same elementwise arithmetic on the same floats (tested).
    """

    def __init__(self, dt_s: float, n_samples: int, double_support_ratio: float) -> None:
        """A window of ``n_samples`` samples ``dt_s`` apart, with double-support share d =
        ``double_support_ratio`` of each step."""
        self.dt_s = check_positive(dt_s, "dt_s")
        self.n_samples = _check_samples(n_samples)
        self.ratio = _check_ratio(double_support_ratio)
        self._ref = np.empty((self.n_samples, XY_DIM))
        self._first: int | None = None  # k of the window held
        self._supports: tuple[SupportPoint, ...] = ()
        self._prints = np.empty((0, FOOTPRINT_FIELDS))

    def at(self, footprints: Sequence[SupportPoint], first_sample: int) -> FloatArray:
        """p_ref (n, 2) [m] at t_i = (``first_sample`` + i) dt. The array is the window's
        own, overwritten by the next call: copy what must outlive it."""
        supports = tuple(footprints)
        if supports == self._supports and first_sample == self._first:
            return self._ref
        if (
            supports == self._supports
            and self._first is not None
            and first_sample == self._first + 1
        ):
            ref = self._ref
            ref[:-1] = ref[1:]
            ref[-1] = self._sample((first_sample + self.n_samples - 1) * self.dt_s)
        else:
            self._prints = _support_rows(supports)
            self._supports = supports
            times = self.dt_s * np.arange(first_sample, first_sample + self.n_samples)
            self._ref[:] = _reference_at(self._prints, times, self.ratio)
        self._first = first_sample
        return self._ref

    def _sample(self, t_s: float) -> tuple[float, float]:
        """p_ref(t) of one sample on Python floats: :func:`_reference_at`'s operations in
        its order (searchsorted(side="right") is bisect_right; clip is min(max(·)))."""
        supports = self._supports
        last = len(supports) - 1
        current = min(max(bisect.bisect_right(supports, t_s, key=_time) - 1, 0), last)
        _, x, y = supports[current]
        if self.ratio > 0.0 and current < last and t_s >= supports[0].time_s:
            t_i = supports[current].time_s
            t_j, x_j, y_j = supports[current + 1]
            duration = self.ratio * (t_j - t_i)
            start = t_j - duration
            share = min(max((t_s - start) / duration, 0.0), 1.0)
            return x + (x_j - x) * share, y + (y_j - y) * share
        return x, y


def _time(point: SupportPoint) -> float:
    """A support point's time, s (the key of the window's search)."""
    return point.time_s
