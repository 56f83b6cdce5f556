"""Push recovery and top walking speed of the two pattern generators: the harness that
``tests/benchmarks/bench_push.py`` prints tables of and ``tests/test_push_recovery.py`` holds
to measured limits.

The robot site runs alone, in-process, holding hands with the (follower) collaborator, with
``slave.walking: true`` and the CoM from Kajita's preview control (``preview``, the paper's
planner mode, open loop) or from the online MPC (``mpc``), both with the same balance
stabilizer. The step decision is replaced by a scripted wish, as in
``tests/test_slave_site.py``.

Push. A horizontal force on the ``WAIST`` body (the free-floating root, the pelvis: no task,
no collaborator and no other code writes its ``xfrc_applied``; MuJoCo applies it at the
body's centre of mass), held for ``PUSH_DURATION_S``, forward (+x) or to the left (+y):

- ``walking``: the robot walks 0.1 m steps (P = 0.8 s) and the push is centred on the middle
  of the single support of its ``PUSH_SWING``-th step (the swing foot's lift-off + S/2);
- ``standing``: walking on, no wish; the push starts at ``STANDING_PUSH_S``.

The robot survives a push when it has not fallen (``site.fell``) ``SURVIVE_AFTER_S`` after the
push ended. The largest push survived is found by bisection on the force between 0 and an
upper bound (:func:`largest_push`); the force and the impulse (force × duration) are its
measures.

Speed. The robot walks ``SPEED_STEPS`` steps of each length with each step period (preview:
the paper's 0.8 s; mpc: also the shorter ones), then stops; a walk counts when the robot did
not fall, the ZMP measured at the ankles stayed at least 1 cm inside the support polygon and
the feet under 1° throughout, until ``SETTLE_AFTER_WALK_S`` after the walk ended. Its measures
are the nominal speed (wished length / period) and the waist's measured speed between the
touchdowns of steps ``SPEED_FROM_STEP`` and ``SPEED_TO_STEP`` (its stride: that speed × the
period); the best is the fastest measured speed of a walk that counts. (Both generators read
the wish as each step's displacement; the measured speed is the one that counts.)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sides.slave.config import CONFIG, SlaveSiteConfig
from sides.slave.controller import StepRule
from sides.slave.site import SlaveHrp2
from sides.slave.soles import foot_tilt_rad
from sides.slave.walking import MpcGenerator, WalkingConfig, decide_step
from tests.conftest import site_context
from tests.support.robot_site import (
    FOOT_TILT_MAX_RAD,
    STEP_NS,
    STEP_S,
    ZMP_MARGIN_MIN_M,
    Generator,
    walking_of,
    walking_scenario,
)

Direction = Literal["x", "y"]
Condition = Literal["walking", "standing"]

DIRECTIONS: tuple[Direction, ...] = ("x", "y")
CONDITIONS: tuple[Condition, ...] = ("walking", "standing")
AXIS: dict[Direction, int] = {"x": 0, "y": 1}

PUSH_BODY = "WAIST"
"""The pushed body: the pelvis, the free-floating root."""
PUSH_DURATION_S = 0.1
"""How long a push lasts, s (a whole number of ``STEP_S``)."""
PUSH_STEPS = round(PUSH_DURATION_S / STEP_S)
WISH_FROM_S = 0.5
"""The scripted wish starts here, s (as in tests/test_slave_site.py)."""
PUSH_WISH_M = 0.1
"""The stride while the robot is pushed walking, m (the wish: :meth:`Variant.wish`)."""
PUSH_SWING = 3
"""Walking, the push is in the single support of this step (1 = the first)."""
STANDING_PUSH_S = 2.0
"""Standing, the push starts here, s."""
SURVIVE_AFTER_S = 3.0
"""A push is survived when the robot stands (or walks) this long after it, s."""
DEFAULT_UPPER_N = 600.0
"""The bisection's default upper bound on the force, N."""
DEFAULT_ITERATIONS = 6
"""Bisection steps by default (the force to within upper / 2⁶)."""
MAX_PUSH_RUN_S = 12.0
"""A push run gives up (as no push happened) if the push has not come by then, s."""

