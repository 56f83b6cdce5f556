"""The walking side of the humanoid (paper Sec. III-C/D).

- :mod:`.preview`: Kajita's ZMP preview control on the cart-table (the pattern generator's
  CoM from the ZMP reference; its gains equal jrl-walkgen's, the generator the paper used);
- :mod:`.footsteps`: footprints, the step limits and the planner mode's footprint queue;
- :mod:`.swing`: the swing foot's trajectory between two footprints;
- :mod:`.support`: the support geometry: the soles' rectangles, their convex hulls as
  half-planes, the support polygons of a footprint schedule;
- :mod:`.mpc`: linear MPC of the cart-table's CoM with the ZMP in the support polygons, a
  DAQP QP re-solved every control cycle from the state;
- :mod:`.generator`: what a pattern generator is (:class:`PatternGenerator`: footprints in,
  the CoM and feet targets of the stack's top tasks out); :mod:`.step_plan`, the footstep
  logic both generators share; :mod:`.config`, their settings;
- :mod:`.preview_generator`: the paper's planner mode (frozen footprints, preview control);
- :mod:`.mpc_generator`: the online generator (beyond the paper: replanned footprints, the
  MPC from the measured CoM, the capture step of :mod:`.capture`);
- :mod:`.step_decision`: the next step from the hands' offset in the waist frame (Sec. III-D);
- :mod:`.stabilizer`: the balance stabilizer on the CoM reference (measured ZMP and hand
  wrenches), which the standing robot already uses.
"""

from sides.slave.walking.config import MpcGeneratorConfig, PreviewConfig, WalkingConfig
from sides.slave.walking.footsteps import Footprint, FootstepQueue, StepLimits, clip_step
from sides.slave.walking.generator import FootTarget, PatternGenerator, WalkingReference
from sides.slave.walking.mpc import CartTableMpc
from sides.slave.walking.mpc_generator import MpcGenerator
from sides.slave.walking.mpc_model import MpcConfig, prediction_matrices
from sides.slave.walking.preview import (
    PreviewController,
    PreviewGains,
    SupportPoint,
    cart_table,
    preview_gains,
    zmp_reference,
)
from sides.slave.walking.preview_generator import PreviewGenerator
from sides.slave.walking.stabilizer import (
    DEFAULT_CONFIG,
    BalanceStabilizer,
    HandWrench,
    StabilizerConfig,
    wrench_com_offset,
)
from sides.slave.walking.step_decision import StepDecisionConfig, decide_step
from sides.slave.walking.support import SupportPolygon, SupportRectangle, support_schedule
from sides.slave.walking.swing import swing_pose

__all__ = [
    "DEFAULT_CONFIG",
    "BalanceStabilizer",
    "CartTableMpc",
    "FootTarget",
    "Footprint",
    "FootstepQueue",
    "HandWrench",
    "MpcConfig",
    "MpcGenerator",
    "MpcGeneratorConfig",
    "PatternGenerator",
    "PreviewConfig",
    "PreviewController",
    "PreviewGains",
    "PreviewGenerator",
    "StabilizerConfig",
    "StepDecisionConfig",
    "StepLimits",
    "SupportPoint",
    "SupportPolygon",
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
