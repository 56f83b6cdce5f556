"""The master and slave admittances, eq. (8) and eq. (4) of the paper, as exact discrete steps.

Both are linear time-invariant ODEs ``ẋ = A x + B_u u`` with the input ``u`` held
constant over a step of length ``h`` (zero-order hold). Their discrete step is exact:

    x(t + h) = e^{A h} x(t) + (∫₀ʰ e^{A s} ds) B_u u,

read off the augmented matrix exponential (Van Loan)

    exp([[A, B_u], [0, 0]] h) = [[e^{A h}, ∫₀ʰ e^{A s} ds B_u], [0, I]].

Everything is written once in CasADi SX, with ``h`` a runtime input, so the same
expression graph is evaluated in Python (:func:`master_admittance_step`,
:func:`slave_admittance_step`) and generated as C (:mod:`fmus.dynamics.codegen`).
CasADi's own ``expm`` is not code-generatable, so :func:`expm1_sx` writes the matrix
exponential by scaling and squaring of a Taylor polynomial.

Models (six axes: three translations [m], then three rotations [rad]):

- **Master** (haptic interface, eq. (8)): ``ẍΔ = M⁻¹ (f_M − B ẋΔ − K xΔ)`` with diagonal
  ``M, B, K`` (six values each). State ``(xΔ[6], ẋΔ[6])``, input ``f_M[6]``.
- **Slave** (robot contact point, eq. (4)): ``M r̈ + B ṙ = f`` with ``M`` a full symmetric
  positive-definite 6×6 matrix (the apparent inertia ``Λ = (J A⁻¹ Jᵀ)⁻¹`` of eq. (7), fed
  each step by the Stack of Tasks) and ``B`` diagonal. State ``(r[6], ṙ[6])``, input ``f[6]``.
"""

from __future__ import annotations

import math
from functools import cache

import casadi as ca

#: Axes of a handle or hand: three translations, then three rotations.
N_AXES = 6
#: State of either admittance: positions then velocities.
N_STATE = 2 * N_AXES
#: Entries of the upper triangle of a symmetric N_AXES × N_AXES matrix.
N_UPPER = N_AXES * (N_AXES + 1) // 2

#: Degree ``m`` of the Taylor polynomial ``T_m`` of the scaled exponential.
TAYLOR_DEGREE = 16
#: Number ``s`` of squarings: the polynomial is evaluated at ``W / 2^s``.
N_SQUARINGS = 7
#: Largest ``θ`` with relative backward error of ``T_16(X) ≈ exp(X)`` at most the unit
#: roundoff ``u = 2⁻⁵³`` for every ``‖X‖ ≤ θ``: the root of ``Σ_k |c_k| θ^{k−1} = u``, ``c_k``
#: the coefficients of ``log(e^{−x} T_16(x))``, computed from their exact rational values
#: (checked by tests/test_fmu_dynamics.py). The analysis is Al-Mohy & Higham's, SIAM J.
#: Sci. Comput. 33 (2011); their Table 3.1 lists θ₁₅ ≈ 0.64 and θ₂₀ ≈ 1.44.
THETA_TAYLOR = 0.7802874256626574
#: ``‖A h‖`` (any consistent norm, e.g. the 1-norm) up to which the step is accurate to
#: double precision: ``2^s θ_m`` ≈ 99.9.
MAX_NORM_AH = 2.0**N_SQUARINGS * THETA_TAYLOR

#: Names of the generated functions (a contract with the FMI packaging, DESIGN.md §5).
MASTER_STEP_NAME = "tw_master_admittance_step"
SLAVE_STEP_NAME = "tw_slave_admittance_step"


def _paterson_stockmeyer(w: ca.SX, coefficients: list[float]) -> ca.SX:
    """``Σ_k c_k W^k`` (``coefficients[k] = c_k``), with about ``2√m`` matrix products.

    The polynomial is cut into chunks of ``p = ⌈√m⌉`` terms in ``I, W, …, W^{p−1}``,
    which are combined by Horner's rule in ``W^p`` (Paterson & Stockmeyer, 1973).
    """
    degree = len(coefficients) - 1
    block = math.isqrt(degree - 1) + 1 if degree > 1 else 1
    powers = [ca.SX.eye(w.size1()), w]
    for _ in range(2, block + 1):
        powers.append(ca.mtimes(powers[-1], w))

    def chunk(first: int) -> ca.SX:
        last = min(first + block - 1, degree)
        return sum(
            (coefficients[k] * powers[k - first] for k in range(first + 1, last + 1)),
            start=coefficients[first] * powers[0],
        )

    n_chunks = degree // block
    if degree % block == 0:
        # The top chunk is c_m I alone: fold it into the one below without a product.
        acc = chunk((n_chunks - 1) * block) + coefficients[degree] * powers[block]
        start = n_chunks - 2
    else:
        acc = chunk(n_chunks * block)
        start = n_chunks - 1
    for i in range(start, -1, -1):
        acc = ca.mtimes(acc, powers[block]) + chunk(i * block)
    return acc


