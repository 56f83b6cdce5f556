"""A stand-in robot for trying the master site alone: it hands the master its own hands back.

``slave.robot: loopback`` plays the slave role without a robot. Each step it
reads the master's handle poses from the master's telemetry of the same step
and publishes them as the robot's hand poses on ``slave/out``; the network
carries them back with the link's delay and losses. The master then displays
its own motion, one round trip late: eq. (9) closes through the master's own
position (x_d(t) = x(t − T) + xΔ), the test of the device, the base and the
delayed coupling without a robot (issue: master site). It reads the master's
telemetry directly, as an observer would: what it *sends* still goes through
the network like any robot's output.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from sides.bus import keys
from sides.bus.messages import IDENTITY, Pose, SlaveOut, Telemetry
from sides.runtime import Inbound, Participant, SiteContext

MASTER_TELEMETRY = "master/telemetry"
ARMS = ("right", "left")


class SlaveLoopback(Participant):
    """The slave role played by a mirror of the master's handles."""

    role: ClassVar[str] = "slave"
    listens: ClassVar[tuple[str, ...]] = (MASTER_TELEMETRY,)
    waits_for: ClassVar[tuple[str, ...]] = ("master",)
    peers: ClassVar[tuple[str, ...]] = ("network", "master")

    def __init__(self, ctx: SiteContext) -> None:
        super().__init__(ctx)
        self.last_master_seq = -1
        self.last_master_t_ns = -1

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        hands: dict[str, Pose] | None = None
        for item in inbox:
            msg = item.message
            if item.key == MASTER_TELEMETRY and isinstance(msg, Telemetry):
                hands = {
                    arm: Pose(
                        position=tuple(msg.values[f"hand_{arm}_position"]),  # type: ignore[arg-type]
                        orientation=tuple(msg.values[f"hand_{arm}_orientation"]),  # type: ignore[arg-type]
                    )
                    for arm in ARMS
                }
            elif item.key == keys.MASTER_OUT:
                self.last_master_seq, self.last_master_t_ns = msg.seq, msg.t_ns
        if hands is None:
            return  # the master published no handle poses this step
        self.ctx.publish(
            keys.SLAVE_OUT,
            SlaveOut,
            t_ns=t_ns + h_ns,
            right=hands["right"],
            left=hands["left"],
            body=Pose(position=(0.0, 0.0, 0.0), orientation=IDENTITY),
            master_seq=self.last_master_seq,
            master_t_ns=self.last_master_t_ns,
        )
