"""The paper's admittances as the sites run them: FMU parameters from the scenario.

Both sites step the admittance FMUs of :mod:`fmus` (what is exported is what
ran): ``MasterAdmittance`` for eq. (8), ``SlaveAdmittance`` for eq. (4). These
functions map a scenario's settings onto the FMUs' per-axis parameters.
"""

from __future__ import annotations

from typing import Any

from fmus.models.axes import AXES, TRANSLATIONS

ROTATIONS = AXES[len(TRANSLATIONS) :]


def master_admittance_parameters(admittance: Any) -> dict[str, float]:
    """Eq. (8)'s M, B, K per axis from ``master.admittance`` (translations, then rotations)."""
    out: dict[str, float] = {}
    for axis in TRANSLATIONS:
        out[f"M_{axis}"] = admittance.mass_kg
        out[f"B_{axis}"] = admittance.damping_Ns_per_m
        out[f"K_{axis}"] = admittance.stiffness_N_per_m
    for axis in ROTATIONS:
        out[f"M_{axis}"] = admittance.inertia_kgm2
        out[f"B_{axis}"] = admittance.damping_Nms_per_rad
        out[f"K_{axis}"] = admittance.stiffness_Nm_per_rad
    return out


def slave_admittance_parameters(mass_kg: float, damping_n_s_per_m: float) -> dict[str, float]:
    """Eq. (4)'s diagonal M and B on the translations (rotations keep the FMU's defaults)."""
    out: dict[str, float] = {}
    for axis in TRANSLATIONS:
        out[f"M_{axis}"] = mass_kg
        out[f"B_{axis}"] = damping_n_s_per_m
    return out
