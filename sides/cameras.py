"""Head-camera frames on the bus: an image (height × width × 3, uint8 RGB) as a base64 JPEG in
a :class:`~sides.bus.messages.CameraFrame` on ``slave/camera/<eye>`` (the robot site renders
them; the loopback stand-in draws a test pattern)."""

from __future__ import annotations

import base64
import io

import numpy as np

from sides.bus.messages import CameraFrame
from sides.runtime import SiteContext

JPEG_QUALITY = 80
"""The frames' JPEG quality (PIL's 1–95 scale)."""


def jpeg_base64(pixels: np.ndarray, quality: int = JPEG_QUALITY) -> str:
    """``pixels`` (height, width, 3) uint8 RGB as a base64 JPEG of ``quality``."""
    from PIL import Image  # only a site that sends frames pays for the import

    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="JPEG", quality=quality)
    return base64.b64encode(buf.getvalue()).decode()


def publish_frame(
    ctx: SiteContext, eye: str, t_ns: int, width: int, height: int, jpeg_b64: str
) -> None:
    """One eye's frame (``left`` or ``right``) at ``t_ns`` on ``slave/camera/<eye>``."""
    ctx.publish(
        f"slave/camera/{eye}",
        CameraFrame,
        t_ns=t_ns,
        side=eye,
        width=width,
        height=height,
        data=jpeg_b64,
    )
