"""The geometric base placement of Fig. 4 checked against the MJCF model's Jacobians.

Paper Sec. IV: "The base is repositioned so as to always maximize the minimum
manipulability of the two end-effectors", and the geometric solution of Fig. 4 places it
from the circle model (both handles on circles of radius r_opt around the shoulders, the
first joints at equal angles). ``sides/master/base_placement.py`` implements that formula
from d_P, n_P and r_opt alone; here it is judged by what it is meant to achieve, measured
on the device model ``sides/master/model/mhi.xml``:

    W(pose) = min(w_right, w_left),   w = translational_manipulability(handle_jacobian)

at the postures :func:`solve_ik` finds with the base joints at ``pose`` (Yoshikawa's
measure of the 3×7 translational Jacobian, see ``kinematics.translational_manipulability``
for why the translational part). The formula's pose must score within 1 % of the best
pose a brute-force search finds: a grid over (x, y, yaw) around it plus Nelder–Mead
refinements from the best grid nodes.

``workspace_contains`` decides reachability in :func:`min_manipulability`: it is the
analytic reach read from the model (the stage range, the radius range, and an elbow
branch within the j1/j2 limits). Unreachable scores 0. Where it says reachable, the IK
(position only, from several starts: :func:`arm_posture`) must converge. If it does not,
the two descriptions of the reach (``workspace.py``'s and the IK's) disagree, and the
helper fails loudly rather than scoring 0: a silent 0 would weaken the brute force, or
make the geometric pose look worse than it is.

For this model the circle model is exact: w_t = l1·l2·|sin q2| depends on the radius
alone. So W can never exceed the single-arm optimum w(r_opt), at any base pose, and
a nominal geometric pose must reach that bound (checked too, which covers poses outside
the search grid as well). The negative controls show that the search itself would catch
a wrong formula.

Run times measured on 2 cores: 20 pairs take about 4 s and all 200 (``--full``) about 40 s
(about 1,450 poses scored per pair).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, replace

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize

from sides.master.base_placement import (
    BasePlacement,
    PlacementGeometry,
    geometry_of,
    optimal_base_pose,
)
from sides.master.device import ARMS, Arm, MhiModel, default_mhi
from sides.master.ik import IkResult, solve_ik
from sides.master.kinematics import (
    handle_jacobian,
    handle_pose,
    translational_manipulability,
    update_kinematics,
)
from sides.master.workspace import (
    radial_manipulability,
    shoulder_pose_world,
    workspace_contains,
)

SEED = 20240611
FAST_PAIRS = 20  # the default suite
FULL_PAIRS = 200  # the full check, with --full
REL_TOL = 0.01  # the geometric solution within 1 % of the brute force's best
MIRROR_Q1_TOL_RAD = 1e-3  # q1_right = −q1_left at the geometric solution
MIRROR_POSITION_TOL_M = 1e-12  # the left shoulder site mirrors the right one (base frame)
MIRROR_FK_TOL_M = 1e-9  # the left grip mirrors the right one at mirrored joint values

# Random pairs "inside the workspace": a random base pose, then for each arm a handle
# uniformly over the reachable annulus × stage height, SAMPLE_MARGIN_M inside every edge.
BASE_SPAN_M = 2.0  # base x, y uniform in ±this (the world is translation invariant)
SAMPLE_MARGIN_M = 0.02
MIRROR_SAMPLES = 20  # random postures for the mirror check of the model

# Brute force: GRID_POINTS³ nodes spanning ±GRID_HALF_SPAN_* around the geometric pose.
# An even count keeps the geometric pose itself off the grid, so the search has to find
# the optimum on its own. Then Nelder–Mead from the REFINE_STARTS best nodes, its first
# simplex half a grid spacing wide. The best value over every evaluation counts.
GRID_HALF_SPAN_M = 0.3
GRID_HALF_SPAN_RAD = 0.6
GRID_POINTS = 10
REFINE_STARTS = 5
NM_XATOL = 1e-4
NM_FATOL = 1e-8
NM_MAX_EVALUATIONS = 250

# Special cases (world frame, handles at shoulder height around an arbitrary midpoint).
PAIR_MIDPOINT_M = (0.7, -0.4)
PAIR_HEIGHT_M = 1.1
HEIGHT_TEST_GAP_M = 0.7
CLOSE_GAP_M = 0.20  # below d_P = 0.60 m but both reachable: nominal
FAR_REACHABLE_GAP_M = 1.95  # above d_P + 2 r_opt = 1.73 m, below d_P + 2 r_max = 2.20 m
FAR_UNREACHABLE_GAP_M = 2.40  # above d_P + 2 r_max: no base pose reaches both
HEIGHT_OUTSIDE_M = 0.10  # how far outside the stage range the "out of reach" heights are
ON_LINE_TOL_M = 1e-9
COINCIDENT_STEP_M = 2e-4  # handle gaps just below and above min_separation_m
COINCIDENT_JUMP_TOL_M = 1e-3  # the placement moves less than this across it

# Negative controls: a formula with a wrong r_opt or a wrong n_P must be caught.
WRONG_R_OPT_DELTA_M = -0.10
WRONG_N_P_DELTA_M = 0.10
CONTROL_PAIRS = 5
MIN_CONTROL_NOMINAL = 3
MANIPULABILITY_REL_TOL = 1e-6  # the geometric pose's W vs the single-arm optimum w(r_opt)


@pytest.fixture(scope="module")
def mhi() -> MhiModel:
    return default_mhi()


@pytest.fixture(scope="module")
def geometry(mhi: MhiModel) -> PlacementGeometry:
    return geometry_of(mhi)


@pytest.fixture(scope="module")
def data(mhi: MhiModel) -> mujoco.MjData:
    return mhi.make_data()


# ----------------------------------------------------------------------------- helpers


def elbow_mirrored_home(mhi: MhiModel, arm: Arm) -> np.ndarray:
    """``home`` with the SCARA pair on the other elbow branch (q1, q2 negated)."""
    q = mhi.arms[arm].q_home.copy()
    q[:2] = -q[:2]
    return q


def analytic_starts(
    mhi: MhiModel, arm: Arm, handle: np.ndarray, base_pose: np.ndarray
) -> list[np.ndarray]:
    """Start postures from the closed-form SCARA solution (both elbow branches, in limits).

    The formulas of ``workspace_contains`` with the numbers of :class:`ArmGeometry`; the
    wrist stays at ``home``. They are only starting points: the IK must still converge
    on the MJCF kinematics, whose Jacobian then gives w_t.
    """
    geo, idx = mhi.geometry[arm], mhi.arms[arm]
    p_sh, yaw_sh = shoulder_pose_world(mhi, arm, base_pose)
    delta = np.asarray(handle, dtype=float) - p_sh
    c, s = math.cos(yaw_sh), math.sin(yaw_sh)
    u, v = c * delta[0] + s * delta[1], -s * delta[0] + c * delta[1]
    l1, l2 = geo.l1_m, geo.l2_m
    cos_t = float(np.clip((u**2 + v**2 - l1**2 - l2**2) / (2.0 * l1 * l2), -1.0, 1.0))
    starts = []
    for branch in (1.0, -1.0):
        theta2 = branch * math.acos(cos_t)
        q = idx.q_home.copy()
        q[0] = math.remainder(
            math.atan2(v, u)
            - geo.alpha1_rad
            - math.atan2(l2 * math.sin(theta2), l1 + l2 * math.cos(theta2)),
            2.0 * math.pi,
        )
        q[1] = theta2 - geo.alpha2_rad
        q[2] = float(delta[2]) - geo.z0_m
        if np.all(q >= idx.q_lower) and np.all(q <= idx.q_upper):
            starts.append(q)
    return starts


def arm_posture(
    mhi: MhiModel,
    data: mujoco.MjData,
    arm: Arm,
    handle: np.ndarray,
    base_pose: np.ndarray,
    *,
    home_first: bool,
) -> IkResult | None:
    """The IK posture of ``arm`` with its grip at ``handle`` (world), or ``None`` if unreachable.

    Unreachable is decided by ``workspace_contains``. Where it says reachable, the IK
    (position only) is run from several starts and the first converged result counts.
    The starts are ``home``, ``home`` with the elbow mirrored, and the closed-form
    solutions (:func:`analytic_starts`). ``home_first`` puts the first two ahead: that is
    the IK's own choice of posture, used where q1 is compared. Otherwise the closed form
    goes first, which cuts the iterations from about 13 to 1 or 2 per solve; w_t is the
    same on both elbow branches (l1·l2·|sin q2|). Several starts are needed because the
    damped least squares is local. It cannot cross the stretched singularity to the
    other branch. From ``home`` it can also run into a corner of the j1/j2 limits: a
    target behind the shoulder, near r_min, needs q1 ≈ +1.86 and q2 ≈ +2.55, but from
    ``home`` the IK ends at (−1.9, +2.6), 0.43 m short, and from the mirror image at
    (+1.9, −2.6). If it converges from no start, the two reach tests disagree, and the
    test fails.
    """
    if not workspace_contains(mhi, arm, handle, base_pose):
        return None
    data.qpos[mhi.base.qpos_adr] = base_pose
    natural = [mhi.arms[arm].q_home, elbow_mirrored_home(mhi, arm)]
    closed_form = analytic_starts(mhi, arm, handle, base_pose)
    result: IkResult | None = None
    for q0 in [*natural, *closed_form] if home_first else [*closed_form, *natural]:
        result = solve_ik(mhi, data, arm, handle, None, q0)
        if result.converged:
            return result
    raise AssertionError(
        f"workspace_contains says {arm} reaches {handle} from base {base_pose}, "
        f"but the IK does not converge: {result}"
    )


def arm_manipulability(
    mhi: MhiModel, data: mujoco.MjData, arm: Arm, handle: np.ndarray, base_pose: np.ndarray
) -> float:
    """w_t of ``arm`` at its IK posture for ``handle``, base at ``base_pose``; 0 if out of reach."""
    posture = arm_posture(mhi, data, arm, handle, base_pose, home_first=False)
    if posture is None:
        return 0.0
    data.qpos[mhi.base.qpos_adr] = base_pose
    data.qpos[mhi.arms[arm].qpos_adr] = posture.q
    update_kinematics(mhi, data)
    return translational_manipulability(handle_jacobian(mhi, data, arm))


def min_manipulability(
    mhi: MhiModel,
    data: mujoco.MjData,
    base_pose: np.ndarray,
    right: np.ndarray,
    left: np.ndarray,
) -> float:
    """W(pose) = min(w_right, w_left) from the MJCF Jacobians (0 when either is out of reach)."""
    pose = np.asarray(base_pose, dtype=float)
    w_right = arm_manipulability(mhi, data, "right", right, pose)
    if w_right == 0.0:
        return 0.0
    return min(w_right, arm_manipulability(mhi, data, "left", left, pose))


@dataclass(frozen=True)
class SearchResult:
    """The brute force's best: W, the pose it was found at, and how many poses were scored."""

    best: float
    pose: np.ndarray
    evaluations: int


