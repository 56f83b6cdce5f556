"""The rank-thresholded (weighted) pseudo-inverse of the Stack of Tasks (eq. (3), (5)).

Weighted pseudo-inverse (eq. (5)): for J full row rank, J^#_W = W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹, the q̇ of least
W-norm (q̇ᵀWq̇) with J q̇ = ė*. With W = A, the joint-space inertia, this is the choice of
Sec. III-B that makes the admittance of eq. (4) act on the robot as eq. (7).

Rank threshold. A Jacobian that loses rank needs a regularized inverse; this one changes
nothing on the well-conditioned part. In terms of the singular values σ of J (W-weighted: of
J W^{-1/2}), the pseudo-inverse is V diag(φ(σ)) Uᵀ with φ(σ) = σ f(σ²), f a function of the
Gram matrix G = J W⁻¹ Jᵀ built from the filter g of *iterated Tikhonov* regularization of
order k::

    g(s) = Σ_{j=1..k} μ^{2(j−1)} (s + μ²)^{−j} = (1 − x^k) / s,   x = μ² / (s + μ²),
    f(s) = s g(s)²,   φ(σ) = (1 − x^k)² / σ = σ / (σ² + λ²(σ)),  λ²(σ) = σ² (1/(1 − x^k)² − 1).

The relative distance of φ to the exact inverse 1/σ is 1 − (1 − x^k)² ≤ 2 (μ/σ)^{2k}: with
μ = σ_min (τ/2)^{1/(2k)} every singular value σ ≥ σ_min (``rank_threshold``) is inverted to
the relative accuracy τ (``EXACTNESS_TOLERANCE`` = 1e-12: exact in double precision), and
below the threshold the damping takes over: φ(σ) ≈ k²σ³/μ⁴ → 0 as σ → 0 and φ ≤ 1.19/μ (k = 6).
Squaring g makes φ vanish like σ³, not σ: the round-off singular values (σ ≈ 1e-15) that a
lower task's limited Jacobian J P keeps where the higher tasks took every direction are then
multiplied by ≈ 0, not by k/μ² ≈ 10⁷, and cannot leak into the higher tasks (with g alone
the top task of a 63-row stack drifted by 2e-7). φ is smooth in σ, so q̇ is smooth in the
Jacobians (no jump when a singular value crosses the threshold, unlike a hard cut).

Why this and not an SVD or a Jacobi eigendecomposition: CasADi's SX has no SVD, and a Jacobi
eigendecomposition of the m×m Gram matrix costs about six sweeps of m²/2 rotations of O(m)
each, 10⁶ operations for the 30-row posture task; f(G) needs only one Cholesky factorization
of G + μ²I (m³/6, no pivoting: G + μ²I is positive definite for every J) and a few products
(Horner: g = R(I + μ²R(I + μ²R(…))), R = (G + μ²I)⁻¹, then f = g G g), all branch-free and
code-generable.
The numpy reference (:mod:`.reference`) evaluates the same f spectrally (``eigh``), so the
two implementations check each other.

Damped least squares (``dls_damping`` = λ > 0). The filter above is exact down to about 2μ
(μ ≈ σ_min / 10.6 for k = 6), so its largest gain is about 1/μ ≈ 10/σ_min: right for the feet
and the CoM, which must be met exactly and are never driven out of reach, wrong for a task a
person can pull out of the workspace, or one the higher tasks leave nearly no room (the head
with its pitch joint at a limit): there the limited Jacobian's small singular values are
inverted at high gain, times W^{-1/2} (large for the light wrist and gripper joints), and the
residual the higher tasks leave becomes tens of rad/s. Such a task takes the classic damped
inverse instead (Nakamura and Hanafusa 1986; Wampler 1986)::

    f(s) = 1 / (s + λ²),   φ(σ) = σ / (σ² + λ²) ≤ 1 / (2λ),

bounded, smooth, and within λ²/σ² of the exact inverse where σ ≫ λ (λ = 0.02 costs 0.7 % at
σ = 0.24, the hands' smallest singular value in half-sitting). f(0) = 1/λ² lets round-off
directions of the limited Jacobian (σ ≈ 1e-15) through at a gain of 1e-15/λ², harmless for
λ ≥ 1e-3. The damped inverse gives the level's velocity only: its null-space projector
(:mod:`.stack`) is still built with the exact filter, because I − J^#_λ J keeps the fraction
λ²/(σ² + λ²) of each of the task's directions, which the lower tasks would then try to
finish (measured: the posture under damped hands asked 100 rad/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.sot.feature import FloatArray

DEFAULT_RANK_THRESHOLD: float = 1e-2
"""σ_min: singular values at or above it are inverted exactly (units of the task per rad)."""

DEFAULT_FILTER_ORDER: int = 6
"""k, the number of iterated-Tikhonov steps of the filter."""

EXACTNESS_TOLERANCE: float = 1e-12
"""τ: the largest relative deviation from 1/σ allowed for σ ≥ σ_min."""


@dataclass(frozen=True)
class PinvOptions:
    """The pseudo-inverse's parameters: σ_min and the filter order k, or the damped least
    squares' λ = ``dls_damping`` if > 0 (see the module)."""

    rank_threshold: float = DEFAULT_RANK_THRESHOLD
    order: int = DEFAULT_FILTER_ORDER
    dls_damping: float = 0.0

    def __post_init__(self) -> None:
        """ValueError for σ_min ≤ 0, k < 1 or λ < 0."""
        if not (self.rank_threshold > 0.0 and np.isfinite(self.rank_threshold)):
            raise ValueError(f"rank_threshold must be > 0, got {self.rank_threshold}")
        if self.order < 1:
            raise ValueError(f"the filter order must be ≥ 1, got {self.order}")
        if not (self.dls_damping >= 0.0 and np.isfinite(self.dls_damping)):
            raise ValueError(f"dls_damping must be ≥ 0, got {self.dls_damping}")

    @property
    def damping(self) -> float:
        """μ = σ_min τ^{1/(2k)}."""
        return self.rank_threshold * (EXACTNESS_TOLERANCE / 2.0) ** (1.0 / (2 * self.order))


