"""The walking side of the humanoid (paper Sec. III-C/D).

- :mod:`.preview`: Kajita's ZMP preview control on the cart-table (the pattern generator's
  CoM from the ZMP reference; its gains equal jrl-walkgen's, the generator the paper used);
- :mod:`.footsteps`: footprints, the step limits and the planner mode's footprint queue;
- :mod:`.swing`: the swing foot's trajectory between two footprints;
- :mod:`.mpc`: the online generator (beyond the paper): linear MPC of the CoM with the ZMP
  in the support rectangles, a DAQP QP re-solved every control cycle from the state;
- :mod:`.planner`: the planner mode's pattern generator (footprint queue + preview → the
  CoM and feet targets of the stack's top tasks);
- :mod:`.step_decision`: the next step from the hands' offset in the waist frame (Sec. III-D);
- :mod:`.stabilizer`: the balance stabilizer on the CoM reference (measured ZMP and hand
  wrenches), which the standing robot already uses.
"""

from sides.slave.walking.footsteps import Footprint, FootstepQueue, StepLimits, clip_step
from sides.slave.walking.mpc import (
    MpcConfig,
    MpcWalkingGenerator,
    SupportRectangle,
    prediction_matrices,
    support_schedule,
)
from sides.slave.walking.planner import (
    FootTarget,
    PlannerPatternGenerator,
    WalkingConfig,
    WalkingReference,
)
from sides.slave.walking.preview import (
    PreviewController,
    PreviewGains,
    SupportPoint,
    cart_table,
    preview_gains,
    zmp_reference,
)
from sides.slave.walking.stabilizer import (
    DEFAULT_CONFIG,
    BalanceStabilizer,
    HandWrench,
    StabilizerConfig,
    wrench_com_offset,
)
from sides.slave.walking.step_decision import StepDecisionConfig, decide_step
from sides.slave.walking.swing import swing_pose

__all__ = [
    "DEFAULT_CONFIG",
    "BalanceStabilizer",
    "FootTarget",
    "Footprint",
    "FootstepQueue",
    "HandWrench",
    "MpcConfig",
    "MpcWalkingGenerator",
    "PlannerPatternGenerator",
    "PreviewController",
    "PreviewGains",
    "StabilizerConfig",
    "StepDecisionConfig",
    "StepLimits",
    "SupportPoint",
    "SupportRectangle",
    "WalkingConfig",
    "WalkingReference",
    "cart_table",
    "clip_step",
    "decide_step",
    "prediction_matrices",
    "preview_gains",
    "support_schedule",
    "swing_pose",
    "wrench_com_offset",
    "zmp_reference",
]
