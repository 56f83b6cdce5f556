"""The online pattern generator: an MPC of the cart-table on replanned footprints.

The paper's conclusion names it as future work. Each control period (:mod:`.step_plan` for
the footprints' timing):

- the footprints planted within ``window_s`` (0.8 s) stay; the rest are planned again from
  the step decision's wish — the next step by it, the steps after it by the same, up to
  ``queue_length`` ahead (the MPC's horizon sees the walk go on) — or, for no wish, one
  closing step (before any step has frozen, the walk is called off);
- the measured CoM and velocity reset the MPC's state where they are off it beyond dead
  zones about a slow bias estimate (:class:`StateFeedback`): along the feet's heading
  only — laterally the generator runs open loop, because with the footprints fixed a
  sideways-pushed state cannot be captured on the planned feet within the model's soles;
- after a push, the capture step (:mod:`.capture`) moves the next replanned footprint, and
  the frozen one the swing foot is flying to, by the measured DCM error;
- one QP (:mod:`.mpc`) on the support polygons of the footprints over its horizon
  (:func:`~.support.support_schedule`) gives the CoM; while the state is being reset, and
  ``recovery_s`` after, the ZMP may use the soles up to ``recovery_margin_m`` from their
  edges.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from sides.slave.walking.capture import capture_step_offset, divergent_component
from sides.slave.walking.config import WalkingConfig
from sides.slave.walking.footsteps import (
    SIDES,
    Footprint,
    Side,
    clip_step,
    footprint_after,
)
from sides.slave.walking.generator import WalkingReference, checked_lean
from sides.slave.walking.mpc import CartTableMpc
from sides.slave.walking.mpc_model import MpcOutput
from sides.slave.walking.state_feedback import StateFeedback
from sides.slave.walking.step_plan import PlannedWalk, StepPlan
from sides.slave.walking.support import support_schedule

LOGGER = logging.getLogger(__name__)

XY = slice(0, 2)
FEEDBACK_GAINS: tuple[float, float] = (1.0, 0.0)
"""The shares (along the feet's heading, across it) of the measured CoM's excess beyond the
dead zones that reset the state: all along, none across (module docstring; why none across:
docs/walking-experiments.md#4-lateral-gain-of-the-mpc-state-feedback-walkingmpc_feedback_lateral_gain)."""


@dataclass
class _Feedback:
    """The feedback from the measured CoM (position, velocity) and until when (s) it keeps
    the recovery margin."""

    position: StateFeedback
    velocity: StateFeedback
    recovery_until_s: float = -math.inf


class MpcGenerator(PlannedWalk):
    """Replanned footprints → the MPC's CoM and the feet, one period at a time (module)."""

    def __init__(
        self,
        right: Footprint,
        left: Footprint,
        com_m: ArrayLike,
        feet_quats: Mapping[Side, ArrayLike],
        sole_height_m: float,
        dt_s: float,
        gravity_m_s2: float,
        config: WalkingConfig,
    ) -> None:
        """Standing on ``right`` and ``left`` with the CoM at ``com_m`` (3,); ``feet_quats``
        the soles' orientations then."""
        self.config = config
        settings = config.mpc
        self.plan = StepPlan(
            right, left, feet_quats, sole_height_m, dt_s, config, settings.window_s
        )
        com = np.asarray(com_m, dtype=np.float64)
        self.com_height_m = float(com[2])
        self.gravity_m_s2 = float(gravity_m_s2)
        qp = settings.sampling(config.step_period_s, self.dt_s)
        self.mpc = CartTableMpc(com[XY], self.com_height_m, gravity_m_s2, qp)
        self._feedback = _Feedback(
            StateFeedback(
                settings.feedback_dead_zone_m, settings.feedback_bias_s, dt_s, FEEDBACK_GAINS
            ),
            StateFeedback(
                settings.feedback_dead_zone_m_s, settings.feedback_bias_s, dt_s, FEEDBACK_GAINS
            ),
        )
        self._frozen_logged = 0  # steps of this walk logged as decided
        #: Δf (forward, lateral) m: the next unfrozen step is moved by it (:mod:`.capture`).
        self.capture_offset_m = np.zeros(2)
        #: The swing targets as they froze, by touchdown time (s): the retarget's nominal.
        self._swing_nominal: dict[float, Footprint] = {}
        self._capture_hold_until_s = -math.inf  # no state reset until then (:mod:`.capture`)

    @property
    def dt_s(self) -> float:
        """The control period, s (the step plan's)."""
        return self.plan.dt_s

    # -- the pattern generator's face ---------------------------------------------------------

    def feet_frame(self) -> tuple[np.ndarray, float]:
        """The frame of the last two footprints planted or frozen (the rest is replanned);
        :attr:`decisions` holds the footprints as they froze."""
        horizon = self.plan.t_s + self.config.mpc.window_s
        return self.plan.feet_frame([f for f in self.plan.steps if f.t_s <= horizon])

    def request(
        self, forward_m: float, left_m: float, turn_rad: float, *, mark_time: bool = False
    ) -> None:
        """The step decision's wish (:meth:`.generator.PatternGenerator.request`): a walk
        starts with a wish while standing; every period the unfrozen footprints are replanned
        from it (module docstring)."""
        plan = self.plan
        moving = any(v != 0.0 for v in (forward_m, left_m, turn_rad))
        if plan.over:
            plan.restart()
        if plan.first_lift_s is None:
            if not moving:
                return
            plan.start(self.config.mpc.start_delay_s, left_m)
            self._frozen_logged = 0
            plan.append(forward_m, left_m, turn_rad)
        self._replan(forward_m, left_m, turn_rad, mark_time)

    # -- footprints ---------------------------------------------------------------------------

    def _replan(self, forward_m: float, left_m: float, turn_rad: float, mark_time: bool) -> None:
        """The footprints within ``window_s`` stay, the rest are planned again (module
        docstring); the first replanned step is moved by ``capture_offset_m``, the later ones
        follow it. Footprints are logged as decided when they freeze."""
        plan, cfg = self.plan, self.config
        horizon = plan.t_s + cfg.mpc.window_s
        kept = [f for f in plan.steps if f.t_s <= horizon]
        for foot in kept[self._frozen_logged :]:  # newly frozen: decided now
            plan.decisions.append((plan.t_s, foot))
        self._frozen_logged = len(kept)
        if plan.end_s is not None and len(kept) == len(plan.steps):
            return  # the closing step is frozen: the walk ends as planned
        moving = any(v != 0.0 for v in (forward_m, left_m, turn_rad)) or mark_time
        standing = plan.queue.footprints[: len(plan.queue.footprints) - len(plan.steps)]
        if not kept and not moving:  # no step has frozen yet: no walk after all
            plan.call_off()
            plan.queue.footprints = standing
            return
        kept = self._retarget_swing(kept, standing)
        plan.queue.footprints = standing + kept
        plan.steps = kept
        plan.end_s = None
        if not moving:
            plan.close()
            return
        ahead = sum(1 for f in kept if f.t_s > plan.t_s)
        for k in range(max(cfg.queue_length - ahead, 1)):
            plan.append(forward_m, left_m, turn_rad, self.capture_offset_m if k == 0 else None)

    def _retarget_swing(self, kept: list[Footprint], standing: list[Footprint]) -> list[Footprint]:
        """``kept`` with the footprint the swing foot is flying to (if any, and the capture
        step on) moved toward its nominal place (as frozen) plus ``capture_offset_m``, the
        step from the support foot clipped to the limits (:func:`~.footsteps.clip_step`), by
        at most ``capture_step.swing_retarget_m_s`` · dt (:mod:`.capture`)."""
        plan = self.plan
        cap = self.config.mpc.capture_step
        if not cap.enabled or cap.swing_retarget_m_s <= 0.0:
            return kept
        single = self.config.step_period_s - plan.double_support_s
        prints = standing + kept
        for j in range(max(len(standing), 1), len(prints)):
            foot = prints[j]
            if foot.t_s <= plan.t_s:
                continue  # landed
            if plan.t_s < foot.t_s - single:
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
                    plan.t_s,
                    foot.side,
                    moved.x_m,
                    moved.y_m,
                )
                kept = [moved if f is foot else f for f in kept]
            break
        self._swing_nominal = {t: f for t, f in self._swing_nominal.items() if t > plan.t_s}
        return kept

    def _footprints_for_mpc(self) -> list[Footprint]:
        """The footprints in the MPC's convention: the standing pair first (the second
        planted one double support before the first lift-off), then the steps."""
        plan = self.plan
        if plan.idle or not plan.steps:
            right, left = plan.standing["right"], plan.standing["left"]
            far = plan.t_s + self.mpc.config.n_samples * self.mpc.config.mpc_period_s
            return [replace(right, t_s=far), replace(left, t_s=far + self.dt_s)]
        return list(plan.queue.footprints)

    # -- the references -----------------------------------------------------------------------

    def step(
        self,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        lean_xy_m: ArrayLike | None = None,
    ) -> WalkingReference:
        """Advance one period; the references at the new time. The QP starts from the
        measured CoM and velocity (x, y; the robot's, less any deliberate offset) where they
        are off its own state by more than the dead zones.

        ``lean_xy_m`` (2,) [m], if given, is the static CoM shift Δc that keeps the robot's
        ZMP at the footprints' reference under the hands' wrenches
        (:func:`.stabilizer.wrench_com_offset`, filtered), held over the horizon: the
        wrenches move the robot's ZMP from the cart-table's by −Δc, so the MPC keeps
        p + (−Δc) in the soles (a known ZMP offset at every instant). The returned ``zmp_m``
        is the centre of the feet in force."""
        lean = checked_lean(lean_xy_m)
        plan, cfg = self.plan, self.config.mpc
        state = self.mpc.state
        feedback = self._feedback
        _, heading = self.feet_frame()  # the frame of the feedback and of the capture step
        self.capture_offset_m = self._capture_offset(
            measured_com_xy, measured_com_vel_xy, state, heading
        )
        com = self._measured(measured_com_xy, state[0], feedback.position, heading)
        vel = self._measured(measured_com_vel_xy, state[1], feedback.velocity, heading)
        if self.capture_offset_m[1] != 0.0:  # a sideways push: the capture step takes over
            self._capture_hold_until_s = plan.t_s + cfg.capture_step.feedback_hold_s
        if plan.t_s <= self._capture_hold_until_s:
            com = vel = None
        if com is not None or vel is not None:
            feedback.recovery_until_s = plan.t_s + cfg.recovery_s
        margin = None
        if plan.t_s < feedback.recovery_until_s:
            margin = min(cfg.recovery_margin_m, cfg.qp.safety_margin_m)
        horizon = self.mpc.config.n_samples * self.mpc.config.mpc_period_s
        schedule = support_schedule(
            self._footprints_for_mpc(),
            plan.t_s,
            self.config.step_period_s,
            self.config.double_support_ratio,
            horizon,
            sole_length_m=cfg.qp.sole_length_m,
            sole_width_m=cfg.qp.sole_width_m,
        )
        self.mpc.set_supports(schedule)
        out: MpcOutput = self.mpc.step(
            plan.t_s,
            measured_com_xy=com,
            measured_com_vel_xy=vel,
            safety_margin_m=margin,
            zmp_offsets=self._zmp_offsets(lean),
        )
        plan.advance()
        feet = {side: plan.foot(side) for side in SIDES}
        return WalkingReference(
            np.array([out.com_m[0], out.com_m[1], self.com_height_m]),
            np.array([out.com_vel_m_s[0], out.com_vel_m_s[1], 0.0]),
            self.mpc.centre_at(plan.t_s),
            feet,
            plan.walking,
        )

    def _measured(
        self,
        measured: ArrayLike | None,
        model: np.ndarray,
        feedback: StateFeedback,
        heading_rad: float,
    ) -> np.ndarray | None:
        """The model's value moved toward ``measured`` by its excess over the dead zone about
        the slow bias estimate, by :data:`FEEDBACK_GAINS` along and across the feet's heading
        ``heading_rad`` (:meth:`feet_frame`; :class:`StateFeedback`; None: no measurement, or
        none beyond the dead zone). The bias is held while recovering."""
        recovering = self.plan.t_s < self._feedback.recovery_until_s
        return feedback.reset_value(measured, model, hold_bias=recovering, heading_rad=heading_rad)

    def _capture_offset(
        self,
        measured_com_xy: ArrayLike | None,
        measured_com_vel_xy: ArrayLike | None,
        state: np.ndarray,
        heading_rad: float,
    ) -> np.ndarray:
        """The capture step Δf (forward, lateral) m for the next replanned footprint
        (:func:`.capture.capture_step_offset`): the measured DCM ξ = c + ċ/ω less the MPC
        state's (before this period's reset), less the feedback's slow biases b_c + b_v/ω,
        in the feet's heading frame ``heading_rad`` (:meth:`feet_frame`). Zero when off or
        without both measurements."""
        cap = self.config.mpc.capture_step
        if not cap.enabled or measured_com_xy is None or measured_com_vel_xy is None:
            return np.zeros(2)
        omega = math.sqrt(self.gravity_m_s2 / self.com_height_m)
        measured = divergent_component(measured_com_xy, measured_com_vel_xy, omega)
        model = divergent_component(state[0], state[1], omega)
        bias = self._feedback.position.bias + self._feedback.velocity.bias / omega
        return capture_step_offset(measured - model - bias, heading_rad, cap)

    @staticmethod
    def _zmp_offsets(lean: np.ndarray) -> np.ndarray | None:
        """The MPC's known ZMP offset: −``lean`` (the hands' wrenches), the same at every
        instant (a constant Δ: :meth:`.mpc.CartTableMpc.step` then predicts no CoM for it);
        None without."""
        if not lean.any():
            return None
        return -lean
