"""The six axes of a handle or hand, and per-axis variable families.

Axes 1–3 translate along x, y, z (metres); axes 4–6 rotate about x, y, z
(radians). A wrench is (force [N], torque [N·m]). Per-axis variables come in
families ``<prefix>_<axis>`` whose unit depends on whether the axis
translates or rotates.
"""

from __future__ import annotations

from fmus.description import Causality, Variability, Variable

AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
TRANSLATIONS: tuple[str, ...] = AXES[:3]


def family(
    prefix: str,
    *,
    causality: Causality,
    variability: Variability,
    units: tuple[str, str],
    what: str,
    start: float | tuple[float, ...] | None = None,
    axes: tuple[str, ...] = AXES,
) -> list[Variable]:
    """One variable per axis: ``units`` = (translation unit, rotation unit).

    ``start`` is one value for every axis or one per axis.
    """
    out = []
    for i, axis in enumerate(axes):
        value = start[i] if isinstance(start, tuple) else start
        out.append(
            Variable(
                name=f"{prefix}_{axis}",
                causality=causality,
                variability=variability,
                start=value,
                unit=units[0] if axis in TRANSLATIONS else units[1],
                description=f"{what}, axis {axis}",
            )
        )
    return out
