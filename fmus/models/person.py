"""Person: an operator or a collaborator as a spring–damper toward an intended path.

On three translational axes the person's hand pulls toward where the person
wants it to be:

    f = K ∘ (p_ref(t) − p) + D ∘ (ṗ_ref(t) − v),
    p_ref(t) = p0 + v_path t + a ∘ sin(2π f_path t + φ),

with p, v the position and velocity of what the hand holds (a handle, the
carried object). Inputs are held over a step; the output is the force at the
end of the step. Enough to close the bilateral loop of the paper in another
tool (the operator pushes the master, the collaborator holds the object).
"""

from __future__ import annotations

from fmus.description import TIME, ModelSpec, Variable
from fmus.models.axes import TRANSLATIONS, family

DEFAULT_K = 200.0
DEFAULT_D = 20.0
DEFAULT_STEP_S = 0.001

SPEC = ModelSpec(
    identifier="Person",
    description=(
        "A person's hand as a spring-damper toward an intended path: "
        "f = K (p_ref(t) - p) + D (dp_ref(t) - v), p_ref = p0 + v_path t + a sin(2 pi f t + phase)"
    ),
    variables=(
        TIME,
        *family(
            "K",
            causality="parameter",
            variability="tunable",
            units=("N/m", "N/m"),
            what="Grip stiffness, >= 0",
            start=DEFAULT_K,
            axes=TRANSLATIONS,
        ),
        *family(
            "D",
            causality="parameter",
            variability="tunable",
            units=("N.s/m", "N.s/m"),
            what="Grip damping, >= 0",
            start=DEFAULT_D,
            axes=TRANSLATIONS,
        ),
        *family(
            "p0",
            causality="parameter",
            variability="tunable",
            units=("m", "m"),
            what="Intended position at t = 0",
            start=0.0,
            axes=TRANSLATIONS,
        ),
        *family(
            "v_path",
            causality="parameter",
            variability="tunable",
            units=("m/s", "m/s"),
            what="Intended walking velocity",
            start=0.0,
            axes=TRANSLATIONS,
        ),
        *family(
            "a",
            causality="parameter",
            variability="tunable",
            units=("m", "m"),
            what="Amplitude of the intended oscillation",
            start=0.0,
            axes=TRANSLATIONS,
        ),
        Variable(
            name="freq_hz",
            causality="parameter",
            variability="tunable",
            start=0.5,
            unit="Hz",
            description="Frequency of the intended oscillation, >= 0",
        ),
        Variable(
            name="phase_rad",
            causality="parameter",
            variability="tunable",
            start=0.0,
            unit="rad",
            description="Phase of the intended oscillation",
        ),
        *family(
            "p",
            causality="input",
            variability="continuous",
            units=("m", "m"),
            what="Position of what the hand holds",
            start=0.0,
            axes=TRANSLATIONS,
        ),
        *family(
            "v",
            causality="input",
            variability="continuous",
            units=("m/s", "m/s"),
            what="Velocity of what the hand holds",
            start=0.0,
            axes=TRANSLATIONS,
        ),
        *family(
            "f",
            causality="output",
            variability="continuous",
            units=("N", "N"),
            what="Force the person applies",
            axes=TRANSLATIONS,
        ),
    ),
    default_step_s=DEFAULT_STEP_S,
    default_stop_s=10.0,
    sources=("models/person.c",),
    generated=("person_dynamics",),
)
