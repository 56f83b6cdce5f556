"""The pattern generators (sides/slave/walking/) as their tests build them: standing on the
floor at the origin, the feet 19 cm apart and level, stepped every ``DT_S`` (the control
period)."""

from __future__ import annotations

import numpy as np

from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.generator import PatternGenerator, WalkingReference
from sides.slave.walking.mpc_generator import MpcGenerator
from sides.slave.walking.preview_generator import PreviewGenerator
from sides.slave.walking.second_stage import LegMasses

#: The generators' period (the control period), s.
DT_S = 0.005
#: Gravity, m/s².
G = 9.81
#: The product's walking settings.
CONFIG = WalkingConfig()
#: The soles' orientation at the start (level, facing +x).
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
#: The CoM at the start (5 mm ahead of the feet's centre), m.
COM0 = (0.005, 0.0, 0.81)
#: The feet where the generators start.
RIGHT = Footprint(0.0, -0.095, 0.0, "right", 0.0)
LEFT = Footprint(0.0, 0.095, 0.0, "left", 0.0)


def preview_generator(
    config: WalkingConfig = CONFIG, leg_masses: LegMasses | None = None
) -> PreviewGenerator:
    """The planner mode's generator with ``config`` (and the robot's three-mass model
    ``leg_masses``, which ``config.preview.second_stage`` needs), the soles at height 0."""
    feet = {"right": IDENTITY, "left": IDENTITY}
    return PreviewGenerator(RIGHT, LEFT, COM0, feet, 0.0, DT_S, G, config, leg_masses=leg_masses)


def mpc_generator(config: WalkingConfig = CONFIG) -> MpcGenerator:
    """The online generator with ``config``, the soles at height 0."""
    feet = {"right": IDENTITY, "left": IDENTITY}
    return MpcGenerator(RIGHT, LEFT, COM0, feet, 0.0, DT_S, G, config)


def generator(kind: str, config: WalkingConfig = CONFIG) -> PatternGenerator:
    """The generator ``kind`` (``preview`` or ``mpc``, as the scenario names it)."""
    return mpc_generator(config) if kind == "mpc" else preview_generator(config)


def run_wish(
    pg: PatternGenerator,
    duration_s: float,
    wish: tuple[float, float, float],
    until_s: float,
) -> list[WalkingReference]:
    """``pg`` stepped for ``duration_s``, asked for ``wish`` until ``until_s`` and for no step
    after; the references of every period."""
    out = []
    for k in range(round(duration_s / DT_S)):
        t = k * DT_S
        pg.request(*(wish if t < until_s else (0.0, 0.0, 0.0)))
        out.append(pg.step())
    return out