def brute_force(
    mhi: MhiModel,
    data: mujoco.MjData,
    right: np.ndarray,
    left: np.ndarray,
    centre: np.ndarray,
) -> SearchResult:
    """Maximize W over base poses: the grid around ``centre``, then Nelder–Mead refinements.

    The grid is GRID_POINTS per axis over ±GRID_HALF_SPAN_M in x and y and
    ±GRID_HALF_SPAN_RAD in yaw. Centred on the geometric pose, it would contain the
    optimum even if the formula were off by that much. Nelder–Mead then maximizes W
    from each of the REFINE_STARTS best nodes scoring above 0 (on a zero plateau it has
    nothing to climb). The best W of all evaluations is returned.
    """
    best = {"value": -1.0, "pose": np.asarray(centre, dtype=float)}
    count = 0

    def score(pose: np.ndarray) -> float:
        nonlocal count
        count += 1
        value = min_manipulability(mhi, data, pose, right, left)
        if value > best["value"]:
            best["value"], best["pose"] = value, np.array(pose, dtype=float)
        return value

    unit = np.linspace(-1.0, 1.0, GRID_POINTS)
    half = np.array([GRID_HALF_SPAN_M, GRID_HALF_SPAN_M, GRID_HALF_SPAN_RAD])
    nodes = [centre + half * np.array([a, b, c]) for a in unit for b in unit for c in unit]
    values = np.array([score(node) for node in nodes])
    spacing = 2.0 * half / (GRID_POINTS - 1)
    for i in np.argsort(values)[::-1][:REFINE_STARTS]:
        if values[i] <= 0.0:
            break
        start = nodes[i]
        simplex = np.vstack([start, start + np.diag(spacing / 2.0)])
        minimize(
            lambda p: -score(p),
            start,
            method="Nelder-Mead",
            options={
                "initial_simplex": simplex,
                "xatol": NM_XATOL,
                "fatol": NM_FATOL,
                "maxfev": NM_MAX_EVALUATIONS,
            },
        )
    return SearchResult(best=max(best["value"], 0.0), pose=best["pose"], evaluations=count)