MPC_LOGGER = "sides.slave.walking.mpc"
"""The online generator's logger (it warns of every streak of infeasible QPs)."""

PAPER_STEP_PERIOD_S = 0.8
"""The paper's step period (the preview's only one here), s."""
MPC_STEP_PERIODS_S = (0.8, 0.6, 0.5, 0.4)
"""The step periods tried with the MPC, s."""
STEP_LENGTHS_M = (0.1, 0.15, 0.2, 0.25)
"""The step lengths tried, m (0.25 m is the step limit, StepLimits.max_forward_m)."""
SPEED_STEPS = 8
"""The wish stops after this many steps (the queue and the closing step add a few)."""
SPEED_FROM_STEP = 2
"""The measured speed is taken from this step's touchdown…"""
SPEED_TO_STEP = 7
"""…to this one's, steps."""
SPEED_STEPS_MEASURED = (SPEED_FROM_STEP, SPEED_TO_STEP)
SETTLE_AFTER_WALK_S = 3.0
"""A speed run ends this long after the walk did, s: a walk the robot does not stand after
does not count. (With 1 s, an MPC walk of 0.2 m strides every 0.5 s was not seen to fall:
it stopped with the collaborator pushing on the hands, the ZMP at the toes, and tipped over
forward 2.3 s after its last step.)"""
MAX_SPEED_RUN_S = 30.0
"""…or at this time at the latest, s."""


@dataclass(frozen=True)
class Variant:
    """Settings of the online generator changed for a diagnosis (None: the product's)."""

    dead_zone_m: float | None = None
    dead_zone_m_s: float | None = None
    safety_margin_m: float | None = None
    wish_per_stride: float | None = None
    recovery_margin_m: float | None = None
    recovery_s: float | None = None
    bias_s: float | None = None
    fallback_margin_m: float | None = None
    capture_lateral_gain: float | None = None

    def wish(self, generator: Generator, stride_m: float) -> float:
        """The scripted forward wish that makes strides of ``stride_m`` with ``generator``."""
        if generator == "preview":
            return stride_m
        scale = MPC_WISH_PER_STRIDE if self.wish_per_stride is None else self.wish_per_stride
        return scale * stride_m

    def walking(self, step_period_s: float) -> WalkingConfig:
        """The site's walking configuration with these changes and ``step_period_s``."""
        mpc: dict[str, object] = {
            key: value
            for key, value in (
                ("safety_margin_m", self.safety_margin_m),
                ("fallback_margin_m", self.fallback_margin_m),
            )
            if value is not None
        }
        online: dict[str, object] = {
            key: value
            for key, value in (
                ("feedback_dead_zone_m", self.dead_zone_m),
                ("feedback_dead_zone_m_s", self.dead_zone_m_s),
                ("recovery_margin_m", self.recovery_margin_m),
                ("recovery_s", self.recovery_s),
                ("feedback_bias_s", self.bias_s),
            )
            if value is not None
        }
        base = CONFIG.walking.mpc
        if self.capture_lateral_gain is not None:
            online["capture_step"] = base.capture_step.model_copy(
                update={"lateral_gain": self.capture_lateral_gain}
            )
        if mpc:
            online["qp"] = base.qp.model_copy(update=mpc)
        update: dict[str, object] = {"step_period_s": step_period_s}
        if online:
            update["mpc"] = base.model_copy(update=online)
        return CONFIG.walking.model_copy(update=update)

    def label(self) -> str:
        """The changes, for the tables ("product": none)."""
        changed = [f"{k}={v}" for k, v in vars(self).items() if v is not None]
        return ", ".join(changed) or "product"


