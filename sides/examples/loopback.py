"""A stand-in robot for trying the master site alone: it hands the master its own hands back.

``slave.robot: loopback`` plays the slave role without a robot. Each step it
reads the master's handle poses from the master's telemetry of the same step
and publishes them as the robot's hand poses on ``slave/out``; the network
carries them back with the link's delay and losses. The master then displays
its own motion, one round trip late: eq. (9) closes through the master's own
position (x_d(t) = x(t − T) + xΔ), the test of the device, the base and the
delayed coupling without a robot. It reads the master's
telemetry directly, as an observer would: what it *sends* still goes through
the network like any robot's output.

It also sends synthetic head-camera frames (JPEG, ``slave.cameras``: rate and
size; rate 0 turns them off) until the robot site renders real ones, so the
master's display path is exercised over the link.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar, cast

import numpy as np

from sides.bus import keys
from sides.bus.messages import IDENTITY, Pose, SlaveOut, Telemetry
from sides.cameras import jpeg_base64, publish_frame
from sides.geometry import Quat, Vec3
from sides.runtime import Inbound, Participant, SiteContext
from sides.units import NS_PER_S

MASTER_TELEMETRY = "master/telemetry"
ARMS = ("right", "left")
EYES = ("left", "right")
#: JPEG quality of the synthetic frames.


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
        self.frames_sent = 0

    def _camera(self, t_ns: int, h_ns: int) -> None:
        """Synthetic frames at the camera rate: a gradient that shifts with time."""
        cams = self.ctx.scenario.slave.cameras
        if cams.rate_hz <= 0:
            return
        period_ns = round(NS_PER_S / cams.rate_hz)
        if (t_ns + h_ns) // period_ns == t_ns // period_ns:
            return  # no frame instant in this step
        t_frame = (t_ns + h_ns) // period_ns * period_ns
        ramp = np.linspace(0, 255, cams.width, dtype=np.float64)
        shift = (t_frame // period_ns) % cams.width
        row = np.roll(ramp, int(shift)).astype(np.uint8)
        pixels = np.repeat(np.repeat(row[None, :, None], cams.height, 0), 3, 2)
        data = jpeg_base64(pixels)
        for eye in EYES:
            publish_frame(self.ctx, eye, t_frame, cams.width, cams.height, data)
            self.frames_sent += 1

    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        hands: dict[str, Pose] | None = None
        for item in inbox:
            msg = item.message
            if item.key == MASTER_TELEMETRY and isinstance(msg, Telemetry):
                # the master's telemetry has the hands as lists of 3 and 4 floats
                values = cast("dict[str, list[float]]", msg.values)
                hands = {
                    arm: Pose(
                        position=cast(Vec3, tuple(values[f"hand_{arm}_position"])),
                        orientation=cast(Quat, tuple(values[f"hand_{arm}_orientation"])),
                    )
                    for arm in ARMS
                }
            elif item.key == keys.MASTER_OUT:
                self.last_master_seq, self.last_master_t_ns = msg.seq, msg.t_ns
        self._camera(t_ns, h_ns)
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
