"""Both sites' configurations from a recording's telemetry, for what replays a run.

The robot site records its whole ``qpos`` (``slave/telemetry``: the free waist's position and
quaternion, then the joints in the model's order); the master site records its device's two
arms' joints and its base (``q_right``, ``q_left``, ``base_pose`` in ``master/telemetry``),
from which the device's whole ``qpos`` follows, the joints it does not record (none move
but these) at their home keyframe. ``telewalk render`` (:mod:`orchestrator.render`) and the
Foxglove scene (:mod:`orchestrator.scene`) both rebuild the models' configurations here, so
the video and the 3D panel show the same thing.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:  # MuJoCo's import (about a second) only where a model is loaded
    from sides.master.device import Arm, MhiModel

#: The robot and the device (scenario ``slave.robot``, ``master.device``) whose telemetry holds
#: their configurations as read here.
REPLAYED_ROBOT = "hrp2"
REPLAYED_DEVICE = "mhi"
#: The robot site's telemetry signal holding its whole configuration.
ROBOT_QPOS = "qpos"
#: The master site's telemetry signals: the base's pose (x m, y m, yaw rad) and each arm's
#: joints (rad or m, in the arm's joint order).
MASTER_BASE_POSE = "base_pose"
MASTER_ARM_JOINTS: dict[Arm, str] = {"right": "q_right", "left": "q_left"}


def master_qpos(
    mhi: MhiModel, base: Any, right: Any, left: Any, qpos0: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """The device's qpos from its recorded base pose (x, y, yaw) and arms' joints.

    ``qpos0`` (not changed) gives the joints the telemetry does not hold.
    """
    q = qpos0.copy()
    q[mhi.base.qpos_adr] = base
    q[mhi.arms["right"].qpos_adr] = right
    q[mhi.arms["left"].qpos_adr] = left
    return q


def master_qpos_of(
    mhi: MhiModel, values: Mapping[str, Any], qpos0: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64] | None:
    """The device's qpos from one ``master/telemetry`` sample, or None when it lacks a part
    (a master that is not the MHI) or a part has the wrong length."""
    base, right, left = (
        values.get(name) for name in (MASTER_BASE_POSE, *MASTER_ARM_JOINTS.values())
    )
    sizes = (len(mhi.base.qpos_adr), *(len(mhi.arms[a].qpos_adr) for a in MASTER_ARM_JOINTS))
    for part, size in zip((base, right, left), sizes, strict=True):
        if not isinstance(part, list) or len(part) != size:
            return None
    return master_qpos(mhi, base, right, left, qpos0)


def robot_qpos_of(values: Mapping[str, Any], nq: int) -> npt.NDArray[np.float64] | None:
    """The robot's qpos from one ``slave/telemetry`` sample, or None when it has none or one
    of another length than the model's ``nq`` (another robot)."""
    qpos = values.get(ROBOT_QPOS)
    if not isinstance(qpos, list) or len(qpos) != nq:
        return None
    return np.asarray(qpos, dtype=float)