def expm1_sx(w: ca.SX) -> ca.SX:
    """``exp(W) − I`` of a square SX matrix by scaling and squaring of a Taylor polynomial.

    With ``m = TAYLOR_DEGREE = 16`` and ``s = N_SQUARINGS = 7``:

        E₀ = T_m(W / 2^s) − I = Σ_{k=1}^{m} (W / 2^s)^k / k!,   E_{j+1} = 2 E_j + E_j²,

    so that ``E_s = T_m(W / 2^s)^{2^s} − I``. Carrying ``exp − I`` rather than ``exp``
    through the squarings keeps the small increments of short steps to full relative
    precision (no ``I + tiny`` cancellation); the scaling by ``2^{−s}`` is exact.

    Error bound (the backward-error analysis of Al-Mohy & Higham, SIAM J. Sci. Comput. 33
    (2011), §3): for ``‖X‖ ≤ θ₁₆ = 0.780`` (``THETA_TAYLOR``), ``T_m(X) = exp(X + ΔX)``
    where ``ΔX`` is a power series in ``X`` with ``‖ΔX‖ ≤ u ‖X‖``, ``u = 2⁻⁵³``. With
    ``X = W / 2^s``, and ``ΔX`` commuting with ``X``, ``T_m(X)^{2^s} = exp(W + 2^s ΔX)``
    with ``‖2^s ΔX‖ ≤ u ‖W‖``: the truncation is a relative backward error of at most
    ``u`` for every ``‖W‖ ≤ 2^7 θ₁₆ ≈ 99.9`` (``MAX_NORM_AH``, in any consistent norm),
    the required 50 with a factor-2 margin. For an augmented
    ``W = [[A h, B_u h], [0, 0]]`` the powers are ``[[(A h)^k, (A h)^{k−1} B_u h], [0, 0]]``,
    so ``ΔW`` has blocks ``ΔX(A h)`` and ``Σ c_k (A h)^{k−1} B_u h``, bounded by
    ``u ‖A h‖`` and ``u ‖B_u h‖``: the bound holds for both blocks with ``‖A h‖`` alone,
    whatever the scale of ``B_u``. Rounding adds a few ``u`` per squaring.

    Choice of (m, s): the fixed ``s`` is the smallest with ``2^s θ_m ≥ 50``. Counting
    Paterson–Stockmeyer products plus squarings, no degree does better than 13 matrix
    products (degrees 11 to 25 all tie at 13); of these, (16, 7) = 6 + 7 reaches the widest
    range, ‖A h‖ ≤ 99.9. Beyond ``MAX_NORM_AH`` the result still converges, but the bound no
    longer guarantees double precision.
    """
    scaled = w * (2.0**-N_SQUARINGS)
    coefficients = [0.0] + [1.0 / math.factorial(k) for k in range(1, TAYLOR_DEGREE + 1)]
    e = _paterson_stockmeyer(scaled, coefficients)
    for _ in range(N_SQUARINGS):
        e = 2 * e + ca.mtimes(e, e)
    return e


def zoh_step(a: ca.SX, b_u: ca.SX, x: ca.SX, u: ca.SX, h: ca.SX) -> ca.SX:
    """Exact zero-order-hold step of ``ẋ = A x + B_u u``: ``e^{A h} x + (∫₀ʰ e^{A s} ds) B_u u``.

    Computed as ``x + [E₁₁ E₁₂] (x; u)`` with ``E = exp([[A, B_u], [0, 0]] h) − I`` from
    :func:`expm1_sx`; the structural zeros of ``A`` and ``B_u`` are kept, so a
    block-diagonal system costs only its blocks. ``h = 0`` returns ``x`` exactly.
    """
    n_x, n_u = b_u.size1(), b_u.size2()
    augmented = ca.blockcat([[a, b_u], [ca.SX(n_u, n_x), ca.SX(n_u, n_u)]])
    e = expm1_sx(augmented * h)
    return x + ca.mtimes(e[:n_x, :], ca.vertcat(x, u))


