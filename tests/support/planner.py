"""The planner's pattern generator (sides/slave/walking/planner.py) as the planner and the
capture-step tests build it: standing on the floor at the origin, the feet 19 cm apart and
level, stepped every ``DT_S`` (the control period)."""

from __future__ import annotations

import numpy as np

from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.planner import PlannerPatternGenerator, WalkingConfig
from sides.slave.walking.second_stage import LegMasses

#: The generator's period (the control period), s.
DT_S = 0.005
#: Gravity, m/s².
G = 9.81
#: The product's walking settings.
CONFIG = WalkingConfig()
#: The soles' orientation at the start (level, facing +x).
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
#: The CoM at the start (5 mm ahead of the feet's centre), m.
COM0 = (0.005, 0.0, 0.81)


def planner_generator(
    config: WalkingConfig = CONFIG, leg_masses: LegMasses | None = None
) -> PlannerPatternGenerator:
    """The generator with ``config`` (and the robot's three-mass model ``leg_masses``, which
    ``config.second_stage`` needs), standing at the origin, the soles at height 0."""
    return PlannerPatternGenerator(
        Footprint(0.0, -0.095, 0.0, "right", 0.0),
        Footprint(0.0, 0.095, 0.0, "left", 0.0),
        COM0,
        {"right": IDENTITY, "left": IDENTITY},
        0.0,
        DT_S,
        G,
        config,
        leg_masses=leg_masses,
    )
