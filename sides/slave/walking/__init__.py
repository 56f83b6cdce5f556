"""The walking side of the humanoid (paper Sec. III-C/D).

This package is meant to hold the pattern generator (CoM and ZMP references from the cart-table),
the footsteps, the step decision that turns the hands' forces into steps, and the balance
stabilizer. For now only the stabilizer (:mod:`.stabilizer`) is here. The standing robot uses
it: it offsets the CoM reference so that the measured ZMP stays at the support polygon's centre
while a person pushes and pulls the hands.
"""

from sides.slave.walking.stabilizer import (
    DEFAULT_CONFIG,
    BalanceStabilizer,
    HandWrench,
    StabilizerConfig,
    wrench_com_offset,
)

__all__ = [
    "DEFAULT_CONFIG",
    "BalanceStabilizer",
    "HandWrench",
    "StabilizerConfig",
    "wrench_com_offset",
]