def sample_pair(mhi: MhiModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Right and left handle positions (world) that one base pose reaches with margin.

    A base pose is drawn at random, then for each arm a point uniform over its reachable
    annulus (radius area-weighted, any azimuth) and its stage height range, at least
    SAMPLE_MARGIN_M inside every edge. Rejection keeps only points that
    ``workspace_contains`` accepts with that margin (the j1 limits cut the annulus).
    """
    base = rng.uniform([-BASE_SPAN_M, -BASE_SPAN_M, -math.pi], [BASE_SPAN_M, BASE_SPAN_M, math.pi])
    handles: dict[Arm, np.ndarray] = {}
    for arm in ARMS:
        geo = mhi.geometry[arm]
        p_sh, yaw_sh = shoulder_pose_world(mhi, arm, base)
        r_lo, r_hi = geo.r_min_m + SAMPLE_MARGIN_M, geo.r_max_m - SAMPLE_MARGIN_M
        while True:
            rho = math.sqrt(rng.uniform(r_lo**2, r_hi**2))
            phi = yaw_sh + rng.uniform(-math.pi, math.pi)
            dz = rng.uniform(geo.z_min_m + SAMPLE_MARGIN_M, geo.z_max_m - SAMPLE_MARGIN_M)
            p = p_sh + np.array([rho * math.cos(phi), rho * math.sin(phi), dz])
            if workspace_contains(mhi, arm, p, base, margin_m=SAMPLE_MARGIN_M):
                handles[arm] = p
                break
    return handles["right"], handles["left"]


def place(
    geometry: PlacementGeometry, right: np.ndarray, left: np.ndarray, yaw: float = 0.0
) -> BasePlacement:
    """The geometric solution (note the argument order of optimal_base_pose: left first)."""
    return optimal_base_pose(left, right, geometry, current_yaw_rad=yaw)


def best_single_arm(mhi: MhiModel) -> float:
    """w_t on the r_opt circle: no pose can give W above it (each arm's w is at most this)."""
    return radial_manipulability(mhi, "right", geometry_of(mhi).r_opt_m)


def first_joints(
    mhi: MhiModel,
    data: mujoco.MjData,
    placement: BasePlacement,
    right: np.ndarray,
    left: np.ndarray,
) -> tuple[float, float]:
    """q1 of the right and of the left arm at the IK postures for the placement."""
    pose = placement.as_array()
    q1: list[float] = []
    for arm, handle in (("right", right), ("left", left)):
        posture = arm_posture(mhi, data, arm, handle, pose, home_first=True)
        assert posture is not None, (arm, handle, placement)
        q1.append(float(posture.q[0]))
    return q1[0], q1[1]


def pair_at(
    gap_m: float, heading_rad: float, height_m: float = PAIR_HEIGHT_M
) -> tuple[np.ndarray, np.ndarray]:
    """Right and left handles ``gap_m`` apart, the right one on the right of ``heading_rad``."""
    mid = np.array(PAIR_MIDPOINT_M)
    to_right = np.array([math.sin(heading_rad), -math.cos(heading_rad)])
    right, left = mid + gap_m / 2 * to_right, mid - gap_m / 2 * to_right
    return np.append(right, height_m), np.append(left, height_m)


def shoulders_xy(mhi: MhiModel, placement: BasePlacement) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of the right and left shoulders for the placement."""
    pose = placement.as_array()
    return (
        shoulder_pose_world(mhi, "right", pose)[0][:2],
        shoulder_pose_world(mhi, "left", pose)[0][:2],
    )


# ----------------------------------------------------------------------------- model facts


def test_the_arms_mirror_each_other_in_the_base_xz_plane(mhi: MhiModel):
    """The left arm is the right one mirrored in the base's xz plane (y → −y).

    With (q1, q2, q3)_left = (−q1, −q2, q3)_right the left grip is the right grip with y
    negated, the j1/j2 ranges are symmetric and equal, and the shoulder sites are mirror
    images. This is what makes "equal first-joint angles" mean q1_right = −q1_left.
    """
    right, left = mhi.arms["right"], mhi.arms["left"]
    np.testing.assert_array_equal(right.q_lower[:3], left.q_lower[:3])
    np.testing.assert_array_equal(right.q_upper[:3], left.q_upper[:3])
    np.testing.assert_array_equal(right.q_lower[:2], -right.q_upper[:2])
    np.testing.assert_array_equal(left.q_home[:3], right.q_home[:3] * [-1.0, -1.0, 1.0])
    sr, sl = (np.array(mhi.geometry[a].shoulder_pos_base_m) for a in ARMS)
    np.testing.assert_allclose(sl, sr * [1.0, -1.0, 1.0], atol=MIRROR_POSITION_TOL_M)
    assert mhi.geometry["left"].shoulder_yaw_base_rad == mhi.geometry["right"].shoulder_yaw_base_rad
    rng = np.random.default_rng(SEED)
    d = mhi.make_data(None)  # base at the origin: world = base frame
    for _ in range(MIRROR_SAMPLES):
        q = rng.uniform(right.q_lower, right.q_upper)
        d.qpos[right.qpos_adr] = q
        d.qpos[left.qpos_adr[:3]] = q[:3] * [-1.0, -1.0, 1.0]
        update_kinematics(mhi, d)
        p_right, _ = handle_pose(mhi, d, "right")
        p_left, _ = handle_pose(mhi, d, "left")
        np.testing.assert_allclose(p_left, p_right * [1.0, -1.0, 1.0], atol=MIRROR_FK_TOL_M)


def test_too_close_cannot_arise_for_this_device(geometry: PlacementGeometry):
    """``too_close`` needs (d_P − |d|)/2 > r_opt, impossible when d_P < 2·r_opt (0.60 < 1.13 m).

    So for this device every pair closer than d_P, down to coincident handles, is nominal
    (or coincident) and is checked against the brute force below.
    """
    assert geometry.d_p_m < 2.0 * geometry.r_opt_m


# ----------------------------------------------------------------------------- random pairs


def check_random_pairs(mhi: MhiModel, data: mujoco.MjData, n_pairs: int) -> None:
    """For ``n_pairs`` seeded random pairs: W(geometric) ≥ (1 − REL_TOL)·W(brute force).

    Also, at the geometric pose: both handles are reachable (W > 0); a nominal pose
    reaches the bound w(r_opt) that no pose can exceed; and the first joints satisfy
    q1_right = −q1_left within MIRROR_Q1_TOL_RAD. The failures are collected with
    the numbers needed to reproduce them, and the run time is printed (``-s``).
    """
    geometry = geometry_of(mhi)
    bound = best_single_arm(mhi)
    failures: list[str] = []
    cases: Counter[str] = Counter()
    worst = math.inf
    evaluations = 0
    started = time.perf_counter()
    for index in range(n_pairs):
        right, left = sample_pair(mhi, np.random.default_rng((SEED, index)))
        placement = place(geometry, right, left)
        cases[placement.case] += 1
        pose = placement.as_array()
        w_geo = min_manipulability(mhi, data, pose, right, left)
        search = brute_force(mhi, data, right, left, pose)
        evaluations += search.evaluations
        ratio = w_geo / search.best if search.best > 0.0 else math.inf
        worst = min(worst, ratio)
        label = f"pair {index}: right={right}, left={left}, {placement}"
        if w_geo <= 0.0 or ratio < 1.0 - REL_TOL:
            failures.append(
                f"{label}: W(geometric)={w_geo:.6f} < 0.99·W(best)={search.best:.6f} "
                f"at {search.pose}"
            )
            continue
        if placement.case == "nominal" and w_geo < bound * (1.0 - MANIPULABILITY_REL_TOL):
            failures.append(f"{label}: W(geometric)={w_geo:.9f} below w(r_opt)={bound:.9f}")
        q1_right, q1_left = first_joints(mhi, data, placement, right, left)
        if abs(q1_right + q1_left) > MIRROR_Q1_TOL_RAD:
            failures.append(f"{label}: q1 right {q1_right:.6f} ≠ −q1 left {q1_left:.6f}")
    elapsed = time.perf_counter() - started
    print(
        f"\n{n_pairs} pairs in {elapsed:.1f} s ({evaluations} poses scored), cases "
        f"{dict(cases)}, worst W(geometric)/W(brute force) = {worst:.6f}"
    )
    assert not failures, "\n".join(failures)


def test_geometric_placement_is_within_1_percent_of_brute_force(mhi: MhiModel, data: mujoco.MjData):
    """The 1 % check on FAST_PAIRS random pairs (the default suite)."""
    check_random_pairs(mhi, data, FAST_PAIRS)


@pytest.mark.slow
def test_geometric_placement_is_within_1_percent_of_brute_force_200_pairs(
    mhi: MhiModel, data: mujoco.MjData
):
    """The 1 % check on all FULL_PAIRS random pairs (``--full``)."""
    check_random_pairs(mhi, data, FULL_PAIRS)


@pytest.mark.parametrize(
    ("field", "error"),
    [("r_opt_m", WRONG_R_OPT_DELTA_M), ("n_p_m", WRONG_N_P_DELTA_M)],
    ids=["r_opt-short", "n_p-long"],
)
def test_the_brute_force_catches_a_wrong_formula(
    mhi: MhiModel, data: mujoco.MjData, geometry: PlacementGeometry, field: str, error: float
):
    """Negative control: the comparison has teeth.

    A formula built on an r_opt that is 0.1 m short, or on an n_P that is 0.1 m long,
    fails the 1 % bound on every nominal pair among the first CONTROL_PAIRS. The brute
    force finds the better poses on its own.
    """
    wrong = replace(geometry, **{field: getattr(geometry, field) + error})
    caught = 0
    for index in range(CONTROL_PAIRS):
        right, left = sample_pair(mhi, np.random.default_rng((SEED, index)))
        if place(geometry, right, left).case != "nominal":
            continue
        pose = place(wrong, right, left).as_array()
        w_wrong = min_manipulability(mhi, data, pose, right, left)
        search = brute_force(mhi, data, right, left, pose)
        assert w_wrong < (1.0 - REL_TOL) * search.best, (index, w_wrong, search)
        caught += 1
    assert caught >= MIN_CONTROL_NOMINAL


# ----------------------------------------------------------------------------- special cases


def assert_optimal(
    mhi: MhiModel,
    data: mujoco.MjData,
    placement: BasePlacement,
    right: np.ndarray,
    left: np.ndarray,
) -> float:
    """W at the placement is > 0 and within REL_TOL of the brute force; returns it."""
    pose = placement.as_array()
    assert np.all(np.isfinite(pose))
    w_geo = min_manipulability(mhi, data, pose, right, left)
    search = brute_force(mhi, data, right, left, pose)
    assert w_geo > 0.0
    assert w_geo >= (1.0 - REL_TOL) * search.best, (w_geo, search)
    return w_geo


@pytest.mark.parametrize("heading", [0.0, 2.5])
def test_handles_closer_than_d_p_are_nominal_and_optimal(
    mhi: MhiModel, data: mujoco.MjData, geometry: PlacementGeometry, heading: float
):
    """|d| < d_P but reachable: nominal, on the r_opt circles, mirrored q1, optimal."""
    right, left = pair_at(CLOSE_GAP_M, heading)
    placement = place(geometry, right, left)
    assert placement.case == "nominal"
    w_geo = assert_optimal(mhi, data, placement, right, left)
    assert w_geo == pytest.approx(best_single_arm(mhi), rel=MANIPULABILITY_REL_TOL)
    q1_right, q1_left = first_joints(mhi, data, placement, right, left)
    assert q1_right == pytest.approx(-q1_left, abs=MIRROR_Q1_TOL_RAD)


def test_handles_too_far_for_r_opt_but_reachable_get_the_best_pose(
    mhi: MhiModel, data: mujoco.MjData, geometry: PlacementGeometry
):
    """d_P + 2 r_opt < |d| < d_P + 2 r_max: case ``too_far``, yet both handles are reachable.

    The shoulders go on the handles' line (h = 0), each (|d| − d_P)/2 from its handle:
    the smallest that max(ρ_right, ρ_left) can be (triangle inequality), and w_t falls
    with ρ beyond r_opt, so this pose is still the optimum, which the brute force confirms.
    So "too_far" does not mean "out of reach" here; the next test is the unreachable case.
    """
    right, left = pair_at(FAR_REACHABLE_GAP_M, heading_rad=0.8)
    placement = place(geometry, right, left)
    assert placement.case == "too_far"
    sr, sl = shoulders_xy(mhi, placement)
    half_gap = (FAR_REACHABLE_GAP_M - geometry.d_p_m) / 2.0
    assert np.linalg.norm(right[:2] - sr) == pytest.approx(half_gap, abs=ON_LINE_TOL_M)
    assert np.linalg.norm(left[:2] - sl) == pytest.approx(half_gap, abs=ON_LINE_TOL_M)
    w_geo = assert_optimal(mhi, data, placement, right, left)
    assert w_geo < best_single_arm(mhi)  # beyond r_opt: below the circle's optimum
    q1_right, q1_left = first_joints(mhi, data, placement, right, left)
    assert q1_right == pytest.approx(-q1_left, abs=MIRROR_Q1_TOL_RAD)


def test_handles_out_of_reach_apart_give_a_finite_pose_on_their_line(
    mhi: MhiModel, data: mujoco.MjData, geometry: PlacementGeometry
):
    """|d| > d_P + 2 r_max: no base pose reaches both handles.

    Case ``too_far``. The pose is finite, with the shoulders on the handles' line between
    them, each (|d| − d_P)/2 from its handle: as close to reach as the geometry allows.
    W is 0 there, and the brute force finds 0 too.
    """
    right, left = pair_at(FAR_UNREACHABLE_GAP_M, heading_rad=-1.2)
    placement = place(geometry, right, left)
    assert placement.case == "too_far"
    assert np.all(np.isfinite(placement.as_array()))
    sr, sl = shoulders_xy(mhi, placement)
    half_gap = (FAR_UNREACHABLE_GAP_M - geometry.d_p_m) / 2.0
    assert half_gap > mhi.geometry["right"].r_max_m
    line = (right - left)[:2] / np.linalg.norm((right - left)[:2])
    for shoulder, handle in ((sr, right), (sl, left)):
        offset = handle[:2] - shoulder
        across = line[0] * offset[1] - line[1] * offset[0]
        assert abs(across) < ON_LINE_TOL_M  # on the line
        assert np.linalg.norm(offset) == pytest.approx(half_gap, abs=ON_LINE_TOL_M)
    assert np.dot(right[:2] - sr, line) > 0 > np.dot(left[:2] - sl, line)  # outside
    pose = placement.as_array()
    assert min_manipulability(mhi, data, pose, right, left) == 0.0
    assert brute_force(mhi, data, right, left, pose).best == 0.0


@pytest.mark.parametrize("current_yaw", [0.0, -2.0])
def test_coincident_handles_keep_the_heading_and_are_optimal(
    mhi: MhiModel, data: mujoco.MjData, geometry: PlacementGeometry, current_yaw: float
):
    """Both handles at one point: case ``coincident``, the current heading kept, and optimal.

    With |d| = 0 < d_P the circle model still places both on their r_opt circles
    (half-gap d_P/2 < r_opt), so W is the single-arm optimum and the brute force agrees.
    """
    handle = np.array([0.3, 0.5, 1.0])
    placement = place(geometry, handle, handle.copy(), yaw=current_yaw)
    assert placement.case == "coincident"
    assert placement.yaw_rad == pytest.approx(current_yaw)
    w_geo = assert_optimal(mhi, data, placement, handle, handle.copy())
    assert w_geo == pytest.approx(best_single_arm(mhi), rel=MANIPULABILITY_REL_TOL)
    q1_right, q1_left = first_joints(mhi, data, placement, handle, handle.copy())
    assert q1_right == pytest.approx(-q1_left, abs=MIRROR_Q1_TOL_RAD)
    # No jump of the target as the gap crosses min_separation_m along the base's lateral
    # axis: the nominal pose just above it is (almost) the coincident pose just below.
    to_right = np.array([math.sin(current_yaw), -math.cos(current_yaw), 0.0])
    poses = []
    for gap in (
        geometry.min_separation_m - COINCIDENT_STEP_M,
        geometry.min_separation_m + COINCIDENT_STEP_M,
    ):
        right, left = handle + gap / 2 * to_right, handle - gap / 2 * to_right
        poses.append(place(geometry, right, left, yaw=current_yaw))
    assert [p.case for p in poses] == ["coincident", "nominal"]
    np.testing.assert_allclose(poses[0].as_array(), poses[1].as_array(), atol=COINCIDENT_JUMP_TOL_M)


@pytest.mark.parametrize(
    ("right_outside", "left_outside"),
    [("above", "above"), ("below", "below"), ("above", None), (None, "below")],
)
def test_heights_outside_the_stage_range_score_zero_with_a_finite_pose(
    mhi: MhiModel,
    data: mujoco.MjData,
    geometry: PlacementGeometry,
    right_outside: str | None,
    left_outside: str | None,
):
    """A handle above or below the stage range: no base pose reaches it.

    The base moves in the plane only, so such a handle is out of reach at any pose.
    The placement (which uses x, y only) still returns a finite nominal pose; W is 0
    there and the brute force finds 0 too.
    """
    geo = mhi.geometry["right"]
    shoulder_z = geo.shoulder_pos_base_m[2]
    heights = {
        "above": shoulder_z + geo.z_max_m + HEIGHT_OUTSIDE_M,
        "below": shoulder_z + geo.z_min_m - HEIGHT_OUTSIDE_M,
        None: shoulder_z,
    }
    right, left = pair_at(HEIGHT_TEST_GAP_M, heading_rad=0.3)
    right[2], left[2] = heights[right_outside], heights[left_outside]
    placement = place(geometry, right, left)
    assert placement.case == "nominal"
    pose = placement.as_array()
    assert np.all(np.isfinite(pose))
    assert min_manipulability(mhi, data, pose, right, left) == 0.0
    assert brute_force(mhi, data, right, left, pose).best == 0.0
