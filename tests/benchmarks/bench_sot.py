"""Solve time of a robot-like Stack of Tasks: the generated C against the numpy reference.

    .venv/bin/python tests/benchmarks/bench_sot.py [--calls 10000]

The stack is the slave robot's (n = 36: 6 free-flyer + 30 joints): feet 12, CoM 3, waist 3,
chest 3, right and left hand heights 1 + 1 (on here; off while standing, which costs the same),
right and left hands 6 + 6, head 3, gripper 2, posture 28 (the hands and the levels
below them by damped least squares), weighted by a random SPD W (the inertia A in
the robot), with joint limits as the top level. Each call is timed from filled buffers to q̇
(the generated solver: one ctypes call; numpy: ``solve_hierarchy``). Random inputs change
every call. Rows: the generated solver's one solve (no joint at a bound, the nominal case);
the whole limits loop with three joints at a limit (its solves, clampings and speed
scalings, and its Python);
numpy. Prints p50 and p99 over ``--calls`` calls, and the largest |q̇_C − q̇_numpy|.
Target: p99 ≤ 0.2 ms for the generated solver's solve.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sides.slave.sot import (  # noqa: E402
    JointLimits,
    SolverStructure,
    clamping_loop,
    load_solver,
    solve_hierarchy,
)

N_DOF = 36
LEVELS: dict[str, int] = {
    "feet": 12,
    "com": 3,
    "waist": 3,
    "chest": 3,
    "right_height": 1,
    "left_height": 1,
    "right_hand": 6,
    "left_hand": 6,
    "head": 3,
    "gripper": 2,
    "posture": 28,
}
#: λ of the levels solved by damped least squares, as the robot site's (0: exact).
DAMPINGS: dict[str, float] = {
    "right_hand": 0.02,
    "left_hand": 0.02,
    "head": 0.05,
    "gripper": 0.05,
    "posture": 0.05,
}
TARGET_P99_MS = 0.2
INPUT_SETS = 64  # distinct random inputs cycled through


def percentiles_ms(samples_s: list[float]) -> tuple[float, float]:
    """(p50, p99) in milliseconds."""
    arr = np.asarray(samples_s) * 1e3
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99))


def main() -> int:
    """Run the benchmark; exit status 0 (the numbers are the result)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=10_000)
    args = parser.parse_args()
    dims = tuple(LEVELS.values())
    rng = np.random.default_rng(0)
    dampings = tuple(DAMPINGS.get(name, 0.0) for name in LEVELS)
    structure = SolverStructure(N_DOF, dims, weighted=True, limited=True, level_dampings=dampings)
    options = structure.level_options()
    start = time.perf_counter()
    solver = load_solver(structure)
    print(
        f"solver {structure.key()}: {solver.backend}, loaded/compiled in "
        f"{time.perf_counter() - start:.1f} s"
    )
    q_min = np.r_[np.full(6, -np.inf), np.full(30, -2.0)]
    limits = JointLimits(q_min, -q_min, np.full(N_DOF, 5.0), 0.005)
    sets = []
    for _ in range(INPUT_SETS):
        jacs = [rng.normal(size=(m, N_DOF)) / np.sqrt(N_DOF) for m in dims]
        jacs[-1] = np.eye(N_DOF)[8:]
        a = rng.normal(size=(N_DOF, N_DOF))
        sets.append((jacs, [rng.normal(size=m) for m in dims], a @ a.T / N_DOF + np.eye(N_DOF)))
    buf = solver.inputs
    stacked = [(np.vstack(j), np.concatenate(e), w) for j, e, w in sets]
    times_c, times_np, worst = [], [], 0.0
    for k in range(args.calls):
        jac, edot, w = stacked[k % INPUT_SETS]
        buf["jacobian"][:] = jac
        buf["edot"][:, 0] = edot
        buf["weight"][:] = w
        buf["clamp_mask"][:, 0] = 0.0
        buf["scale"][:, 0] = 1.0
        t0 = time.perf_counter()
        out = solver.evaluate()
        times_c.append(time.perf_counter() - t0)
        if k < INPUT_SETS:
            jacs, edots, _ = sets[k]
            ref = solve_hierarchy(jacs, edots, weight=w, options=options)  # nothing clamped
            worst = max(worst, float(np.max(np.abs(out - ref))))

    def solve(
        mask: np.ndarray, target: np.ndarray, scales: np.ndarray, same_clamps: bool
    ) -> np.ndarray:
        buf["scale"][:, 0] = scales
        if not same_clamps:  # only the scales changed: the factorization stands
            buf["clamp_mask"][:, 0] = mask
            buf["clamp_qdot"][:, 0] = target
            solver.factorize()
        solver.apply()
        return solver.columns

    at_limit = np.zeros(N_DOF)
    at_limit[[8, 20, 30]] = limits.q_max[[8, 20, 30]]  # three joints at their upper limit
    times_loop, solves = [], []
    for k in range(args.calls):
        jac, edot, w = stacked[k % INPUT_SETS]
        buf["jacobian"][:] = jac
        buf["edot"][:, 0] = edot
        buf["weight"][:] = w
        t0 = time.perf_counter()
        result = clamping_loop(solve, limits, at_limit, len(dims))
        times_loop.append(time.perf_counter() - t0)
        solves.append(result.solves)
        if k < INPUT_SETS:
            jacs, edots, _ = sets[k]
            ref = solve_hierarchy(
                jacs, edots, weight=w, options=options, limits=limits, position=at_limit
            )
            worst = max(worst, float(np.max(np.abs(result.qdot - ref))))
    for k in range(args.calls):
        jacs, edots, w = sets[k % INPUT_SETS]
        t0 = time.perf_counter()
        solve_hierarchy(jacs, edots, weight=w, options=options, limits=limits, position=at_limit)
        times_np.append(time.perf_counter() - t0)
    print(f"stack {dict(LEVELS)} over n = {N_DOF}, weighted, limited; {args.calls} calls")
    rows = (
        (f"generated ({solver.backend}), one solve", times_c),
        (f"clamping loop, 3 at a limit ({np.mean(solves):.1f} solves)", times_loop),
        ("numpy, clamping loop", times_np),
    )
    for label, samples in rows:
        p50, p99 = percentiles_ms(samples)
        print(f"  {label:42s} p50 {p50:.3f} ms   p99 {p99:.3f} ms")
    p99_c = percentiles_ms(times_c)[1]
    verdict = "meets" if p99_c <= TARGET_P99_MS else "misses"
    print(f"  target p99 ≤ {TARGET_P99_MS} ms: {verdict}; max |q̇_C − q̇_numpy| = {worst:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