MPC_WISH_PER_STRIDE = 1.0
"""The online generator's wish for a stride s. The planner now replans the MPC's footprints
beyond ``mpc.window_s`` every period with each step = the wish (``MpcGenerator._replan``), as the
planner mode reads it: the same wish for both (measured strides in the speed table). (It was
1.5 when the planner read the wish as the body's displacement from the frozen feet.)"""
PRODUCT = Variant()
"""The product's settings."""
OPEN_LOOP_DEAD_ZONE = 1e3
"""A dead zone no measurement leaves: the online generator runs open loop, m and m/s."""
DIAGNOSIS_MARGIN_M = 0.02
"""A smaller safety margin than the product's 4.5 cm, m."""
VARIANTS: dict[str, Variant] = {
    "product": PRODUCT,
    "open-loop": Variant(dead_zone_m=OPEN_LOOP_DEAD_ZONE, dead_zone_m_s=OPEN_LOOP_DEAD_ZONE),
    "margin-2cm": Variant(safety_margin_m=DIAGNOSIS_MARGIN_M),
    "raw-wish": Variant(wish_per_stride=1.0),
    "fixed-footprints": Variant(capture_lateral_gain=0.0),
}
"""The online generator's settings the benchmark can run with (``--variant``)."""


def make_site(
    generator: Generator,
    step_period_s: float = PAPER_STEP_PERIOD_S,
    variant: Variant = PRODUCT,
    step_rule: StepRule = decide_step,
) -> SlaveHrp2:
    """A walking robot site with ``generator``, the step period ``step_period_s``, the
    online generator's settings of ``variant`` and the steps decided by ``step_rule``."""
    walking = variant.walking(step_period_s)
    config: SlaveSiteConfig = CONFIG.model_copy(update={"walking": walking})
    ctx = site_context("slave", walking_scenario(generator))
    ctx.log.setLevel(logging.CRITICAL)  # a fall is an expected outcome here
    logging.getLogger(MPC_LOGGER).setLevel(logging.ERROR)  # counted: infeasible_qps()
    return SlaveHrp2(ctx, config=config, step_rule=step_rule)


Wish = Callable[[float, SlaveHrp2], tuple[float, float, float]]
"""The scripted step wish at time t (s) of the site."""


class ScriptedWish:
    """A step rule (the site's ``step_rule``) that wishes ``wish(t_s, site)``: set
    :attr:`site` once the site is built and :attr:`t_s` before each step."""

    def __init__(self, wish: Wish) -> None:
        self.wish = wish
        self.t_s = 0.0
        self.site: SlaveHrp2 | None = None

    def __call__(self, *_args: object, **_kwargs: object) -> tuple[float, float, float]:
        assert self.site is not None, "ScriptedWish.site is set after the site is built"
        return self.wish(self.t_s, self.site)


def scripted_site(
    wish: Wish,
    generator: Generator,
    step_period_s: float = PAPER_STEP_PERIOD_S,
    variant: Variant = PRODUCT,
) -> tuple[SlaveHrp2, ScriptedWish]:
    """A walking robot site (:func:`make_site`) whose steps ``wish`` scripts."""
    rule = ScriptedWish(wish)
    site = make_site(generator, step_period_s, variant, step_rule=rule)
    rule.site = site
    return site, rule


def step_site(site: SlaveHrp2, k: int) -> None:
    """The ``k``-th communication step of the site (its outbox emptied)."""
    site.step(k * STEP_NS, STEP_NS, [])
    site.ctx.outbox.take()


def infeasible_qps(site: SlaveHrp2) -> int:
    """The MPC's infeasible QPs so far (0 with the preview control)."""
    walker = walking_of(site).walker
    return walker.mpc.infeasible_count if isinstance(walker, MpcGenerator) else 0


# -- pushes ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PushOutcome:
    """One push run: survived, when the push started (s), the MPC's infeasible QPs."""

    survived: bool
    push_s: float
    infeasible: int


