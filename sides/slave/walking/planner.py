"""The planner mode's pattern generator (paper Sec. III-C): footprints in, CoM and feet out.

Each control period it gives the Stack of Tasks its top targets — the feet (e_walk) and the
CoM (e_com) — from a queue of footprints (:class:`~.footsteps.FootstepQueue`) and Kajita's
preview control (:mod:`.preview`). Timing of a step j (footprint f_j touches down at t_j; P
the step period, D = ``double_support_ratio`` · P the double support, S = P − D the single
support):

- the foot that goes to f_j lifts off f_{j−2} at t_{j−1} + D and touches down at t_j
  (:func:`~.swing.swing_pose`), while the other foot, on f_{j−1}, supports;
- the ZMP reference is on f_{j−1} from t_{j−1} + D and moves to f_j during [t_j, t_j + D];
- before the first step, the ZMP goes from where the robot stands to the first support foot
  during the double support that ends at the first lift-off; after the last step, to the
  middle of the two last footprints (plus the CoM's offset from the feet's centre when the
  robot started, so that a robot at rest stays at rest).

A walk starts when :meth:`PlannerPatternGenerator.request` asks for a step while standing:
the first footprint is planted ``preview_s`` + P later, so that the preview sees the ZMP's
first motion a whole horizon ahead. While the requests go on, a footprint is appended each
time fewer than ``queue_length`` are planned (the paper: "a new footprint is then added each
time one step has been executed"); footprints inside ``window_s`` never change. When the
requests stop, one closing step brings the feet side by side, and the walk ends.

With the online generator (MPC), the footprints beyond ``mpc_window_s`` are replanned every
period, and after a push the capture step (:mod:`.capture`, ``mpc_capture_step``) moves the
next of them, and the frozen one the swing foot is flying to, by the measured DCM error.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from sides.geometry import quat_from_yaw, quat_multiply
from sides.slave.walking.capture import (
    CaptureStepConfig,
    capture_step_offset,
    divergent_component,
)
from sides.slave.walking.footsteps import (
    SIDES,
    Footprint,
    FootstepQueue,
    Side,
    StepLimits,
    clip_step,
    footprint_after,
    other,
    wrap_angle,
)
from sides.slave.walking.mpc import (
    PERIOD_RATIO_TOL,
    MpcConfig,
    MpcOutput,
    MpcWalkingGenerator,
    StateFeedback,
    ZmpOffsets,
    support_schedule,
)
from sides.slave.walking.preview import (
    DEFAULT_PREVIEW_S,
    DEFAULT_Q_ZMP,
    DEFAULT_R_JERK,
    PreviewController,
    SupportPoint,
    ZmpReferenceWindow,
    preview_gains,
)
from sides.slave.walking.second_stage import LegMasses, SecondStage
from sides.slave.walking.swing import swing_pose

LOGGER = logging.getLogger(__name__)

XY = slice(0, 2)
MPC_SAFETY_MARGIN_M = 0.045
"""How far inside the soles the online generator keeps its (cart-table) ZMP, m. In MuJoCo the
robot's measured ZMP is 5–7 cm RMS off the cart-table's while walking (mostly the servos'
lag behind the plan, not the swing legs' mass: docs/walking-experiments.md);
with the MPC's default 1 cm the measured margin fell to 1–2 mm, with 4.5 cm it stays above
1 cm for 0.1–0.2 m steps."""
MPC_FEEDBACK_GAINS: tuple[float, float] = (1.0, 0.0)
"""The shares (along the feet's heading, across it) of the measured CoM's excess beyond the
dead zones that reset the online generator's state: all along, none across. Laterally open
loop, because with the footprints fixed a sideways-pushed state cannot be captured on the
planned feet within the model's soles; a sideways push moves the footprints instead (the
capture step). Measured: docs/walking-experiments.md."""
MPC_RECOVERY_MARGIN_M = 0.015
"""The online generator's margin while its state is reset by a measured CoM off the plan (a
push), and its QP's fallback margin when the 4.5 cm one is infeasible, m: the whole sole less
1.5 cm. (With 4.5 cm the ZMP of a pushed robot may use ±2.4 cm of the sole's width only.)"""


class WalkingConfig(BaseModel):
    """The planner mode's parameters (paper Sec. III-C; DESIGN.md §8)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    step_period_s: float = Field(0.8, gt=0, description="P, one step, s (the paper's 0.8 s).")
    double_support_ratio: float = Field(
        0.2, gt=0, lt=1, description="D / P, the share of a step both feet are down."
    )
    step_height_m: float = Field(
        0.05,
        gt=0,
        description="h₀, the swing foot's peak height at single supports of "
        "step_height_single_support_s or longer (the paper's 0.8 s steps), m.",
    )
    step_height_single_support_s: float = Field(
        0.64,
        gt=0,
        description="S₀, the single support (the paper's: 0.8 s × 0.8) below which the swing "
        "foot's peak height shrinks as S²: h = h₀ min(1, (S / S₀)²) (:attr:`swing_height_m`), "
        "which holds its peak vertical acceleration (∝ h / S²) at the paper's. Measured, "
        "MPC, 0.15 m strides every 0.5 s: with 5 cm the ZMP left the 1 cm bound (−1.6 cm) "
        "and the feet tilted 1.25°; with 2 cm the margin is 0.8 cm and the tilt 0.7°, s.",
    )
    min_step_height_m: float = Field(
        0.01,
        gt=0,
        description="The swing foot's peak height never goes below this (floor clearance), m.",
    )
    window_s: float = Field(
        3.2, ge=0, description="Footprints closer than this in time never change, s."
    )
    queue_length: int = Field(4, ge=1, description="Footprints the generator is given ahead.")
    preview_s: float = Field(DEFAULT_PREVIEW_S, gt=0, description="The preview horizon, s.")
    q_zmp: float = Field(DEFAULT_Q_ZMP, gt=0, description="Q of the preview control.")
    r_jerk: float = Field(DEFAULT_R_JERK, gt=0, description="R of the preview control.")
    limits: StepLimits = Field(default_factory=StepLimits)
    generator: Literal["preview", "mpc"] = Field(
        "preview",
        description="The CoM from the ZMP: Kajita's preview control (the paper) or the online "
        "MPC (:mod:`.mpc`, its conclusion's future work).",
    )
    second_stage: bool = Field(
        False,
        description="With the preview control, the paper's second stage (:mod:`.second_stage`): "
        "the multibody ZMP error of a three-mass model through a second preview controller; "
        "a walk then starts two previews plus one step after the first request. Off by "
        "default: it brings the three-mass ZMP of the plan from 1.5 to 0.13 cm RMS of the "
        "reference, but in MuJoCo the measured ZMP's margin is not larger with it (3 m "
        "forward and back: 0.06 cm with, 0.01 cm without; 1 m sideways: 1.1 cm with, 1.95 cm "
        "without): there the stabilizer and the whole-body tracking dominate the ZMP error.",
    )
    plan_hand_lean: bool = Field(
        True,
        description="The generator plans the stabilizer's lean against the hands' measured "
        "wrenches (:attr:`.stabilizer.BalanceStabilizer.plan_lean_m`, held over the horizon: "
        "Harada et al. 2007) instead of the stabilizer adding it to the plan's CoM, so that "
        "the plan is the CoM the robot is to have. Measured, 3 m forward and back with the "
        "collaborator following (its ~40 N of drag lean the robot 3–5 cm): CoM RMS to the "
        "plan 2.6 cm with the lean in the offset.",
    )
    mpc: MpcConfig = Field(
        default_factory=lambda: MpcConfig(
            safety_margin_m=MPC_SAFETY_MARGIN_M, fallback_margin_m=MPC_RECOVERY_MARGIN_M
        ),
        description="The online generator's QP.",
    )
    mpc_samples_per_step: int = Field(
        8,
        ge=1,
        description="With the MPC, its sample period is at most P / this (a whole number of "
        "control periods; mpc.mpc_period_s at the paper's 0.8 s), its horizon kept "
        "(:meth:`mpc_sampling`): with 0.1 s samples a 0.4 s step's 0.08 s double support has "
        "no sample of its own. Measured, 0.15 m strides every 0.5 s: ZMP margin 0.8 cm with "
        "0.1 s samples (P / 5), 1.1 cm with 0.06 s (P / 8; P / 10 and P / 12: 1.07 cm); the "
        "QP's median solve 80 µs with 16 samples, 250 µs with 27 (0.5 s), 310 µs with 32 "
        "(0.4 s).",
    )
    mpc_feedback_dead_zone_m: float = Field(
        0.02,
        ge=0,
        description="With the MPC, the measured CoM resets the generator's state by what it "
        "is off beyond this, m: the multibody robot's CoM sways ~1 cm about the cart-table's "
        "every step, which must not move the plan; a push moves it more.",
    )
    mpc_feedback_dead_zone_m_s: float = Field(
        0.1,
        ge=0,
        description="The same for the CoM velocity, m/s.",
    )
    mpc_feedback_bias_s: float = Field(
        1.0,
        ge=0,
        description="With the MPC, the time constant of the slow estimate of the measured "
        "CoM's (and velocity's) bias from the generator's state, which the dead zones are "
        "centred on (the multibody CoM trails the cart-table's by 2–4 cm while walking: not a "
        "push), s; 0: no bias estimate.",
    )
    mpc_recovery_margin_m: float = Field(
        MPC_RECOVERY_MARGIN_M,
        ge=0,
        description="With the MPC, the ZMP's margin inside the soles while the measured CoM "
        "resets the generator's state and for mpc_recovery_s after, m.",
    )
    mpc_recovery_s: float = Field(
        1.0,
        ge=0,
        description="With the MPC, how long the recovery margin holds after the last reset, s.",
    )
    mpc_window_s: float = Field(
        0.8,
        ge=0,
        description="With the MPC, footprints planted closer than this in time never change "
        "(the swing foot's target; only the capture step retargets it, after a push); those "
        "after it are replanned every period from the step decision, s.",
    )
    mpc_capture_step: CaptureStepConfig = Field(
        default_factory=CaptureStepConfig,
        description="With the MPC, the next footprint beyond mpc_window_s moves by a share "
        "of the measured DCM error (:mod:`.capture`): the footstep adaptation a pushed "
        "robot steps out with.",
    )
    mpc_start_delay_s: float = Field(
        0.8,
        gt=0,
        description="With the MPC, the first footprint is planted this plus one step period "
        "after the first request (it needs no preview, only a double support to shift the "
        "CoM), s.",
    )

    @property
    def single_support_s(self) -> float:
        """S = (1 − D / P) P, s."""
        return (1.0 - self.double_support_ratio) * self.step_period_s

    @property
    def swing_height_m(self) -> float:
        """The swing foot's peak height h = max(h_min, h₀ min(1, (S / S₀)²)), m
        (``step_height_single_support_s``)."""
        scale = min(1.0, (self.single_support_s / self.step_height_single_support_s) ** 2)
        return max(self.min_step_height_m, self.step_height_m * scale)

    def mpc_sampling(self, control_period_s: float) -> MpcConfig:
        """The online generator's QP settings for this step period and ``control_period_s``
        dt: T_mpc = min(mpc.mpc_period_s, dt ⌊P / (n dt)⌋) (n = ``mpc_samples_per_step``, at
        least dt), and N = ⌈H / T_mpc⌉ samples for the configured horizon H = N₀ T₀."""
        base = self.mpc
        horizon = base.n_samples * base.mpc_period_s
        per_step = self.step_period_s / self.mpc_samples_per_step
        whole = max(1, math.floor(per_step / control_period_s + PERIOD_RATIO_TOL))
        period = min(base.mpc_period_s, whole * control_period_s)
        samples = max(base.n_samples, math.ceil(horizon / period - PERIOD_RATIO_TOL))
        return base.model_copy(
            update={
                "control_period_s": control_period_s,
                "mpc_period_s": period,
                "n_samples": samples,
            }
        )


@dataclass
class _MpcFeedback:
    """The online generator's feedback from the measured CoM (position, velocity) and until
    when (s) it keeps the recovery margin."""

    position: StateFeedback
    velocity: StateFeedback
    recovery_until_s: float = -math.inf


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


class PlannerPatternGenerator:
    """Footprints → CoM and feet references, one control period at a time (module)."""

    def __init__(
        self,
        right: Footprint,
        left: Footprint,
        com_m: ArrayLike,
        feet_quats: dict[Side, ArrayLike],
        sole_height_m: float,
        dt_s: float,
        gravity_m_s2: float,
        config: WalkingConfig,
        leg_masses: LegMasses | None = None,
    ) -> None:
        """Standing on ``right`` and ``left`` with the CoM at ``com_m`` (3,); ``feet_quats``
        the soles' orientations then (the footprints' yaws turn them about z);
        ``leg_masses`` the robot's three-mass model (needed by ``config.second_stage``)."""
        self.config = config
        self.dt_s = float(dt_s)
        com = np.asarray(com_m, dtype=np.float64)
        self.com_height_m = float(com[2])
        gains = preview_gains(
            self.dt_s,
            self.com_height_m,
            gravity_m_s2,
            config.preview_s,
            config.q_zmp,
            config.r_jerk,
        )
        self.preview = PreviewController(gains, com[XY])
        n_ref = self.preview.reference_length
        ratio = config.double_support_ratio
        self._zmp_now = ZmpReferenceWindow(self.dt_s, n_ref, ratio)
        self._zmp_ahead = ZmpReferenceWindow(self.dt_s, n_ref, ratio)  # the second stage's
        self.second: SecondStage | None = None
        if config.second_stage and config.generator == "preview":
            if leg_masses is None:
                raise ValueError("PlannerPatternGenerator: second_stage needs leg_masses")
            soles = {
                side: np.array([f.x_m, f.y_m, float(sole_height_m)])
                for side, f in zip(SIDES, (right, left), strict=True)
            }
            self.second = SecondStage(gains, com, soles, leg_masses, gravity_m_s2)
        self.mpc: MpcWalkingGenerator | None = None
        self.gravity_m_s2 = float(gravity_m_s2)
        self.leg_masses = leg_masses
        if config.generator == "mpc":
            mpc_config = config.mpc_sampling(self.dt_s)
            self.mpc = MpcWalkingGenerator(com[XY], self.com_height_m, gravity_m_s2, mpc_config)
        gains_fl = MPC_FEEDBACK_GAINS
        self._feedback = _MpcFeedback(
            StateFeedback(
                config.mpc_feedback_dead_zone_m, config.mpc_feedback_bias_s, dt_s, gains_fl
            ),
            StateFeedback(
                config.mpc_feedback_dead_zone_m_s, config.mpc_feedback_bias_s, dt_s, gains_fl
            ),
        )
        self.queue = FootstepQueue(
            right, left, config.step_period_s, config.window_s, config.queue_length, config.limits
        )
        self.width_m = math.hypot(left.x_m - right.x_m, left.y_m - right.y_m)
        self.sole_height_m = float(sole_height_m)
        centre = np.array([(right.x_m + left.x_m) / 2.0, (right.y_m + left.y_m) / 2.0])
        self.rest_offset_m = com[XY] - centre  # the CoM's offset from the feet at rest
        self._quat0 = {s: np.asarray(q, dtype=np.float64) for s, q in feet_quats.items()}
        self._yaw0 = {"right": right.yaw_rad, "left": left.yaw_rad}
        self._standing = {"right": right, "left": left}
        self._ticks = 0  # k, the control periods since the start: t = k dt
        self._support: list[SupportPoint] = [SupportPoint(0.0, *com[XY])]
        self._first_lift_s: float | None = None
        self._end_s: float | None = None
        self._steps: list[Footprint] = []  # the footprints of this walk's steps
        self._steps_before = 0  # the steps of the walks before this one
        #: Every footprint planned, with the time it was decided (s): the walk's log.
        self.decisions: list[tuple[float, Footprint]] = []
        self._frozen_logged = 0  # the MPC's: steps of this walk logged as decided
        #: Δf (forward, lateral) m: the MPC's next unfrozen step is moved by it (:mod:`.capture`).
        self.capture_offset_m = np.zeros(2)
        #: The swing targets as they froze, by touchdown time (s): the retarget's nominal.
        self._swing_nominal: dict[float, Footprint] = {}
        self._capture_hold_until_s = -math.inf  # no state reset until then (:mod:`.capture`)

    # -- footprints -------------------------------------------------------------------------

    @property
    def t_s(self) -> float:
        """The generator's time t = k dt, s, k the periods stepped (an integer). A running sum
        t += dt drifts from k dt by round-off (~2e-10 s after 5 minutes), and sample i + 1 of
        one period's ZMP reference would then not be sample i of the next
        (:class:`~.preview.ZmpReferenceWindow`)."""
        return self._ticks * self.dt_s

    @property
    def double_support_s(self) -> float:
        """D, s."""
        return self.config.double_support_ratio * self.config.step_period_s

    @property
    def walking(self) -> bool:
        """True from the first weight shift to the end of the last step."""
        if self._first_lift_s is None:
            return False
        started = self.t_s >= self._first_lift_s - self.config.step_period_s
        return started and (self._end_s is None or self.t_s < self._end_s)

    @property
    def idle(self) -> bool:
        """True while no walk is planned or under way (the robot just stands)."""
        over = self._end_s is not None and self.t_s >= self._end_s
        return self._first_lift_s is None or over

    @property
    def steps_taken(self) -> int:
        """The steps completed (touched down) since the robot started, over all walks."""
        return self._steps_before + sum(1 for f in self._steps if f.t_s <= self.t_s)

    def request(
        self, forward_m: float, left_m: float, turn_rad: float, *, mark_time: bool = False
    ) -> None:
        """The step decision's wish for the body's displacement by the next step (0, 0, 0:
        none), in the frame of :meth:`feet_frame`.

        ``mark_time``: while walking, a zero wish is a step in place rather than the end of
        the walk (the site asks for it while the hands are being moved, when the steps
        already planned cover where they are now but not where they are going: closing the
        walk then would freeze the closing step at once, and a new walk starts a preview and
        a step later). It never starts a walk."""
        moving = any(v != 0.0 for v in (forward_m, left_m, turn_rad))
        if self._end_s is not None and self.t_s >= self._end_s:  # the last walk is over
            self._restart()
        if self._first_lift_s is None:
            if not moving:
                return
            self._start(forward_m, left_m, turn_rad)
            if self.mpc is None:
                return
        if self.mpc is not None:
            self._replan(forward_m, left_m, turn_rad, mark_time)
            return
        if self._end_s is not None:  # closing: the last step is planned
            return
        if not self.queue.wants_step(self.t_s):
            return
        if moving or mark_time:
            self._append(forward_m, left_m, turn_rad)
        else:
            self._close()

    def _lateral(self, side: Side, left_m: float) -> float:
        """The swing foot's lateral placement from the support foot for a body shift."""
        sign = 1.0 if side == "left" else -1.0
        return sign * self.width_m + left_m

    def _append(
        self,
        forward_m: float,
        left_m: float,
        turn_rad: float,
        offset_m: np.ndarray | None = None,
    ) -> Footprint:
        """The next footprint for the wish, moved by ``offset_m`` (forward, lateral) m in the
        last footprint's frame (the capture step, :mod:`.capture`) before the step limits
        clip it."""
        side = other(self.queue.last.side)
        forward, lateral = forward_m, self._lateral(side, left_m)
        if offset_m is not None:
            forward, lateral = forward + float(offset_m[0]), lateral + float(offset_m[1])
        foot = self.queue.propose(forward, lateral, turn_rad)
        self._steps.append(foot)
        if self.mpc is None:  # the MPC's footprints are decided when they freeze (_replan)
            self.decisions.append((self.t_s, foot))
            self._support.append(SupportPoint(foot.t_s + self.double_support_s, foot.x_m, foot.y_m))
        return foot

    def _start(self, forward_m: float, left_m: float, turn_rad: float) -> None:
        cfg = self.config
        lead = cfg.preview_s if self.mpc is None else cfg.mpc_start_delay_s
        if self.second is not None:  # stage one runs a preview ahead: two previews
            lead += cfg.preview_s
        first_touchdown = self.t_s + lead + cfg.step_period_s
        lift = first_touchdown - (cfg.step_period_s - self.double_support_s)
        # The first step is taken by the foot on the side of the lateral wish (or the right).
        stepping: Side = "left" if left_m > 0.0 else "right"
        support = self._standing[other(stepping)]
        self.queue = FootstepQueue(
            self._standing["right"],
            self._standing["left"],
            cfg.step_period_s,
            cfg.window_s,
            cfg.queue_length,
            cfg.limits,
        )
        # The queue's last footprint must be the support foot, planted one period before.
        others = self._standing[stepping]
        self.queue.footprints = [
            replace(others, t_s=lift - 2 * cfg.step_period_s),
            replace(support, t_s=lift - self.double_support_s),
        ]
        here = self.preview.zmp_m
        self._support = [
            SupportPoint(self.t_s, *here),
            SupportPoint(lift - cfg.step_period_s, *here),
            SupportPoint(lift, support.x_m, support.y_m),
        ]
        self._first_lift_s = lift
        self._end_s = None
        self._frozen_logged = 0
        self._append(forward_m, left_m, turn_rad)

    def _close(self) -> None:
        """One step that brings the swing foot beside the support foot; then the walk ends."""
        last = self.queue.last
        side = other(last.side)
        foot = self.queue.propose(0.0, self._lateral(side, 0.0), 0.0)
        self._steps.append(foot)
        if self.mpc is None:
            self.decisions.append((self.t_s, foot))
            centre = np.array([(foot.x_m + last.x_m) / 2.0, (foot.y_m + last.y_m) / 2.0])
            c, s = math.cos(foot.yaw_rad), math.sin(foot.yaw_rad)
            offset = np.array([[c, -s], [s, c]]) @ self.rest_offset_m
            end = SupportPoint(foot.t_s + self.double_support_s, *(centre + offset))
            self._support.append(end)
        self._end_s = foot.t_s + self.double_support_s

    def _replan(
        self, forward_m: float, left_m: float, turn_rad: float, mark_time: bool = False
    ) -> None:
        """The online generator's footprints (they may change at any time): those inside
        ``mpc_window_s`` stay; the rest are planned again every period from the wish — the
        next step by it, and the steps after it by the same, up to ``queue_length`` ahead of
        now (the MPC's horizon sees the walk go on) — or, for a zero wish, one closing step
        (before any step has frozen, the walk is called off). The first replanned step is
        moved by the capture step ``capture_offset_m`` (:mod:`.capture`), the later ones
        follow it."""
        cfg = self.config
        horizon = self.t_s + cfg.mpc_window_s
        kept = [f for f in self._steps if f.t_s <= horizon]
        for foot in kept[self._frozen_logged :]:  # newly frozen: decided now
            self.decisions.append((self.t_s, foot))
        self._frozen_logged = len(kept)
        if self._end_s is not None and len(kept) == len(self._steps):
            return  # the closing step is frozen: the walk ends as planned
        moving = any(v != 0.0 for v in (forward_m, left_m, turn_rad)) or mark_time
        standing = self.queue.footprints[: len(self.queue.footprints) - len(self._steps)]
        if not kept and not moving:  # no step has frozen yet: no walk after all
            self._first_lift_s = None
            self._steps = []
            self.queue.footprints = standing
            return
        kept = self._retarget_swing(kept, standing)
        self.queue.footprints = standing + kept
        self._steps = kept
        self._end_s = None
        if not moving:
            self._close()
            return
        ahead = sum(1 for f in kept if f.t_s > self.t_s)
        for k in range(max(cfg.queue_length - ahead, 1)):
            self._append(forward_m, left_m, turn_rad, self.capture_offset_m if k == 0 else None)

    def _retarget_swing(self, kept: list[Footprint], standing: list[Footprint]) -> list[Footprint]:
        """``kept`` with the footprint the swing foot is flying to (if any, and the capture
        step on) moved toward its nominal place (as frozen) plus ``capture_offset_m``, the
        step from the support foot clipped to the limits (:func:`~.footsteps.clip_step`), by
        at most ``mpc_capture_step.swing_retarget_m_s`` · dt (:mod:`.capture`)."""
        cap = self.config.mpc_capture_step
        if not cap.enabled or cap.swing_retarget_m_s <= 0.0:
            return kept
        single = self.config.step_period_s - self.double_support_s
        prints = standing + kept
        for j in range(max(len(standing), 1), len(prints)):
            foot = prints[j]
            if foot.t_s <= self.t_s:
                continue  # landed
            if self.t_s < foot.t_s - single:
                break  # not lifted yet: not the swing foot's target
            support = prints[j - 1]
            nominal = self._swing_nominal.setdefault(foot.t_s, foot)
            forward, left, turn = nominal.relative_to(support)
            step = clip_step(
                forward + float(self.capture_offset_m[0]),
                left + float(self.capture_offset_m[1]),
                turn,
                foot.side,
                self.config.limits,
            )
            goal = footprint_after(support, *step, t_s=foot.t_s)
            delta = np.array([goal.x_m - foot.x_m, goal.y_m - foot.y_m])
            distance = float(np.hypot(*delta))
            reach = cap.swing_retarget_m_s * self.dt_s
            if distance > reach:
                delta *= reach / distance
            if distance > 0.0:
                moved = replace(foot, x_m=foot.x_m + delta[0], y_m=foot.y_m + delta[1])
                LOGGER.debug(
                    "capture step at %.3f s: the %s swing target to (%.3f, %.3f) m",
                    self.t_s,
                    foot.side,
                    moved.x_m,
                    moved.y_m,
                )
                kept = [moved if f is foot else f for f in kept]
            break
        self._swing_nominal = {t: f for t, f in self._swing_nominal.items() if t > self.t_s}
        return kept

    def _restart(self) -> None:
        """Standing again after a walk: the last two footprints are the standing feet."""
        for f in self.queue.footprints[-2:]:
            self._standing[f.side] = f
        self._steps_before += len(self._steps)
        self._first_lift_s = None
        self._end_s = None
        self._steps = []
        self._support = [SupportPoint(self.t_s, *self._support[-1][1:])]

    def feet_frame(self) -> tuple[np.ndarray, float]:
        """The horizontal frame of the last two footprints (planted or planned; with the MPC,
        planted or frozen, the rest being replanned): their centre (x, y) and mean yaw —
        where the walk is heading, steadier than the swaying waist."""
        steps = self._steps
        if self.mpc is not None:
            steps = [f for f in steps if f.t_s <= self.t_s + self.config.mpc_window_s]
        prints = steps[-2:] if len(steps) >= 2 else None
        if prints is None:
            ordered = [self._standing["right"], self._standing["left"]]
            prints = ordered if not steps else [self._standing[other(steps[-1].side)], steps[-1]]
        a, b = prints
        centre = np.array([(a.x_m + b.x_m) / 2.0, (a.y_m + b.y_m) / 2.0])
        yaw = a.yaw_rad + wrap_angle(b.yaw_rad - a.yaw_rad) / 2.0
        return centre, wrap_angle(yaw)

    # -- the references ---------------------------------------------------------------------

    def step(
        self,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        lean_xy_m: ArrayLike | None = None,
    ) -> WalkingReference:
        """Advance one period; the references at the new time. The online generator starts
        its QP from the measured CoM and velocity (x, y; the robot's, less any deliberate
        offset) where they are off its own state by more than the dead zones; the preview
        control runs open loop (the paper's planner mode), and ignores them.

        ``lean_xy_m`` (2,) [m], if given, is the static CoM shift Δc that keeps the robot's
        ZMP at the footprints' reference under the hands' wrenches
        (:func:`.stabilizer.wrench_com_offset`, filtered), held over the horizon. The
        wrenches move the robot's ZMP from the cart-table's by −Δc, so the generator plans
        the cart-table ZMP at p_ref + Δc: the preview tracks the shifted reference, the MPC
        keeps p + (−Δc) in the soles (its known offsets). The returned ``zmp_m`` stays the
        footprints' (where the feet are to feel the ZMP)."""
        lean = np.zeros(2) if lean_xy_m is None else np.asarray(lean_xy_m, dtype=np.float64)
        if lean.shape != (2,) or not np.isfinite(lean).all():
            raise ValueError(f"lean_xy_m must be 2 finite numbers, got {lean_xy_m!r}")
        if self.mpc is not None:
            return self._step_mpc(measured_com_xy, measured_com_vel_xy, lean)
        ref = self._zmp_now.at(self._support, self._ticks)
        if self.second is None:
            com, com_vel, _, _ = self.preview.step(ref + lean)
        else:
            com, com_vel = self._two_stages(ref, lean)
        self._ticks += 1
        feet = {side: self._foot(side) for side in SIDES}
        return WalkingReference(
            np.array([com[0], com[1], self.com_height_m]),
            np.array([com_vel[0], com_vel[1], 0.0]),
            ref[1].copy(),
            feet,
            self.walking,
        )

    def _two_stages(self, zmp_ref: np.ndarray, lean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The paper's two stages (:mod:`.second_stage`): stage one a preview ahead, on the
        reference from t + T (T = N dt, the preview's N samples); its CoM and the feet at
        t + T + dt into the buffer; stage two on p_ref − p_mb over [t, t + T]; the CoM at
        t + dt is c₁ + Δc. Both references are shifted by the ``lean`` (:meth:`step`)."""
        assert self.second is not None
        ahead = self._ticks + self.preview.gains.n_preview
        ref_ahead = self._zmp_ahead.at(self._support, ahead)
        com1, _, acc1, _ = self.preview.step(ref_ahead + lean)
        after = (ahead + 1) * self.dt_s
        soles = {side: self._foot(side, after).position for side in SIDES}
        height = self.com_height_m
        self.second.push(np.array([*com1, height]), np.array([*acc1, 0.0]), soles)
        delta, delta_vel = self.second.correction(zmp_ref + lean)
        com_next = self.second.next[0][XY]
        vel_next = self._stage_one_velocity()
        return com_next + delta, vel_next + delta_vel

    def _stage_one_velocity(self) -> np.ndarray:
        """Stage one's CoM velocity at t + dt, by the central difference in the buffer."""
        assert self.second is not None
        items = self.second.buffer
        return (items[3][0][XY] - items[1][0][XY]) / (2.0 * self.dt_s)

    def _footprints_for_mpc(self) -> list[Footprint]:
        """The footprints in the MPC's convention: the standing pair first (the second
        planted one double support before the first lift-off), then the steps."""
        if self.idle or not self._steps:
            right, left = self._standing["right"], self._standing["left"]
            assert self.mpc is not None
            far = self.t_s + self.mpc.config.n_samples * self.mpc.config.mpc_period_s
            return [replace(right, t_s=far), replace(left, t_s=far + self.dt_s)]
        return list(self.queue.footprints)

    def _measured(
        self, measured: ArrayLike | None, model: np.ndarray, feedback: StateFeedback
    ) -> np.ndarray | None:
        """The model's value moved toward ``measured`` by its excess over the dead zone about
        the slow bias estimate, by :data:`MPC_FEEDBACK_GAINS` along and across the feet's
        heading (:class:`~.mpc.StateFeedback`; None: no measurement,
        or none beyond the dead zone). The bias is held while recovering."""
        recovering = self.t_s < self._feedback.recovery_until_s
        _, heading = self.feet_frame()
        return feedback.reset_value(measured, model, hold_bias=recovering, heading_rad=heading)

    def _step_mpc(
        self,
        measured_com_xy: ArrayLike | None,
        measured_com_vel_xy: ArrayLike | None,
        lean: np.ndarray,
    ) -> WalkingReference:
        """One period of the online generator: the support polygons of the footprints over
        its horizon, one QP from the (measured) state, the state advanced by dt. While the
        measured state resets the generator's (and ``mpc_recovery_s`` after), the ZMP may
        use the soles up to ``mpc_recovery_margin_m`` from their edges. The hands' ``lean``
        enters as a known ZMP offset −lean at every instant (:meth:`step`)."""
        assert self.mpc is not None
        cfg = self.config
        state = self.mpc.state
        feedback = self._feedback
        self.capture_offset_m = self._capture_offset(measured_com_xy, measured_com_vel_xy, state)
        com = self._measured(measured_com_xy, state[0], feedback.position)
        vel = self._measured(measured_com_vel_xy, state[1], feedback.velocity)
        if self.capture_offset_m[1] != 0.0:  # a sideways push: the capture step takes over
            self._capture_hold_until_s = self.t_s + cfg.mpc_capture_step.feedback_hold_s
        if self.t_s <= self._capture_hold_until_s:
            com = vel = None
        if com is not None or vel is not None:
            feedback.recovery_until_s = self.t_s + cfg.mpc_recovery_s
        margin = None
        if self.t_s < feedback.recovery_until_s:
            margin = min(cfg.mpc_recovery_margin_m, cfg.mpc.safety_margin_m)
        horizon = self.mpc.config.n_samples * self.mpc.config.mpc_period_s
        schedule = support_schedule(
            self._footprints_for_mpc(),
            self.t_s,
            cfg.step_period_s,
            cfg.double_support_ratio,
            horizon,
            sole_length_m=cfg.mpc.sole_length_m,
            sole_width_m=cfg.mpc.sole_width_m,
        )
        self.mpc.set_supports(schedule)
        offsets = self._zmp_offsets(lean)
        out: MpcOutput = self.mpc.step(
            self.t_s,
            measured_com_xy=com,
            measured_com_vel_xy=vel,
            safety_margin_m=margin,
            zmp_offsets=offsets,
        )
        self._ticks += 1
        centre, _ = self.mpc.regions_at(self.t_s)
        feet = {side: self._foot(side) for side in SIDES}
        return WalkingReference(
            np.array([out.com_m[0], out.com_m[1], self.com_height_m]),
            np.array([out.com_vel_m_s[0], out.com_vel_m_s[1], 0.0]),
            np.asarray(centre, dtype=np.float64).reshape(-1, 2)[0].copy(),
            feet,
            self.walking,
        )

    def _capture_offset(
        self,
        measured_com_xy: ArrayLike | None,
        measured_com_vel_xy: ArrayLike | None,
        state: np.ndarray,
    ) -> np.ndarray:
        """The capture step Δf (forward, lateral) m for the next replanned footprint
        (:func:`.capture.capture_step_offset`): the measured DCM ξ = c + ċ/ω less the MPC
        state's (before this period's reset), less the feedback's slow biases b_c + b_v/ω,
        in the feet's heading frame. Zero when off or without both measurements."""
        cap = self.config.mpc_capture_step
        if not cap.enabled or measured_com_xy is None or measured_com_vel_xy is None:
            return np.zeros(2)
        omega = math.sqrt(self.gravity_m_s2 / self.com_height_m)
        measured = divergent_component(measured_com_xy, measured_com_vel_xy, omega)
        model = divergent_component(state[0], state[1], omega)
        bias = self._feedback.position.bias + self._feedback.velocity.bias / omega
        _, heading = self.feet_frame()
        return capture_step_offset(measured - model - bias, heading, cap)

    def _zmp_offsets(self, lean: np.ndarray) -> ZmpOffsets | None:
        """The MPC's known ZMP offsets: −``lean`` (the hands' wrenches); None without."""
        if not np.any(lean):
            return None

        def offsets(times_s: np.ndarray, com_m: np.ndarray, acc_m_s2: np.ndarray) -> np.ndarray:
            return np.broadcast_to(-lean, (len(times_s), 2)).copy()

        return offsets

    def _foot(self, side: Side, t_s: float | None = None) -> FootTarget:
        """Where the ``side`` foot is at ``t_s`` (default: now): on its footprint (the last of
        its side planted by t, or where it stands), or swinging to the next one of its side,
        from lift-off (touchdown − single support) on. One pass over the steps, which are in
        time order."""
        t = self.t_s if t_s is None else t_s
        current = self._standing[side]
        target = None
        for f in self._steps:
            if f.side != side:
                continue
            if f.t_s <= t:
                current = f
            else:
                target = f
                break
        if target is not None:
            single = self.config.step_period_s - self.double_support_s
            lift = target.t_s - single
            if t >= lift:
                p, yaw, v, yaw_rate = swing_pose(
                    current, target, t, lift, single, self.config.swing_height_m, self.sole_height_m
                )
                twist = np.array([v[0], v[1], v[2], 0.0, 0.0, yaw_rate])
                return FootTarget(p, self._quat(side, yaw), twist, False)
        p = np.array([current.x_m, current.y_m, self.sole_height_m])
        return FootTarget(p, self._quat(side, current.yaw_rad), np.zeros(6), True)

    def _quat(self, side: Side, yaw_rad: float) -> np.ndarray:
        """The sole's orientation: its standing orientation turned by the footprint's yaw."""
        return quat_multiply(quat_from_yaw(yaw_rad - self._yaw0[side]), self._quat0[side])
