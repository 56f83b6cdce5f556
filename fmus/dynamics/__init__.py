"""The admittance and person dynamics, written once in CasADi and generated as C (DESIGN.md §5).

- :mod:`~fmus.dynamics.admittance`: the master admittance, eq. (8), and the slave
  admittance, eq. (4) with the apparent inertia of eq. (7), as exact zero-order-hold steps;
- :mod:`~fmus.dynamics.person`: a person as a spring–damper toward an intended path;
- :mod:`~fmus.dynamics.codegen`: ``tw_<model>_dynamics.c``/``.h`` (one pair per model) for the
  FMI packaging.
"""

from fmus.dynamics.admittance import (
    MAX_NORM_AH,
    N_AXES,
    N_STATE,
    N_UPPER,
    master_admittance_step,
    slave_admittance_step,
)
from fmus.dynamics.person import N_TRANSLATIONS, person_force

__all__ = [
    "MAX_NORM_AH",
    "N_AXES",
    "N_STATE",
    "N_TRANSLATIONS",
    "N_UPPER",
    "generate_c",
    "master_admittance_step",
    "person_force",
    "slave_admittance_step",
]


def __getattr__(name: str) -> object:
    """``generate_c``, imported on first use (so ``python -m fmus.dynamics.codegen`` runs clean)."""
    if name == "generate_c":
        from fmus.dynamics.codegen import generate_c

        return generate_c
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