def _swings_started(site: SlaveHrp2, lifted: set[str], count: list[int]) -> None:
    """Counts the lift-offs of the feet (``count[0]``), ``lifted`` the feet in the air."""
    ref = walking_of(site).walk_ref
    if ref is None:
        return
    for side, foot in ref.feet.items():
        if not foot.in_contact and side not in lifted:
            lifted.add(side)
            count[0] += 1
        elif foot.in_contact:
            lifted.discard(side)


def run_push(
    generator: Generator,
    direction: Direction,
    force_n: float,
    condition: Condition,
    variant: Variant = PRODUCT,
) -> PushOutcome:
    """Push the robot with ``force_n`` along ``direction`` (module docstring)."""
    forward = variant.wish(generator, PUSH_WISH_M)

    def wish(t: float, _site: SlaveHrp2) -> tuple[float, float, float]:
        walking = condition == "walking" and t >= WISH_FROM_S
        return (forward, 0.0, 0.0) if walking else (0.0, 0.0, 0.0)

    site, rule = scripted_site(wish, generator, variant=variant)
    body = site.model.body(PUSH_BODY).id
    single_s = (1.0 - site.config.walking.double_support_ratio) * site.config.walking.step_period_s

    push_at: float | None = STANDING_PUSH_S if condition == "standing" else None
    lifted: set[str] = set()
    swings = [0]
    lift_s = 0.0
    pushing_left = 0
    force = np.zeros(3)
    force[AXIS[direction]] = force_n
    for k in range(round(MAX_PUSH_RUN_S / STEP_S) + round(SURVIVE_AFTER_S / STEP_S)):
        t = k * STEP_S
        rule.t_s = t
        if push_at is None and swings[0] >= PUSH_SWING:
            push_at = lift_s + (single_s - PUSH_DURATION_S) / 2.0
        if push_at is not None and pushing_left == 0 and t >= push_at and t < push_at + STEP_S:
            pushing_left = PUSH_STEPS
            push_at = t
        # Re-applied every step (nobody else writes this body's xfrc_applied; MuJoCo
        # keeps it between physics steps): the force stays for the whole push.
        site.sim.xfrc_applied[body, :3] = force if pushing_left > 0 else 0.0
        step_site(site, k)
        pushing_left = max(pushing_left - 1, 0)
        before = swings[0]
        _swings_started(site, lifted, swings)
        if swings[0] > before and swings[0] == PUSH_SWING:
            lift_s = t + STEP_S
        if site.fell:
            break
        if push_at is not None and t >= push_at + PUSH_DURATION_S + SURVIVE_AFTER_S:
            break
        if push_at is None and t > MAX_PUSH_RUN_S:
            raise RuntimeError(f"no push by {MAX_PUSH_RUN_S} s ({generator}, {condition})")
    return PushOutcome(not site.fell, float(push_at or 0.0), infeasible_qps(site))


@dataclass(frozen=True)
class LargestPush:
    """The largest push survived (N), the smallest one that was not (N; inf: none), and the
    infeasible QPs in the run of the largest survived."""

    survived_n: float
    failed_n: float
    infeasible: int

    @property
    def impulse_n_s(self) -> float:
        """The impulse of the largest push survived, N·s."""
        return self.survived_n * PUSH_DURATION_S


def largest_push(
    generator: Generator,
    direction: Direction,
    condition: Condition,
    upper_n: float = DEFAULT_UPPER_N,
    iterations: int = DEFAULT_ITERATIONS,
    variant: Variant = PRODUCT,
) -> LargestPush:
    """Bisection on the force between 0 and ``upper_n`` (module docstring)."""
    top = run_push(generator, direction, upper_n, condition, variant)
    if top.survived:
        return LargestPush(upper_n, float("inf"), top.infeasible)
    low, high, unpushed = 0.0, upper_n, run_push(generator, direction, 0.0, condition, variant)
    if not unpushed.survived:
        return LargestPush(0.0, 0.0, unpushed.infeasible)
    best = unpushed.infeasible
    for _ in range(iterations):
        middle = (low + high) / 2.0
        outcome = run_push(generator, direction, middle, condition, variant)
        if outcome.survived:
            low, best = middle, outcome.infeasible
        else:
            high = middle
    return LargestPush(low, high, best)


