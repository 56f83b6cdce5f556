"""The robot site (slave.robot: hrp2) as the tests and the benchmarks build it: its scenario
(standing, or walking with either pattern generator), the communication step they step it by,
the balance bounds they hold it to, and the walking part of a walking site."""

from __future__ import annotations

from typing import Literal

import numpy as np

from sides.scenario import Scenario
from sides.slave.controller.walking import WalkingControl
from sides.slave.site import SlaveHrp2
from sides.units import NS_PER_S

#: A pattern generator: Kajita's preview control (the paper's planner mode) or the online MPC.
Generator = Literal["preview", "mpc"]
GENERATORS: tuple[Generator, ...] = ("preview", "mpc")

#: The site's communication step in the tests and the benchmarks, ns…
STEP_NS = 20_000_000
#: …and s.
STEP_S = STEP_NS / NS_PER_S

#: The balance bounds: the ZMP at least 1 cm inside the support polygon…
ZMP_MARGIN_MIN_M = 0.01
#: …and the feet under 1°.
FOOT_TILT_MAX_RAD = float(np.radians(1.0))


def robot_scenario() -> Scenario:
    """The robot site's scenario: the hrp2 standing (``slave.walking: false``), holding hands
    with the collaborator (the site's defaults), no cameras, a 1-DOF master."""
    return Scenario.model_validate(
        {
            "schema": "telewalk/scenario/v1",
            "name": "robot-site",
            "duration_s": 60,
            "seed": 1,
            "master": {"device": "mass_1dof", "mass_1dof": {}},
            "slave": {"robot": "hrp2", "walking": False, "cameras": {"rate_hz": 0}},
        }
    )


def walking_scenario(generator: Generator) -> Scenario:
    """:func:`robot_scenario` with walking on (``slave.walking``) and ``generator``."""
    doc = robot_scenario().to_data()
    doc["slave"]["walking"] = True
    doc["slave"]["pattern_generator"] = generator
    return Scenario.model_validate(doc)


def walking_of(site: SlaveHrp2) -> WalkingControl:
    """The site's walking part (the site walks)."""
    walking = site.controller.walking
    assert walking is not None, "the site does not walk"
    return walking
