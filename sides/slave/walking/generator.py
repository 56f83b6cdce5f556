"""What a pattern generator is: footprints in, one control period's CoM and feet targets out.

The Stack of Tasks takes its top targets from it (paper Sec. III-C): the feet (e_walk) and
the CoM (e_com). Two generators implement :class:`PatternGenerator` on the same cart-table
model and the same footstep logic (:mod:`.step_plan`):

- :class:`~.preview_generator.PreviewGenerator`, the paper's planner mode: Kajita's preview
  control on a queue of footprints frozen ``window_s`` (3.2 s) ahead;
- :class:`~.mpc_generator.MpcGenerator`, the paper's future work: an online MPC that replans
  the footprints beyond ``window_s`` (0.8 s) every period from the measured CoM, with a
  capture step after a push.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.walking.footsteps import Footprint, Side


@dataclass
class FootTarget:
    """A foot's target: sole position (3,) m, orientation (w, x, y, z), twist (linear,
    angular; (6,), world) and whether it is on the floor."""

    position: np.ndarray
    quat: np.ndarray
    twist: np.ndarray
    in_contact: bool


@dataclass
class WalkingReference:
    """One period's targets: the CoM (3,) and its velocity, the ZMP reference (2,), the
    feet, and whether the robot is walking."""

    com_m: np.ndarray
    com_velocity_m_s: np.ndarray
    zmp_m: np.ndarray
    feet: dict[Side, FootTarget]
    walking: bool


class PatternGenerator(Protocol):
    """Footprints → CoM and feet references, one control period at a time."""

    @property
    def t_s(self) -> float:
        """The generator's time t = k dt, s (k the periods stepped)."""
        ...

    @property
    def walking(self) -> bool:
        """True from the first weight shift to the end of the last step."""
        ...

    @property
    def idle(self) -> bool:
        """True while no walk is planned or under way (the robot just stands)."""
        ...

    @property
    def steps_taken(self) -> int:
        """The steps completed (touched down) since the robot started, over all walks."""
        ...

    @property
    def decisions(self) -> list[tuple[float, Footprint]]:
        """Every footprint decided, with the time it was decided (s): the walk's log."""
        ...

    def request(
        self, forward_m: float, left_m: float, turn_rad: float, *, mark_time: bool = False
    ) -> None:
        """The step decision's wish for the body's displacement by the next step (0, 0, 0:
        none), in the frame of :meth:`feet_frame`; ``mark_time``: while walking, a zero wish
        is a step in place rather than the end of the walk (it never starts one)."""
        ...

    def feet_frame(self) -> tuple[np.ndarray, float]:
        """The horizontal frame of the last two footprints the generator holds to: their
        centre (x, y) m and mean yaw rad."""
        ...

    def step(
        self,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        lean_xy_m: ArrayLike | None = None,
    ) -> WalkingReference:
        """Advance one period from the measured CoM and velocity (x, y) with the hands'
        ``lean_xy_m`` (2,) held over the horizon; the references at the new time."""
        ...


def checked_lean(lean_xy_m: ArrayLike | None) -> np.ndarray:
    """The hands' lean Δc (2,) m as an array (zeros for None); a clear error otherwise."""
    lean = np.zeros(2) if lean_xy_m is None else np.asarray(lean_xy_m, dtype=np.float64)
    if lean.shape != (2,) or not np.isfinite(lean).all():
        raise ValueError(f"lean_xy_m must be 2 finite numbers, got {lean_xy_m!r}")
    return lean