# -- speed -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WalkOutcome:
    """One walk: fell, the least ZMP margin (m), the largest foot tilt (rad), the waist's
    measured speed (m/s; nan if it did not get that far), the MPC's infeasible QPs."""

    fell: bool
    margin_m: float
    tilt_rad: float
    waist_speed_m_s: float
    infeasible: int

    @property
    def counts(self) -> bool:
        """Within the balance bounds: no fall, ZMP margin ≥ 1 cm, feet under 1°."""
        return (
            not self.fell
            and self.margin_m >= ZMP_MARGIN_MIN_M
            and self.tilt_rad < FOOT_TILT_MAX_RAD
        )


def run_walk(
    generator: Generator, step_period_s: float, length_m: float, variant: Variant = PRODUCT
) -> WalkOutcome:
    """Walk ``SPEED_STEPS`` steps of ``length_m`` every ``step_period_s``, then stop."""
    forward = variant.wish(generator, length_m)

    def wish(t: float, s: SlaveHrp2) -> tuple[float, float, float]:
        going = t >= WISH_FROM_S and walking_of(s).walker.steps_taken < SPEED_STEPS
        return (forward, 0.0, 0.0) if going else (0.0, 0.0, 0.0)

    site, rule = scripted_site(wish, generator, step_period_s, variant)
    walker = walking_of(site).walker

    margin, tilt = np.inf, 0.0
    marks: dict[int, tuple[float, float]] = {}
    ended_s: float | None = None
    waist = site.robot.waist_site_id
    for k in range(round(MAX_SPEED_RUN_S / STEP_S)):
        t = k * STEP_S
        rule.t_s = t
        step_site(site, k)
        if site.fell:
            break
        margin = min(margin, site.zmp_margin_m)
        tilt = max(tilt, *(foot_tilt_rad(site.robot, site.sim, f) for f in ("right", "left")))
        n = walker.steps_taken
        if n in SPEED_STEPS_MEASURED and n not in marks:
            marks[n] = (t + STEP_S, float(site.sim.site_xpos[waist][0]))
        if ended_s is None and walker.steps_taken > 0 and walker.idle:
            ended_s = t
        if ended_s is not None and t >= ended_s + SETTLE_AFTER_WALK_S:
            break
    speed = float("nan")
    if len(marks) == len(SPEED_STEPS_MEASURED):
        (t0, x0), (t1, x1) = marks[SPEED_FROM_STEP], marks[SPEED_TO_STEP]
        speed = (x1 - x0) / (t1 - t0)
    return WalkOutcome(site.fell, float(margin), float(tilt), speed, infeasible_qps(site))


def speed_grid(generator: Generator, mpc_periods: Sequence[float]) -> tuple[float, ...]:
    """The step periods tried with ``generator`` (s)."""
    return (PAPER_STEP_PERIOD_S,) if generator == "preview" else tuple(mpc_periods)


def best_speed(
    generator: Generator,
    lengths: Sequence[float] = STEP_LENGTHS_M,
    periods: Sequence[float] = MPC_STEP_PERIODS_S,
    report: Callable[[float, float, WalkOutcome], None] | None = None,
    variant: Variant = PRODUCT,
) -> float:
    """The fastest measured waist speed (m/s) of a walk within the bounds (0: none)."""
    best = 0.0
    for period in speed_grid(generator, periods):
        for length in lengths:
            outcome = run_walk(generator, period, length, variant)
            if report is not None:
                report(period, length, outcome)
            if outcome.counts:
                best = max(best, outcome.waist_speed_m_s)
    return best
