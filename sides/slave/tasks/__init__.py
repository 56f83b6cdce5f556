"""The humanoid's task features on MuJoCo (paper Sec. III-A/B/E), one per file.

Each is a :class:`sides.slave.sot.Feature` (e, J = ∂e/∂q, ė = J q̇) read from a
:class:`RobotState` (model, data, q) that the site updates **once** per control step
(``mj_kinematics`` + ``mj_comPos``, :mod:`.state`). J's columns are MuJoCo's ``qvel`` (nv =
36): the free joint's linear velocity (world), its angular velocity (WAIST frame), the 30
joints; the stack's q̇ is applied with ``mj_integratePos`` (:meth:`RobotState.integrate`).

| paper's task | feature | rows |
|---|---|---|
| e_walk / e_feet (both feet) | :class:`FeetFeature` (or two :class:`FrameFeature`) | 12 |
| e_com | :class:`ComFeature` | 3 |
| e_zr, e_zl (hand heights while walking) | :class:`HandHeightFeature` | 1 each |
| e_fr, e_fl (force-based hands, tracking the admittance's r) | :class:`FrameFeature` | 6 each |
| e_head | :class:`HeadOrientationFeature` | 3 |
| e_grip | :class:`GripperFeature` | 2 |
| posture (half-sitting) | :class:`PostureFeature` | 30 |

Positions and rotation vectors are in world axes; orientation errors are log(q ⊗ q*⁻¹)
(:mod:`.rotation`). Every ``compute_error``/``compute_jacobian`` returns the feature's own
preallocated buffer, overwritten by the next call: copy it to keep it.
"""

from sides.slave.tasks.com import ComFeature
from sides.slave.tasks.frame import FEET_SITES, FeetFeature, FrameFeature, Pose, site_pose
from sides.slave.tasks.gripper import GRIPPER_JOINTS, GripperFeature
from sides.slave.tasks.hand_height import HandHeightFeature
from sides.slave.tasks.head import HeadOrientationFeature
from sides.slave.tasks.posture import ACTUATED_JOINTS, BODY_JOINTS, PostureFeature
from sides.slave.tasks.rotation import left_jacobian_inverse, quat_log
from sides.slave.tasks.state import RobotState

__all__ = [
    "ACTUATED_JOINTS",
    "BODY_JOINTS",
    "FEET_SITES",
    "GRIPPER_JOINTS",
    "ComFeature",
    "FeetFeature",
    "FrameFeature",
    "GripperFeature",
    "HandHeightFeature",
    "HeadOrientationFeature",
    "Pose",
    "PostureFeature",
    "RobotState",
    "left_jacobian_inverse",
    "quat_log",
    "site_pose",
]