def gram_filter(eigenvalues: ArrayLike, options: PinvOptions) -> FloatArray:
    """f(s) = s g(s)², g(s) = Σ_{j=1..k} μ^{2(j−1)} (s + μ²)^{−j} (or 1/(s + λ²) with
    ``dls_damping``), of eigenvalues s ≥ 0 of J W⁻¹ Jᵀ (negative round-off clipped to 0)."""
    s = np.maximum(np.asarray(eigenvalues, dtype=np.float64), 0.0)
    if options.dls_damping > 0.0:
        return 1.0 / (s + options.dls_damping**2)
    mu2 = options.damping**2
    r = 1.0 / (s + mu2)
    tikhonov = r.copy()
    for _ in range(options.order - 1):
        tikhonov = r * (1.0 + mu2 * tikhonov)
    return s * tikhonov * tikhonov


def singular_value_gain(sigma: ArrayLike, options: PinvOptions) -> FloatArray:
    """φ(σ) = σ f(σ²): the factor the pseudo-inverse applies to a singular direction."""
    sig = np.asarray(sigma, dtype=np.float64)
    return sig * gram_filter(sig**2, options)


def pinv(
    jacobian: ArrayLike, options: PinvOptions | None = None, weight: ArrayLike | None = None
) -> FloatArray:
    """J^#_W = W⁻¹ Jᵀ f(J W⁻¹ Jᵀ): eq. (5) for well-conditioned J, damped below σ_min.

    Args:
        jacobian: J (m, n).
        options: σ_min and k (defaults of :class:`PinvOptions`).
        weight: W (n, n), symmetric positive definite, or None for W = I.

    Returns:
        The (n, m) pseudo-inverse.
    """
    opts = options or PinvOptions()
    jac = np.asarray(jacobian, dtype=np.float64)
    w_inv_jt = jac.T if weight is None else np.linalg.solve(np.asarray(weight, float), jac.T)
    lam, vec = np.linalg.eigh(jac @ w_inv_jt)
    return w_inv_jt @ (vec * gram_filter(lam, opts)) @ vec.T
