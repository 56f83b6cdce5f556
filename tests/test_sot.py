"""The Stack of Tasks core (sides/slave/sot): priorities of eq. (3), the weighted pseudo-inverse
of eq. (5), activations, joint limits, and the CasADi-generated solver against numpy."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from fmus import cbuild
from sides.slave.sot import (
    CasadiSolver,
    CompiledSolver,
    ConcatenatedFeature,
    DimensionError,
    DuplicateTaskError,
    JointFeature,
    JointLimits,
    LinearFeature,
    PinvOptions,
    SolverStructure,
    Stack,
    StructureError,
    Task,
    TaskNotFoundError,
    clamping_loop,
    load_solver,
    pinv,
    singular_value_gain,
    solve_hierarchy,
    solve_hierarchy_clamped,
)
from sides.slave.sot.limits import BOUND_TOLERANCE, first_too_fast

N = 36  # a humanoid: 6 free-flyer + 30 joints
OPTS = PinvOptions()
SIGMA_MIN = OPTS.rank_threshold
ROOM = 2.0 * SIGMA_MIN  # "the tasks above leave room": σ_min(J_i P_{i−1}) at least this
DIMS = (6, 3, 2, 12)  # the structure compiled for the C-vs-numpy checks


def random_jacobian(rng, m, n=N):
    """Rows of unit-ish norm (like a robot's m/rad and rad/rad rows)."""
    return rng.normal(size=(m, n)) / np.sqrt(n)


def random_stack(rng, dims, n=N):
    return [random_jacobian(rng, m, n) for m in dims], [rng.normal(size=m) for m in dims]


def random_weight(rng, n=N):
    a = rng.normal(size=(n, n))
    return a @ a.T / n + 0.5 * np.eye(n)


def exact_projector(jacobians, n=N):
    """I − J⁺J of the stacked J (SVD, independent of the solver)."""
    if not jacobians:
        return np.eye(n)
    stacked = np.vstack(jacobians)
    return np.eye(n) - np.linalg.pinv(stacked, rcond=1e-12) @ stacked


@pytest.fixture(scope="module")
def compiled():
    """The compiled solvers of DIMS on n = 36: unweighted and weighted, both with limits."""
    plain = load_solver(SolverStructure(N, DIMS, weighted=False, limited=True))
    weighted = load_solver(SolverStructure(N, DIMS, weighted=True, limited=True))
    assert isinstance(plain, CompiledSolver) and isinstance(weighted, CompiledSolver)
    return {False: plain, True: weighted}


def fill(solver, jacobians, edots, acts=None, weight=None, mask=None, target=None, scales=None):
    buf = solver.inputs
    buf["scale"][:, 0] = 1.0 if scales is None else scales
    buf["jacobian"][:] = np.vstack(jacobians)
    buf["edot"][:, 0] = np.concatenate(edots)
    buf["activation"][:, 0] = 1.0 if acts is None else acts
    if "weight" in buf:
        buf["weight"][:] = np.eye(solver.structure.n_dof) if weight is None else weight
    if "clamp_mask" in buf:
        buf["clamp_mask"][:, 0] = 0.0 if mask is None else mask
        buf["clamp_qdot"][:, 0] = 0.0 if target is None else target
    return solver.evaluate().copy()


# --- pseudo-inverse -------------------------------------------------------------------------


def test_filter_exact_above_threshold_and_bounded_below():
    sigma = np.logspace(np.log10(SIGMA_MIN), 3, 200)
    assert np.max(np.abs(sigma * singular_value_gain(sigma, OPTS) - 1.0)) <= 1e-12
    low = np.logspace(-20, np.log10(SIGMA_MIN), 400)
    gain = singular_value_gain(low, OPTS)
    assert np.all(np.isfinite(gain)) and gain.max() < 2.0 / OPTS.damping
    assert gain[0] < 1e-10  # φ(σ) → 0 as σ → 0: damping, not inversion


@pytest.mark.parametrize("m", [1, 3, 6, 12, 30])
def test_pinv_matches_svd_pinv(m):
    rng = np.random.default_rng(m)
    for _ in range(10):
        jac = random_jacobian(rng, m)
        assert np.linalg.svd(jac, compute_uv=False).min() >= SIGMA_MIN
        np.testing.assert_allclose(pinv(jac), np.linalg.pinv(jac), atol=1e-11, rtol=0)
    # rank-deficient (rank m − 1 with a duplicated row): the exact zero singular value is cut
    jac = random_jacobian(rng, m)
    if m > 1:
        jac[-1] = jac[0]
        np.testing.assert_allclose(pinv(jac), np.linalg.pinv(jac, rcond=1e-10), atol=1e-9)


def test_weighted_pinv_is_eq5():
    rng = np.random.default_rng(5)
    for m in (3, 6, 12):
        jac, w = random_jacobian(rng, m), random_weight(rng)
        w_inv = np.linalg.inv(w)
        eq5 = w_inv @ jac.T @ np.linalg.inv(jac @ w_inv @ jac.T)
        np.testing.assert_allclose(pinv(jac, weight=w), eq5, atol=1e-10)
        edot = rng.normal(size=m)
        np.testing.assert_allclose(solve_hierarchy([jac], [edot], weight=w), eq5 @ edot, atol=1e-10)


# --- priorities (numpy reference) -----------------------------------------------------------


def random_dims(rng):
    return tuple(int(d) for d in rng.choice([1, 2, 3, 6, 12], size=rng.integers(2, 8)))


@pytest.mark.parametrize("seed", range(25))
def test_each_task_met_while_there_is_room(seed):
    rng = np.random.default_rng(seed)
    dims = random_dims(rng)
    jacs, edots = random_stack(rng, dims)
    weight = random_weight(rng) if seed % 2 else None
    qdot = solve_hierarchy(jacs, edots, weight=weight)
    assert np.all(np.isfinite(qdot))
    for i, (jac, edot) in enumerate(zip(jacs, edots, strict=True)):
        higher = jacs[:i]
        # room: all higher levels and this one jointly of full row rank, well conditioned
        if np.linalg.svd(jac @ exact_projector(higher), compute_uv=False).min() < ROOM:
            break  # this level and the lower ones get what is left
        assert np.max(np.abs(jac @ qdot - edot)) <= 1e-8, (dims, i)


@pytest.mark.parametrize("seed", range(25))
def test_lower_tasks_never_change_higher_ones(seed):
    rng = np.random.default_rng(100 + seed)
    dims = random_dims(rng)
    jacs, edots = random_stack(rng, dims)
    weight = random_weight(rng) if seed % 2 else None
    full = solve_hierarchy(jacs, edots, weight=weight)
    for k in range(1, len(dims)):
        # keep only the well-conditioned top levels as "higher"
        if (
            np.linalg.svd(jacs[k - 1] @ exact_projector(jacs[: k - 1]), compute_uv=False).min()
            < ROOM
        ):
            break
        top = solve_hierarchy(jacs[:k], edots[:k], weight=weight)
        for j in range(k):
            assert np.max(np.abs(jacs[j] @ (full - top))) <= 1e-10, (dims, k, j)


def test_rank_deficient_and_conflicting_tasks_degrade_only_lower_ones():
    rng = np.random.default_rng(7)
    feet, com = random_jacobian(rng, 12), random_jacobian(rng, 3)
    singular = np.outer(rng.normal(size=3), rng.normal(size=N)) / N  # rank 1 of 3
    conflict = np.vstack([com[:2], com[:1] + 1e-9 * rng.normal(size=(1, N))])  # ~ duplicates
    posture = np.eye(N)[6:]
    jacs = [feet, com, singular, conflict, posture]
    edots = [
        rng.normal(size=12),
        rng.normal(size=3),
        rng.normal(size=3),
        1e3 * np.ones(3),
        rng.normal(size=30),
    ]
    for weight in (None, random_weight(rng)):
        qdot = solve_hierarchy(jacs, edots, weight=weight)
        assert np.all(np.isfinite(qdot))
        assert np.linalg.norm(qdot) < 1e4 * np.linalg.norm(np.concatenate(edots))
        for jac, edot in zip(jacs[:2], edots[:2], strict=True):
            assert np.max(np.abs(jac @ qdot - edot)) <= 1e-8
        # the conflicting level (asking 1e3 of rows the CoM already fixes) changed nothing above
        without = solve_hierarchy(jacs[:3], edots[:3], weight=weight)
        for jac in jacs[:3]:
            assert np.max(np.abs(jac @ (qdot - without))) <= 1e-7


# --- activation -----------------------------------------------------------------------------


def test_activation_is_smooth_and_keeps_higher_tasks():
    rng = np.random.default_rng(11)
    dims = (12, 3, 6, 2, 30)
    jacs, edots = random_stack(rng, dims)
    jacs[-1] = np.eye(N)[6:]
    stack = Stack(N)
    for i, (jac, edot) in enumerate(zip(jacs, edots, strict=True)):
        stack.push(Task(LinearFeature(jac, -edot), name=f"t{i}"))
    grid = np.linspace(0.0, 1.0, 201)
    sols = []
    for a in grid:
        stack["t2"].activation = a
        sols.append(stack.solve(None))
    sols = np.array(sols)
    steps = np.abs(np.diff(sols, axis=0)).max(axis=1)
    assert steps.max() <= 1.0001 * steps.min() + 1e-12  # affine in a: no jump, no spike
    for q in sols:  # the higher tasks are exact for every a
        for jac, edot in zip(jacs[:2], edots[:2], strict=True):
            assert np.max(np.abs(jac @ q - edot)) <= 1e-8
    absent = solve_hierarchy(jacs[:2] + jacs[3:], edots[:2] + edots[3:])
    np.testing.assert_allclose(sols[0], absent, atol=1e-12)  # a = 0: as if removed
    np.testing.assert_allclose(sols[-1], solve_hierarchy(jacs, edots), atol=1e-12)
    # two tasks in transition: multilinear, still continuous and exact above
    stack["t1"].activation = 0.5
    prev = None
    for a in np.linspace(0.0, 1.0, 51):
        stack["t2"].activation = a
        q = stack.solve(None)
        np.testing.assert_allclose(jacs[0] @ q, edots[0], atol=1e-8)
        if prev is not None:
            assert np.max(np.abs(q - prev)) < 0.1 * np.max(np.abs(sols))
        prev = q


# --- generated C against numpy --------------------------------------------------------------


@pytest.mark.parametrize("weighted", [False, True])
def test_generated_c_equals_numpy(compiled, weighted):
    solver = compiled[weighted]
    rng = np.random.default_rng(3 + weighted)
    for trial in range(20):
        jacs, edots = random_stack(rng, DIMS)
        acts = rng.uniform(0.0, 1.0, len(DIMS)) if trial % 3 == 1 else np.ones(len(DIMS))
        weight = random_weight(rng) if weighted else None
        expected = solve_hierarchy(jacs, edots, acts, weight=weight)
        got = fill(solver, jacs, edots, acts, weight)
        np.testing.assert_allclose(got, expected, atol=1e-10, rtol=0)


@pytest.mark.parametrize("weighted", [False, True])
def test_generated_c_clamped_level_equals_numpy(compiled, weighted):
    rng = np.random.default_rng(21)
    for trial in range(10):
        jacs, edots = random_stack(rng, DIMS)
        mask = (rng.uniform(size=N) < 0.2 * (trial % 4)).astype(float)
        target = rng.normal(size=N)
        w = random_weight(rng) if weighted else None
        expected = solve_hierarchy_clamped(jacs, edots, mask, target, weight=w)
        got = fill(compiled[weighted], jacs, edots, weight=w, mask=mask, target=target)
        # up to 60 % of the dofs clamped leaves the lower levels rank-deficient, with singular
        # values near σ_min, where eigh (numpy) and Cholesky + Horner (C) round differently
        np.testing.assert_allclose(got, expected, atol=1e-9, rtol=1e-8)
        clamped = mask > 0
        np.testing.assert_allclose(got[clamped], target[clamped], atol=1e-10)


def test_generated_c_limits_equal_numpy():
    rng = np.random.default_rng(22)
    limits = JointLimits(-0.1 * np.ones(N), 0.1 * np.ones(N), 2.0 * np.ones(N), 0.005, 0.5)
    solver = load_solver(SolverStructure(N, DIMS, weighted=True, limited=True))
    for _ in range(10):
        jacs, edots = random_stack(rng, DIMS)
        edots = [10 * e for e in edots]
        w = random_weight(rng)
        pos = rng.uniform(-0.1, 0.1, N)
        expected = solve_hierarchy(jacs, edots, weight=w, limits=limits, position=pos)

        def generated(mask, target, scales, same_clamps, jacs=jacs, edots=edots, w=w):
            del same_clamps  # every solve from scratch here
            fill(solver, jacs, edots, weight=w, mask=mask, target=target, scales=scales)
            return solver.columns.copy()

        got = clamping_loop(generated, limits, pos, len(DIMS)).qdot
        np.testing.assert_allclose(got, expected, atol=1e-9, rtol=0)
        lo, hi = limits.velocity_bounds(pos)
        assert np.all(got >= lo - 1e-12) and np.all(got <= hi + 1e-12)


def test_outside_its_range_a_joint_moves_back():
    limits = JointLimits(-0.1 * np.ones(4), 0.1 * np.ones(4), 2.0 * np.ones(4), 0.005, 0.5)
    pos = np.array([-0.3, 0.3, 0.0, 0.05])
    qdot = solve_hierarchy([np.eye(4)], [np.zeros(4)], limits=limits, position=pos)
    assert qdot[0] > 0.0 and qdot[1] < 0.0  # toward the range
    assert np.all(np.abs(qdot) <= 2.0 + 1e-12)  # within the speeds (scaled)


def test_stack_generated_matches_numpy_and_never_compiles_unasked(compiled):
    del compiled  # warms the cache: prepare() below is a lookup
    rng = np.random.default_rng(9)
    jacs, edots = random_stack(rng, DIMS)
    stacks = {
        kind: Stack(N, weighted=True, solver=kind, limits=JointLimits.unlimited(N, 0.005))
        for kind in ("numpy", "generated")
    }
    for s in stacks.values():
        for i, (jac, edot) in enumerate(zip(jacs, edots, strict=True)):
            s.push(Task(LinearFeature(jac, -edot), gain_per_s=1.0, name=f"t{i}"))
    gen = stacks["generated"]
    with pytest.raises(StructureError):
        gen.solve(None, weight=np.eye(N), position=np.zeros(N))
    gen.prepare()
    w = random_weight(rng)
    q_gen = gen.solve(None, weight=w, position=np.zeros(N))
    q_ref = stacks["numpy"].solve(None, weight=w, position=np.zeros(N))
    np.testing.assert_allclose(q_gen, q_ref, atol=1e-10)
    gen["t1"].activation = 0.3  # activations switch without a new structure
    stacks["numpy"]["t1"].activation = 0.3
    np.testing.assert_allclose(
        gen.solve(None, weight=w, position=np.zeros(N)),
        stacks["numpy"].solve(None, weight=w, position=np.zeros(N)),
        atol=1e-10,
    )
    gen.down("t0")  # a new order is a new structure: refused mid-run
    with pytest.raises(StructureError):
        gen.solve(None, weight=w, position=np.zeros(N))


def test_fallback_without_compiler(monkeypatch, tmp_path, caplog):
    monkeypatch.setenv(cbuild.BUILD_DIR_ENV, str(tmp_path))
    monkeypatch.setenv(cbuild.COMPILER_ENV, "no-such-cc-telewalk")
    structure = SolverStructure(8, (2, 3), weighted=True)
    with caplog.at_level(logging.WARNING):
        solver = load_solver(structure)
    assert isinstance(solver, CasadiSolver) and solver.backend == "casadi"
    assert "falling back" in caplog.text
    rng = np.random.default_rng(2)
    jacs, edots = random_stack(rng, (2, 3), n=8)
    w = random_weight(rng, 8)
    np.testing.assert_allclose(
        fill(solver, jacs, edots, weight=w), solve_hierarchy(jacs, edots, weight=w), atol=1e-10
    )
    with pytest.raises(Exception, match="not found"):
        load_solver(structure, allow_fallback=False)


# --- limits ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["numpy", "generated"])
def test_limits_keep_joints_inside_in_integration(kind, compiled):
    del compiled
    dt_s = 0.005
    rng = np.random.default_rng(4)
    q_min, q_max = -0.5 * np.ones(N), 0.5 * np.ones(N)
    q_min[:6], q_max[:6] = -np.inf, np.inf  # free-flyer
    limits = JointLimits(q_min, q_max, 3.0 * np.ones(N), dt_s, 0.5)
    jacs, _ = random_stack(rng, DIMS)
    jacs[-1] = np.eye(N)[6:18]  # a posture of 12 joints with targets outside the range
    targets = rng.choice([-2.0, 2.0], size=12)
    stack = Stack(N, weighted=True, limits=limits, solver=kind)
    for i, jac in enumerate(jacs[:-1]):
        stack.push(Task(LinearFeature(jac, np.zeros(jac.shape[0])), name=f"t{i}"))
    posture = JointFeature(np.arange(6, 18), targets, N)
    stack.push(Task(posture, gain_per_s=5.0, name="posture"))
    if kind == "generated":
        stack.prepare()
    q = np.zeros(N)
    for _ in range(400):
        for t in stack.levels[:-1]:  # moving references for the others
            t.feature.set(error=0.3 * rng.normal(size=t.dim))
        qdot = stack.solve(q, weight=np.eye(N), position=q)
        assert np.all(np.abs(qdot) <= 3.0 + 1e-12)
        q = q + dt_s * qdot
        assert np.all(q[6:] >= -0.5) and np.all(q[6:] <= 0.5)
    assert np.max(np.abs(q[6:18])) > 0.45  # the posture pushed them to their limits


# --- stack semantics, tasks and features ----------------------------------------------------


def test_push_pop_up_down_remove():
    stack = Stack(4)

    def task(name):
        return Task(LinearFeature(np.eye(4)[:1]), name=name)

    for name in "abc":
        stack.push(task(name))
    assert stack.names == ["a", "b", "c"] and len(stack) == 3 and "b" in stack
    with pytest.raises(DuplicateTaskError):
        stack.push(task("a"))
    stack.up("c")
    assert stack.names == ["a", "c", "b"]
    stack.up("a")  # already the highest: no-op
    stack.down("a")
    assert stack.names == ["c", "a", "b"]
    stack.down("b")  # already the lowest: no-op
    assert stack.pop().name == "b" and stack.names == ["c", "a"]
    assert stack.remove("c").name == "c" and stack.names == ["a"]
    with pytest.raises(TaskNotFoundError):
        stack.remove("zz")
    with pytest.raises(KeyError):
        stack["zz"]
    stack.clear()
    with pytest.raises(TaskNotFoundError):
        stack.pop()


def test_stack_order_is_priority():
    """Two conflicting tasks: the higher one wins, whichever it is."""
    stack = Stack(2)
    stack.push(Task(LinearFeature([[1.0, 1.0]], [1.0]), gain_per_s=1.0, name="sum"))
    stack.push(Task(LinearFeature([[1.0, 0.0]], [0.0]), name="x"))
    stack.push(Task(LinearFeature([[0.0, 1.0]], [0.0]), name="y"))
    q = stack.solve(None)
    np.testing.assert_allclose(q, [0.0, -1.0], atol=1e-12)  # sum = −1, then x = 0
    stack.up("y")
    np.testing.assert_allclose(stack.solve(None), [-1.0, 0.0], atol=1e-12)
    stack.up("y")
    stack.up("x")
    np.testing.assert_allclose(stack.solve(None), [0.0, 0.0], atol=1e-12)


def test_task_reference_velocity_and_joint_feature():
    feat = JointFeature([7, 9], [0.1, -0.2], N, q_indices=[8, 10])
    q = np.zeros(N + 1)
    q[8], q[10] = 0.5, 0.5
    np.testing.assert_allclose(feat.compute_error(q), [0.4, 0.7])
    jac = feat.compute_jacobian(q)
    assert jac.shape == (2, N) and jac[0, 7] == 1.0 and jac[1, 9] == 1.0 and jac.sum() == 2.0
    task = Task(feat, gain_per_s=2.0, name="posture", feedforward=[1.0, 0.0])
    np.testing.assert_allclose(task.reference_velocity(q), [1.0 - 0.8, -1.4])
    with pytest.raises(ValueError):
        task.activation = 1.5
    weighted = Task(feat, gain_per_s=2.0, weights=[4.0, 1.0])
    jac_w, edot_w = weighted.weighted_rows(q)
    np.testing.assert_allclose(jac_w[0], 2.0 * jac[0])
    np.testing.assert_allclose(edot_w, [-1.6, -1.4])


def test_patch_kernels_replaces_dense_product_only():
    """The hand-written dense product replaces CasADi's; text without the helpers is kept."""
    from sides.slave.sot.codegen import DENSE_KERNEL, DENSE_KERNEL_HEAD, patch_kernels

    original = f"int a;\n{DENSE_KERNEL_HEAD}, casadi_int n) {{\n  z[0] = 1;\n}}\n\nint b;\n"
    patched = patch_kernels(original)
    assert DENSE_KERNEL in patched and "z[0] = 1;" not in patched
    assert patched.startswith("int a;\n") and patched.endswith("\nint b;\n")
    assert patch_kernels("int c;\n") == "int c;\n"


@pytest.mark.parametrize("kind", ["numpy", "generated"])
def test_clamped_joints_rank_above_every_task_and_leave_the_others_exact(kind, compiled):
    """The limits are the top level: clamped dofs sit exactly at their bound, every task the
    remaining dofs can do is still exact, in order, and only the last one degrades."""
    del compiled
    rng = np.random.default_rng(31)
    dims = (12, 3, 6, 6, 3, 2, 30)
    jacs, edots = random_stack(rng, dims)
    q_max = np.full(N, np.inf)
    q_max[20:26] = 0.0  # six joints at their upper limit: they may not move up
    limits = JointLimits(-q_max - 1.0, q_max, np.full(N, 1e3), 0.005, 0.5)
    stack = Stack(N, weighted=True, limits=limits, solver=kind)
    for i, (jac, edot) in enumerate(zip(jacs, edots, strict=True)):
        stack.push(Task(LinearFeature(jac, -edot), gain_per_s=1.0, name=f"t{i}"))
    if kind == "generated":
        stack.prepare()
    w = random_weight(rng)
    pos = np.zeros(N)
    free = solve_hierarchy(jacs, edots, weight=w)  # without the limits
    assert np.any(free[20:26] > 0.0)
    qdot = stack.solve(None, weight=w, position=pos)
    result = stack.last_clamp
    assert result is not None and result.converged and result.clamped.any()
    assert np.all(qdot[20:26] <= 1e-12)  # the bound holds
    np.testing.assert_allclose(qdot[result.clamped], 0.0, atol=1e-10)
    # every task, in order, that the dofs left free can still do is exact:
    n_free = N - int(result.clamped.sum())
    room = n_free
    for jac, edot, m in zip(jacs, edots, dims, strict=True):
        if m > room:
            break
        np.testing.assert_allclose(jac @ qdot, edot, atol=1e-8)
        room -= m
    assert n_free - room >= 12 + 3 + 6 + 6  # at least the four top levels were checked
    assert (
        np.linalg.norm(jacs[-1] @ qdot - edots[-1])
        > np.linalg.norm(jacs[-1] @ free - edots[-1]) - 1e-9
    )  # the posture pays


@pytest.mark.parametrize("kind", ["numpy", "generated"])
def test_speed_limits_scale_the_task_that_asks_too_much_and_no_higher_one(kind, compiled):
    """A fast low task: its increment alone is scaled into the speeds (s < 1), the task above
    keeps its full velocity exactly."""
    del compiled
    rng = np.random.default_rng(41)
    dims = (12, 6, 3)
    jacs, edots = random_stack(rng, dims)
    edots[1] = 100.0 * edots[1]  # a hand asking far too much
    limits = JointLimits.unlimited(N, 0.005)
    limits = JointLimits(limits.q_min, limits.q_max, np.full(N, 3.0), 0.005)
    stack = Stack(N, limits=limits, solver=kind)
    for i, (jac, edot) in enumerate(zip(jacs, edots, strict=True)):
        stack.push(Task(LinearFeature(jac, -edot), name=f"t{i}"))
    if kind == "generated":
        stack.prepare()
    qdot = stack.solve(None, position=np.zeros(N))
    result = stack.last_clamp
    assert result is not None and not result.clamped.any()
    scales = result.level_scales
    assert scales[0] == 1.0 and 0.0 < scales[1] < 1.0
    assert np.max(np.abs(qdot)) <= 3.0 + 1e-12
    np.testing.assert_allclose(jacs[0] @ qdot, edots[0], atol=1e-9)  # the top task: exact
    # the hand: its increment scaled, q̇_2 = q̇_1 + s Δ_2, so J_2 q̇ = (1 − s) J_2 q̇_1 + s ė*_2
    top = solve_hierarchy(jacs[:1], edots[:1])
    expected = (1.0 - scales[1]) * (jacs[1] @ top) + scales[1] * edots[1]
    np.testing.assert_allclose(jacs[1] @ qdot, expected, atol=1e-8)


@pytest.mark.parametrize("kind", ["numpy", "generated"])
def test_a_task_with_its_own_rank_threshold_is_damped_near_its_singularity(kind):
    """A level with a larger σ_min damps its near-singular direction (velocity bounded),
    the level above with the default stays exact; C and numpy agree."""
    rng = np.random.default_rng(51)
    n = 12
    top = rng.normal(size=(3, n))
    hand = rng.normal(size=(3, n))
    u, _, vt = np.linalg.svd(hand, full_matrices=False)
    hand = u @ np.diag([1.0, 0.5, 1e-3]) @ vt  # nearly singular
    edots = [rng.normal(size=3), np.ones(3)]
    results = {}
    for threshold in (None, 0.1):
        stack = Stack(n, solver=kind)
        stack.push(Task(LinearFeature(top, -edots[0]), name="top"))
        stack.push(Task(LinearFeature(hand, -edots[1]), name="hand", rank_threshold=threshold))
        if kind == "generated":
            stack.prepare()
        results[threshold] = stack.solve(None)
        np.testing.assert_allclose(top @ results[threshold], edots[0], atol=1e-9)
    assert np.linalg.norm(results[None]) > 100.0  # inverted exactly: 1/σ
    assert np.linalg.norm(results[0.1]) < 50.0  # damped
    expected = solve_hierarchy(
        [top, hand], edots, options=[PinvOptions(), PinvOptions(rank_threshold=0.1)]
    )
    np.testing.assert_allclose(results[0.1], expected, atol=1e-9)


# --- several features in one level ----------------------------------------------------------


def test_a_concatenated_feature_stacks_its_parts_rows_and_shares_their_level():
    """e and J are the parts' in row order; solved as one level, neither part is projected
    into the other's null space: two conflicting 1-row tasks on the same joint share the
    error (least squares), where as two levels the first wins exactly."""
    rng = np.random.default_rng(3)
    a, b = random_jacobian(rng, 6), random_jacobian(rng, 3)
    ea, eb = rng.standard_normal(6), rng.standard_normal(3)
    both = ConcatenatedFeature([LinearFeature(a, ea), LinearFeature(b, eb)])
    np.testing.assert_array_equal(both.compute_error(None), np.concatenate([ea, eb]))
    np.testing.assert_array_equal(both.compute_jacobian(None), np.vstack([a, b]))
    assert both.dim == 9 and [s.start for s in both.slices] == [0, 6]

    row = np.zeros((1, 2))
    row[0, 0] = 1.0  # both rows drive joint 0: to +1 and to −1
    one = Stack(2)
    one.push(
        Task(
            ConcatenatedFeature([LinearFeature(row, [-1.0]), LinearFeature(row, [1.0])]),
            gain_per_s=1.0,
            name="both",
        )
    )
    two = Stack(2)
    two.push(Task(LinearFeature(row, [-1.0]), gain_per_s=1.0, name="first"))
    two.push(Task(LinearFeature(row, [1.0]), gain_per_s=1.0, name="second"))
    q = np.zeros(2)
    np.testing.assert_allclose(one.solve(q), [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(two.solve(q), [1.0, 0.0], atol=1e-9)


def test_a_concatenated_feature_needs_parts_of_one_width():
    with pytest.raises(DimensionError, match="at least one"):
        ConcatenatedFeature([])
    with pytest.raises(DimensionError, match="different columns"):
        ConcatenatedFeature([LinearFeature(np.eye(2)), LinearFeature(np.eye(3))])


def _first_too_fast_level_by_level(parts, qdot_max):
    """first_too_fast as it was written first: the partial sums level by level."""
    qdot = parts[:, 0].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(parts.shape[1] - 1):
            step = parts[:, i + 1]
            after = qdot + step
            if np.all(np.abs(after) <= qdot_max + BOUND_TOLERANCE):
                qdot = after
                continue
            room = np.where(step > 0.0, qdot_max - qdot, -qdot_max - qdot)
            ratio = np.where(step != 0.0, room / step, np.inf)
            return i, float(np.clip(np.min(ratio), 0.0, 1.0))
    return None


@pytest.mark.parametrize("seed", range(20))
def test_first_too_fast_vectorized_is_the_level_by_level_ratio_test(seed):
    """The running-sum ratio test gives the level and factor (bit for bit) of the loop over
    the levels, on random parts, speeds with infinite entries, and parts within the speeds."""
    rng = np.random.default_rng(seed)
    n, levels = 12, 6
    parts = np.asfortranarray(rng.normal(scale=0.5, size=(n, levels + 1)))
    parts[rng.random(size=parts.shape) < 0.2] = 0.0
    qdot_max = rng.uniform(0.5, 3.0, size=n)
    qdot_max[:2] = np.inf
    for scale in (1.0, 0.05):
        got = first_too_fast(parts * scale, qdot_max)
        assert got == _first_too_fast_level_by_level(parts * scale, qdot_max)
    assert first_too_fast(parts * 1e-3, qdot_max) is None


def test_a_rescaled_solve_by_apply_alone_is_the_whole_solve_bit_for_bit(compiled):
    """Other speed scales on the same factorization (``apply`` only) give the bits of a whole
    solve (``factorize`` + ``apply``) with those scales, clamped or not, for partial
    activations too, weighted and not."""
    rng = np.random.default_rng(31)
    for weighted, solver in compiled.items():
        for trial in range(20):
            jacs, edots = random_stack(rng, DIMS)
            acts = np.where(rng.uniform(size=len(DIMS)) < 0.3, rng.uniform(size=len(DIMS)), 1.0)
            mask = (rng.uniform(size=N) < 0.1 * (trial % 3)).astype(float)
            w = random_weight(rng) if weighted else None
            fill(solver, jacs, edots, acts, w, mask, rng.normal(size=N))
            scales = rng.uniform(0.0, 1.0, size=len(DIMS))
            solver.inputs["scale"][:, 0] = scales
            solver.apply()
            rescaled = (solver.output.copy(), solver.columns.copy())
            solver.evaluate()
            assert np.array_equal(rescaled[0], solver.output)
            assert np.array_equal(rescaled[1], solver.columns)


def test_the_stacks_limits_loop_reusing_its_factorization_is_the_loop_from_scratch(compiled):
    """The stack's clamping loop (a new factorization only when the clamped set changes, the
    speed scalings by ``apply`` alone) gives the q̇ of the same loop solving everything from
    scratch every time, bit for bit, with joints at their position and speed limits."""
    del compiled  # warms the cache: prepare() below is a lookup
    rng = np.random.default_rng(32)
    limits = JointLimits(-0.1 * np.ones(N), 0.1 * np.ones(N), 2.0 * np.ones(N), 0.005, 0.5)
    stack = Stack(N, weighted=True, limits=limits, solver="generated")
    features = [LinearFeature(np.zeros((m, N)), np.zeros(m)) for m in DIMS]
    for i, feature in enumerate(features):
        stack.push(Task(feature, gain_per_s=1.0, name=f"t{i}"))
    stack.prepare()
    solver = stack.generated_solver()
    rescaled = 0
    for _ in range(20):
        jacs, edots = random_stack(rng, DIMS)
        for feature, jac, edot in zip(features, jacs, edots, strict=True):
            feature.set(jac, -10.0 * edot)  # ė* = −λ e with λ = 1
        w = random_weight(rng)
        pos = rng.uniform(-0.1, 0.1, N)
        got = stack.solve(np.zeros(N), weight=w, position=pos)
        assert stack.last_clamp is not None
        rescaled += int(stack.last_clamp.level_scales.min() < 1.0)

        def from_scratch(mask, target, scales, same_clamps):
            del same_clamps
            solver.inputs["clamp_mask"][:, 0] = mask
            solver.inputs["clamp_qdot"][:, 0] = target
            solver.inputs["scale"][:, 0] = scales
            solver.evaluate()
            return solver.columns

        expected = clamping_loop(from_scratch, limits, pos, len(DIMS)).qdot
        assert np.array_equal(got, expected)
    assert rescaled > 0  # the speed scalings were exercised
