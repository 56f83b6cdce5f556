"""The path a simulated person intends to walk (``master.operator.path``, DESIGN.md §3):
waypoints on the floor, piecewise linear in position and yaw between them
(:class:`PlanarPath`).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from typing import TYPE_CHECKING

from sides.geometry import Pose, wrap_angle

if TYPE_CHECKING:
    from sides.scenario import PathPoint

__all__ = ["PlanarPath"]


class PlanarPath:
    """A person's intended path: waypoints (t, x, y, yaw), world frame (DESIGN.md §3).

    Between waypoints i and i+1 position and yaw are linear in t; before the first waypoint
    and after the last the pose is held (velocity 0). Yaw goes the short way round: each
    segment turns by ``wrap(yaw₁ − yaw₀) ∈ (−π, π]``, so 3.0 → −3.0 rad turns +0.28 rad
    through ±π (a larger turn needs intermediate waypoints). At a waypoint's time the
    segment that starts there applies.
    """

    def __init__(self, points: Sequence[PathPoint]) -> None:
        if not points:
            raise ValueError("a path needs at least one waypoint")
        self.t_s = [float(p.t) for p in points]
        if any(b <= a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError(f"waypoint times must be strictly increasing, got {self.t_s}")
        self.x_m = [float(p.x) for p in points]
        self.y_m = [float(p.y) for p in points]
        unwrapped = [float(points[0].yaw)]
        for p in points[1:]:
            unwrapped.append(unwrapped[-1] + wrap_angle(float(p.yaw) - unwrapped[-1]))
        self.yaw_unwrapped_rad = unwrapped

    def _segment(self, t_s: float) -> int | None:
        """Index i of the segment [t_i, t_i+1) holding ``t_s``, None when the pose is held."""
        i = bisect_right(self.t_s, t_s)
        if i == 0 or i == len(self.t_s):
            return None
        return i - 1

    def planar(self, t_s: float) -> tuple[float, float, float]:
        """``(x m, y m, yaw rad)`` at ``t_s``; yaw wrapped into (−π, π]."""
        i = self._segment(t_s)
        if i is None:
            j = 0 if t_s < self.t_s[0] else -1
            return self.x_m[j], self.y_m[j], wrap_angle(self.yaw_unwrapped_rad[j])
        a = (t_s - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        x = self.x_m[i] + a * (self.x_m[i + 1] - self.x_m[i])
        y = self.y_m[i] + a * (self.y_m[i + 1] - self.y_m[i])
        yaw0, yaw1 = self.yaw_unwrapped_rad[i], self.yaw_unwrapped_rad[i + 1]
        return x, y, wrap_angle(yaw0 + a * (yaw1 - yaw0))

    def velocity(self, t_s: float) -> tuple[float, float, float]:
        """``(ẋ m/s, ẏ m/s, ψ̇ rad/s)`` at ``t_s`` (piecewise constant)."""
        i = self._segment(t_s)
        if i is None:
            return 0.0, 0.0, 0.0
        dt = self.t_s[i + 1] - self.t_s[i]
        return (
            (self.x_m[i + 1] - self.x_m[i]) / dt,
            (self.y_m[i + 1] - self.y_m[i]) / dt,
            (self.yaw_unwrapped_rad[i + 1] - self.yaw_unwrapped_rad[i]) / dt,
        )

    def state(self, t_s: float) -> tuple[float, float, float, float, float, float]:
        """:meth:`planar` and :meth:`velocity` at ``t_s`` from one segment search:
        ``(x, y, yaw, ẋ, ẏ, ψ̇)``."""
        i = self._segment(t_s)
        if i is None:
            j = 0 if t_s < self.t_s[0] else -1
            return self.x_m[j], self.y_m[j], wrap_angle(self.yaw_unwrapped_rad[j]), 0.0, 0.0, 0.0
        dt = self.t_s[i + 1] - self.t_s[i]
        a = (t_s - self.t_s[i]) / dt
        dx, dy = self.x_m[i + 1] - self.x_m[i], self.y_m[i + 1] - self.y_m[i]
        yaw0, dyaw = (
            self.yaw_unwrapped_rad[i],
            self.yaw_unwrapped_rad[i + 1] - self.yaw_unwrapped_rad[i],
        )
        return (
            self.x_m[i] + a * dx,
            self.y_m[i] + a * dy,
            wrap_angle(yaw0 + a * dyaw),
            dx / dt,
            dy / dt,
            dyaw / dt,
        )

    def pose(self, t_s: float) -> Pose:
        """The path pose at ``t_s`` on the floor (z = 0)."""
        return Pose.from_planar(*self.planar(t_s))
