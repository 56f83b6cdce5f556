"""A simulated person (the operator or the collaborator): a spring–damper toward an intended path.

The person holds a hand (or handle) and pulls it toward where they mean it to be
(DESIGN.md §5), on the three translational axes:

    f = K ∘ (p_ref(t) − p) + D ∘ (ṗ_ref(t) − v),
    p_ref(t) = p₀ + v_path t + a ∘ sin(2π ν t + φ),
    ṗ_ref(t) = v_path + 2π ν a ∘ cos(2π ν t + φ),

(``∘`` is the per-axis product, ``ν = freq_hz``, ``φ = phase_rad``). The force ``f`` is what
the person applies: the ``f_M`` of the master admittance, eq. (8), for the operator, and
the measured part of the ``f`` of the slave admittance, eq. (4), for the collaborator.
The model is algebraic; it is written in CasADi SX and generated as C alongside the
admittances (:mod:`fmus.dynamics.codegen`).
"""

from __future__ import annotations

import math
from functools import cache

import casadi as ca

#: Translational axes the person acts on.
N_TRANSLATIONS = 3
#: Name of the generated function (a contract with the FMI packaging, DESIGN.md §5).
PERSON_FORCE_NAME = "tw_person_force"


def person_reference(
    t: ca.SX, p0: ca.SX, v_path: ca.SX, a: ca.SX, freq_hz: ca.SX, phase_rad: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """The intended path ``p_ref(t) = p₀ + v_path t + a ∘ sin(2π ν t + φ)`` and its derivative.

    ``ṗ_ref(t) = v_path + 2π ν a ∘ cos(2π ν t + φ)`` (written out, not differentiated
    numerically).
    """
    angular = 2 * math.pi * freq_hz
    angle = angular * t + phase_rad
    p_ref = p0 + v_path * t + a * ca.sin(angle)
    v_ref = v_path + angular * a * ca.cos(angle)
    return p_ref, v_ref


@cache
def person_force() -> ca.Function:
    """``tw_person_force(t, p[3], v[3], k[3], d[3], p0[3], v_path[3], a[3], freq_hz, phase_rad)``.

    Output ``f[3]``, the force the person applies,
    ``f = K ∘ (p_ref(t) − p) + D ∘ (ṗ_ref(t) − v)`` with the path of
    :func:`person_reference`; ``p, v`` the hand's position [m] and velocity [m/s],
    ``K`` [N/m] and ``D`` [N s/m] per axis, ``t`` [s].
    """
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", N_TRANSLATIONS)
    v = ca.SX.sym("v", N_TRANSLATIONS)
    k = ca.SX.sym("k", N_TRANSLATIONS)
    d = ca.SX.sym("d", N_TRANSLATIONS)
    p0 = ca.SX.sym("p0", N_TRANSLATIONS)
    v_path = ca.SX.sym("v_path", N_TRANSLATIONS)
    a = ca.SX.sym("a", N_TRANSLATIONS)
    freq_hz = ca.SX.sym("freq_hz")
    phase_rad = ca.SX.sym("phase_rad")
    p_ref, v_ref = person_reference(t, p0, v_path, a, freq_hz, phase_rad)
    f = k * (p_ref - p) + d * (v_ref - v)
    return ca.Function(
        PERSON_FORCE_NAME,
        [t, p, v, k, d, p0, v_path, a, freq_hz, phase_rad],
        [ca.densify(f)],
        ["t", "p", "v", "k", "d", "p0", "v_path", "a", "freq_hz", "phase_rad"],
        ["f"],
    )