def master_system(m: ca.SX, b: ca.SX, k: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(A, B_u)`` of the master admittance, eq. (8): ``ẍΔ = M⁻¹ (f_M − B ẋΔ − K xΔ)``.

    ``m, b, k`` are the six diagonal entries of ``M, B, K``:
    ``A = [[0, I], [−M⁻¹K, −M⁻¹B]]``, ``B_u = [[0], [M⁻¹]]`` (all blocks diagonal).
    ``m = 0`` on an axis divides by zero: that axis's next state is NaN/inf.
    """
    m_inv = 1 / m
    a = ca.blockcat(
        [
            [ca.SX(N_AXES, N_AXES), ca.SX.eye(N_AXES)],
            [ca.diag(-k * m_inv), ca.diag(-b * m_inv)],
        ]
    )
    b_u = ca.vertcat(ca.SX(N_AXES, N_AXES), ca.diag(m_inv))
    return a, b_u


def symmetric_from_upper(upper: ca.SX, n: int = N_AXES) -> ca.SX:
    """The symmetric ``n × n`` matrix whose upper triangle, row by row, is ``upper``.

    ``upper = (M11, M12, …, M1n, M22, …, Mnn)``; ``M_ji = M_ij``.
    """
    rows = [[ca.SX(0)] * n for _ in range(n)]
    index = 0
    for i in range(n):
        for j in range(i, n):
            rows[i][j] = rows[j][i] = upper[index]
            index += 1
    return ca.blockcat(rows)


def slave_system(m_upper: ca.SX, b: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(A, B_u)`` of the slave admittance, eq. (4): ``M r̈ + B ṙ = f``.

    ``M`` (the apparent inertia ``Λ`` of eq. (7)) is rebuilt from its 21 upper-triangle
    entries; ``b`` holds the diagonal of ``B``. ``A = [[0, I], [0, −M⁻¹B]]``,
    ``B_u = [[0], [M⁻¹]]``, with ``M⁻¹`` from CasADi's symbolic ``solve`` (a QR
    factorisation written out in SX, no pivoting). Positive definiteness is checked by
    the caller. A singular ``M`` is not detected: its zero pivot divides by zero and the
    whole next state becomes NaN (an exactly singular ``M``) or meaningless large numbers
    (a numerically singular one); no error is raised, in Python or in C.
    """
    m_inv = ca.solve(symmetric_from_upper(m_upper), ca.SX.eye(N_AXES))
    a = ca.blockcat(
        [
            [ca.SX(N_AXES, N_AXES), ca.SX.eye(N_AXES)],
            [ca.SX(N_AXES, N_AXES), -ca.mtimes(m_inv, ca.diag(b))],
        ]
    )
    b_u = ca.vertcat(ca.SX(N_AXES, N_AXES), m_inv)
    return a, b_u


@cache
def master_admittance_step() -> ca.Function:
    """``tw_master_admittance_step(x[12], f[6], m[6], b[6], k[6], h[1]) -> (x_next[12])``.

    One exact zero-order-hold step of eq. (8) (:func:`master_system`, :func:`zoh_step`):
    ``x = (xΔ, ẋΔ)``, ``f = f_M`` held over the step, ``h`` the step [s].
    Accurate to double precision for ``‖A h‖ ≤ MAX_NORM_AH`` (see :func:`expm1_sx`).
    """
    x = ca.SX.sym("x", N_STATE)
    f = ca.SX.sym("f", N_AXES)
    m = ca.SX.sym("m", N_AXES)
    b = ca.SX.sym("b", N_AXES)
    k = ca.SX.sym("k", N_AXES)
    h = ca.SX.sym("h")
    a, b_u = master_system(m, b, k)
    x_next = zoh_step(a, b_u, x, f, h)
    return ca.Function(
        MASTER_STEP_NAME,
        [x, f, m, b, k, h],
        [ca.densify(x_next)],
        ["x", "f", "m", "b", "k", "h"],
        ["x_next"],
    )


@cache
def slave_admittance_step() -> ca.Function:
    """``tw_slave_admittance_step(x[12], f[6], m_upper[21], b[6], h[1]) -> (x_next[12])``.

    One exact zero-order-hold step of eq. (4) (:func:`slave_system`, :func:`zoh_step`):
    ``x = (r, ṙ)``, ``f`` held over the step, ``m_upper`` the upper triangle of ``M = Λ``
    (eq. (7)) row by row, ``b`` the diagonal of ``B``, ``h`` the step [s].
    Accurate to double precision for ``‖A h‖ ≤ MAX_NORM_AH`` (see :func:`expm1_sx`).
    """
    x = ca.SX.sym("x", N_STATE)
    f = ca.SX.sym("f", N_AXES)
    m_upper = ca.SX.sym("m_upper", N_UPPER)
    b = ca.SX.sym("b", N_AXES)
    h = ca.SX.sym("h")
    a, b_u = slave_system(m_upper, b)
    x_next = zoh_step(a, b_u, x, f, h)
    return ca.Function(
        SLAVE_STEP_NAME,
        [x, f, m_upper, b, h],
        [ca.densify(x_next)],
        ["x", "f", "m_upper", "b", "h"],
        ["x_next"],
    )
