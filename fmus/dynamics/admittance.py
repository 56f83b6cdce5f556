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
  Its step uses the same Taylor/scaling-and-squaring, but on the φ-functions of a 6×6
  symmetric matrix instead of the 18×18 augmented exponential (:func:`slave_admittance_step`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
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
#: Name of the φ-functions of the slave step as a function of their own (tests only).
PHI_FUNCTIONS_NAME = "tw_phi_functions"


def _paterson_stockmeyer(
    w: ca.SX, coefficients: list[float], mul: Callable[[ca.SX, ca.SX], ca.SX] = ca.mtimes
) -> ca.SX:
    """``Σ_k c_k W^k`` (``coefficients[k] = c_k``), with about ``2√m`` matrix products.

    ``mul`` multiplies two polynomials in ``W`` (``ca.mtimes``, or
    :func:`symmetric_product` when ``W`` is symmetric).

    The polynomial is cut into chunks of ``p = ⌈√m⌉`` terms in ``I, W, …, W^{p−1}``,
    which are combined by Horner's rule in ``W^p`` (Paterson & Stockmeyer, 1973).
    """
    degree = len(coefficients) - 1
    block = math.isqrt(degree - 1) + 1 if degree > 1 else 1
    powers = [ca.SX.eye(w.size1()), w]
    for _ in range(2, block + 1):
        powers.append(mul(powers[-1], w))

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
        acc = mul(acc, powers[block]) + chunk(i * block)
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


def symmetric_product(a: ca.SX, b: ca.SX) -> ca.SX:
    """``A B`` of two commuting symmetric matrices (so ``A B`` is symmetric), upper half only.

    ``(A B)ᵀ = Bᵀ Aᵀ = B A = A B``: only the ``n (n + 1) / 2`` entries ``i ≤ j`` are computed
    and mirrored (126 instead of 216 multiply–adds for ``n = 6``). Used on polynomials in
    one symmetric matrix, which commute; the result is exactly symmetric.
    """
    n = a.size1()
    out = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            out[i, j] = out[j, i] = ca.mtimes(a[i, :], b[:, j])
    return out


def cholesky_sx(m: ca.SX) -> ca.SX:
    """The lower Cholesky factor ``L`` of a symmetric positive-definite ``M = L Lᵀ``.

    Written out in SX, no pivoting (positive definiteness is checked by the caller). A
    singular ``M`` gives a zero pivot, hence divisions by zero: inf/NaN, never an error.
    """
    n = m.size1()
    low = ca.SX(n, n)
    for j in range(n):
        pivot = ca.sqrt(m[j, j] - sum((low[j, k] ** 2 for k in range(j)), start=ca.SX(0)))
        low[j, j] = pivot
        for i in range(j + 1, n):
            dot = sum((low[i, k] * low[j, k] for k in range(j)), start=ca.SX(0))
            low[i, j] = (m[i, j] - dot) / pivot
    return low


def forward_substitution(low: ca.SX, rhs: ca.SX) -> ca.SX:
    """``L⁻¹ R`` for lower-triangular ``L`` (column by column of ``R``)."""
    n = low.size1()
    out = ca.SX(n, rhs.size2())
    for i in range(n):
        out[i, :] = (rhs[i, :] - ca.mtimes(low[i, :i], out[:i, :])) / low[i, i]
    return out


def backward_substitution_transposed(low: ca.SX, rhs: ca.SX) -> ca.SX:
    """``L⁻ᵀ R`` for lower-triangular ``L``."""
    n = low.size1()
    out = ca.SX(n, rhs.size2())
    for i in range(n - 1, -1, -1):
        out[i, :] = (rhs[i, :] - ca.mtimes(low[i + 1 :, i].T, out[i + 1 :, :])) / low[i, i]
    return out


def phi_taylor(y: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Taylor parts of ``(e^Y − I, φ₁(Y), φ₂(Y))`` for a small symmetric ``Y``.

    With ``m = TAYLOR_DEGREE`` (the blocks of ``T_m`` of the augmented matrix, see
    :func:`phi_sx`):

        t₂ = Σ_{k=2}^{m} Y^{k−2} / k!   (Paterson–Stockmeyer, degree m − 2),
        t₁ = I + Y t₂ = Σ_{k=1}^{m} Y^{k−1} / k!,
        E₀ = Y t₁ = Σ_{k=1}^{m} Y^k / k!  (= T_m(Y) − I).

    All are polynomials in ``Y``: every product is of commuting symmetric matrices.
    """
    eye = ca.SX.eye(y.size1())
    coefficients = [1.0 / math.factorial(k + 2) for k in range(TAYLOR_DEGREE - 1)]
    t2 = _paterson_stockmeyer(y, coefficients, symmetric_product)
    t1 = eye + symmetric_product(y, t2)
    return symmetric_product(y, t1), t1, t2


def phi_doubling(e: ca.SX, p1: ca.SX, p2: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(e^{2Y} − I, φ₁(2Y), φ₂(2Y))`` from ``(E, P₁, P₂) = (e^Y − I, φ₁(Y), φ₂(Y))``.

    The doubling relations (scalar identities of power series in one matrix ``Y``, so
    they hold for matrices; with ``e^Y = I + E``):

        e^{2Y} − I = (I + E)² − I = 2E + E²,
        φ₁(2Y) = (e^{2Y} − I) / (2Y) = φ₁(Y) (e^Y + I) / 2 = P₁ + ½ P₁ E,
        φ₂(2Y) = (e^{2Y} − I − 2Y) / (4Y²) = [(e^Y − I)² + 2 (e^Y − I − Y)] / (4Y²)
               = ½ P₂ + ¼ P₁²,

    using ``(e^Y − I)² = Y² φ₁(Y)²``. Three products of commuting symmetric matrices.
    """
    return (
        2 * e + symmetric_product(e, e),
        p1 + 0.5 * symmetric_product(p1, e),
        0.5 * p2 + 0.25 * symmetric_product(p1, p1),
    )


def phi_sx(y: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(e^Y − I, φ₁(Y), φ₂(Y))`` of a symmetric SX matrix ``Y`` by scaling and doubling.

    ``φ₁(Y) = Y⁻¹ (e^Y − I) = Σ_k Y^k / (k + 1)!`` and ``φ₂(Y) = Y⁻² (e^Y − I − Y) =
    Σ_k Y^k / (k + 2)!`` (entire: no inverse is formed), by :func:`phi_taylor` at
    ``Y / 2^s`` (``s = N_SQUARINGS``), then :func:`phi_doubling` ``s`` times.

    Why this is the computation of :func:`expm1_sx`, with its error bound: the ``18 × 18``
    matrix ``Z(Y) = [[0, I, 0], [0, Y, I], [0, 0, 0]]`` (6×6 blocks) has the powers
    ``Z^k = [[0, Y^{k−1}, Y^{k−2}], [0, Y^k, Y^{k−1}], [0, 0, 0]]`` (k ≥ 2), so

        exp Z(Y) = [[I, φ₁(Y), φ₂(Y)], [0, e^Y, φ₁(Y)], [0, 0, I]]

    and ``T_m(Z(Y)) − I`` has the blocks ``E₀, t₁, t₂`` of :func:`phi_taylor`. With
    ``D = diag(I, 2I, 4I)``, ``2 Z(Y) = D⁻¹ Z(2Y) D`` (exact powers-of-two scalings), so
    squaring ``[[I, P₁, P₂], [0, I + E, P₁], [0, 0, I]]`` and undoing ``D`` is exactly
    :func:`phi_doubling`, and ``Z(Y) / 2^s`` is ``Z(Y / 2^s)`` scaled the same way. In
    exact arithmetic the result is therefore ``T_m(Z / 2^s)^{2^s}``, the scaling and
    squaring of :func:`expm1_sx` (``m = 16``, ``s = 7``) applied to ``Z`` with only its
    three distinct blocks stored, and the bound of :func:`expm1_sx` carries over: a
    relative backward error of at most ``u = 2⁻⁵³`` in the blocks ``Â = [[0, I], [0, Y]]``
    and ``[0; I]`` of ``Z`` whenever ``‖Â‖ ≤ 2^s θ_m = MAX_NORM_AH`` (≈ 99.9), plus a few
    ``u`` of rounding per doubling. For symmetric ``Y`` with eigenvalues ≤ 0 (the slave)
    every ``e^{Y / 2^j}`` is normal and non-expanding, so the doublings do not amplify
    rounding errors. Cost: 8 + 3 s = 29 symmetric 6×6 products (126 multiply–adds each).
    """
    e, p1, p2 = phi_taylor(y * 2.0**-N_SQUARINGS)
    for _ in range(N_SQUARINGS):
        e, p1, p2 = phi_doubling(e, p1, p2)
    return e, p1, p2


@cache
def phi_functions() -> ca.Function:
    """``tw_phi_functions(y[6×6]) -> (e, phi1, phi2)``: :func:`phi_sx` of the symmetric ``Y``.

    Only the upper triangle of ``y`` is read.
    """
    y_sym = ca.SX.sym("y", N_AXES, N_AXES)
    y = ca.triu(y_sym) + ca.triu(y_sym, False).T
    return ca.Function(
        PHI_FUNCTIONS_NAME,
        [y_sym],
        [ca.densify(v) for v in phi_sx(y)],
        ["y"],
        ["e", "phi1", "phi2"],
    )


@cache
def slave_admittance_step() -> ca.Function:
    """``tw_slave_admittance_step(x[12], f[6], m_upper[21], b[6], h[1]) -> (x_next[12])``.

    One exact zero-order-hold step of eq. (4), ``M r̈ + B ṙ = f`` with ``f`` held over
    the step, ``x = (r, ṙ)``, ``m_upper`` the upper triangle of ``M = Λ`` (eq. (7)) row by
    row, ``b`` the diagonal of ``B``, ``h`` the step [s].

    With ``G = M⁻¹ B`` and ``X = −G h``, the exact solution of ``r̈ = −G ṙ + M⁻¹ f``
    (Duhamel, ``∫₀ʰ e^{−G s} ds = h φ₁(X)``, ``∫₀ʰ ∫₀^σ e^{−G s} ds dσ = h² φ₂(X)``) is

        ṙ⁺ = e^X ṙ + h φ₁(X) M⁻¹ f,
        r⁺ = r + h φ₁(X) ṙ + h² φ₂(X) M⁻¹ f.

    Structure exploited: with the Cholesky factor ``M = L Lᵀ`` (:func:`cholesky_sx`),
    ``G = L⁻ᵀ C Lᵀ`` where ``C = L⁻¹ B L⁻ᵀ`` is symmetric positive definite, so every
    function of ``X`` is ``F(X) = L⁻ᵀ F(Y) Lᵀ`` with the symmetric ``Y = −h C``:

        ṙ⁺ = L⁻ᵀ [(I + E) ṽ + h P₁ g],    r⁺ = r + L⁻ᵀ [h P₁ ṽ + h² P₂ g],
        ṽ = Lᵀ ṙ,   g = L⁻¹ f,   (E, P₁, P₂) = (e^Y − I, φ₁(Y), φ₂(Y)),

    (since ``M⁻¹ f = L⁻ᵀ L⁻¹ f``) with ``E, P₁, P₂`` from :func:`phi_sx`: 6×6
    symmetric products instead of the 18×18 augmented exponential of :func:`zoh_step`.
    The bound of :func:`phi_sx` holds in any diagonally rescaled coordinates (polynomial
    evaluation commutes with a similarity); in those where ``Z``'s identity blocks become
    ``h I`` its condition reads ``‖[[0, hI], [0, Y]]‖₂ ≤ h + ρ(h G) ≤
    ‖A h‖₁ ≤ MAX_NORM_AH``, ``A = [[0, I], [0, −G]]``. Nothing is cached: ``M`` may change
    every step (the Stack of Tasks feeds it). Positive definiteness is checked by the
    caller; a singular ``M`` is not detected: its zero pivot divides by zero and the whole
    next state becomes NaN/inf (no error is raised, in Python or in C).
    """
    x = ca.SX.sym("x", N_STATE)
    f = ca.SX.sym("f", N_AXES)
    m_upper = ca.SX.sym("m_upper", N_UPPER)
    b = ca.SX.sym("b", N_AXES)
    h = ca.SX.sym("h")
    low = cholesky_sx(symmetric_from_upper(m_upper))
    l_inv_b = forward_substitution(low, ca.diag(b))  # L⁻¹ B
    c = forward_substitution(low, l_inv_b.T)  # L⁻¹ (L⁻¹ B)ᵀ = L⁻¹ B L⁻ᵀ
    c = ca.triu(c) + ca.triu(c, False).T  # symmetric by construction: mirror the upper half
    r, v = x[:N_AXES], x[N_AXES:]
    v_tilde = ca.mtimes(low.T, v)
    g = forward_substitution(low, f)
    e, p1, p2 = phi_sx(-h * c)
    v_next = v + backward_substitution_transposed(low, ca.mtimes(e, v_tilde) + h * ca.mtimes(p1, g))
    r_next = r + backward_substitution_transposed(
        low, h * ca.mtimes(p1, v_tilde) + h * h * ca.mtimes(p2, g)
    )
    return ca.Function(
        SLAVE_STEP_NAME,
        [x, f, m_upper, b, h],
        [ca.densify(ca.vertcat(r_next, v_next))],
        ["x", "f", "m_upper", "b", "h"],
        ["x_next"],
    )
