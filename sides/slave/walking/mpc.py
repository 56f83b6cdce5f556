"""Linear model predictive control of the CoM with the ZMP in the support polygons.

The online pattern generator of the paper's future work: instead of tracking a ZMP reference
fixed in advance (:mod:`.preview`), a quadratic program (QP) is re-solved every control cycle
(5 ms) from the measured CoM state, with the ZMP of every predicted sample constrained to the
support area of that sample (Wieber, "Trajectory free linear model predictive control for
stable walking in the presence of strong perturbations", Humanoids 2006; Herdt et al.,
"Online walking motion generation with automatic footstep placement", Adv. Robotics 2010 —
the footsteps are given here, not optimized: the planner moves them after a push by the
measured capture point instead, :mod:`.capture`). The prediction model and the QP's matrices
are :mod:`.mpc_model`'s.

Support polygons as half-planes
===============================
The support area in force at a constrained sample s is a convex polygon of K =
``MAX_SUPPORT_EDGES`` = 8 half-planes n_{s,i} · p ≤ b_{s,i} (outward unit normals; fewer edges
padded with void rows n = 0, b = +∞, so that the QP keeps one shape: the geometry in
:mod:`.support`, the padding in :mod:`.mpc_model`). Shrinking every offset by the safety
margin μ keeps exactly the points at least μ inside the convex polygon. The ZMP reference is
the feet's centre.

QP per control cycle: the samples' ZMPs as the variables
=========================================================
P_zu is invertible, so the N samples' ZMPs Z (per axis) are as good variables as the jerks
(Dimitrov et al., "An optimized linear model predictive control solver for online walking
motion generation", ICRA 2009): with f = P_zx x̂ (the ZMPs with zero jerk) and Q = P_zu⁻¹,

    U = Q (Z − f),

and over Z = (Z_x, Z_y) the QP of Wieber's cost

    minimize   ½ α ‖U‖² + ½ γ ‖Z − Z_ref‖²        (per axis, summed over x and y)
    subject to n_{s,i} · p_s ≤ b_{s,i} − μ          (every constrained instant s, every i)

is, per axis (x shown),

    H = blockdiag(α QᵀQ + γ I, same),     g_x = −(α QᵀQ f_x + γ Z_ref,x),

with Z_ref the areas' centres at the sample times (α = 1e-6, γ = 1: the preview controller's
R and Q, so the ZMP tracks the feet's centres as the preview does). The constrained
instants' ZMPs are affine in Z:

- the sample k: p = Z[k] itself;
- the control instant t + dt: u_0 = (Z[0] − f[0]) / P_zu[0, 0] (P_zu lower triangular), so
  p(t + dt) = C A_dt x̂ + C B_dt u_0 = D x̂ + r Z[0], r = C B_dt / P_zu[0, 0],
  D = C A_dt − r P_zx[0].

So, with p_s = D_s x̂ + r_s Z[σ(s)] (D_s = 0, r_s = 1, σ(s) = k for the sample k), the row
(s, i) of A is r_s n_{s,i,x} at the column of Z_x[σ(s)] and r_s n_{s,i,y} at that of
Z_y[σ(s)] (2 nonzeros), and

    lba = −∞,   uba[(s, i)] = b_{s,i} − μ − n_{s,i} · (D_s x̂_x, D_s x̂_y) .

H is constant (built once, well conditioned: γ I dominates); A follows the polygons' normals
(the footprints' yaws), g and uba the measured state, every cycle. A's shape and sparsity
never change, as ``casadi.conic(..., "daqp", ...)`` requires; the QP is passed through
CasADi's buffers (no conversion to DM per cycle: for the ~600 numbers of A, g and the bounds
it would cost more than DAQP). The jerks applied are then U = Q (Z* − f). With the yaws 0 and
the feet side by side the rows reduce to the former boxes lo ≤ Z_x, Z_y ≤ hi.

Starting from rest needs an initial double support at least as long as the horizon, or the
first single support cannot be prepared for (DESIGN §8).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sides.slave.sot.solvers import bind_buffer
from sides.slave.walking.mpc_model import (
    MpcConfig,
    MpcOutput,
    QpSampling,
    ZmpOffsets,
    padded_schedule,
    predicted_states,
    prediction_matrices,
    qp_sampling,
)
from sides.slave.walking.preview import (
    ACC,
    DEFAULT_COM_HEIGHT_M,
    POS,
    STATE_DIM,
    VEL,
    XY_DIM,
    FloatArray,
    _finite_array,
    cart_table,
)
from sides.slave.walking.stabilizer import STANDARD_GRAVITY_M_S2, check_positive
from sides.slave.walking.support import (
    HALF,
    MAX_SUPPORT_EDGES,
    HalfPlanes,
    Support,
    SupportPolygon,
)

LOGGER = logging.getLogger(__name__)

TIME_TOL_S: float = 1e-9
"""An area starting this close after an instant is in force at it (t + dt, summed in floating
point, would otherwise miss a change at exactly t + dt) [s]."""
DAQP_SUCCESS_MIN_STATUS: int = 1
"""DAQP's exit flags: 1 optimal, 2 soft optimal; ≤ 0 infeasible, cycling, unbounded, ...."""
BOUNDARY_FRACTION: float = 0.5
"""A sample within this fraction of dt of a support phase change is at the change: it gets
the smaller of the two areas either side (module docstring)."""


class CartTableMpc:
    """The CoM of the walking humanoid by linear MPC, re-solved every control period.

    Each :meth:`step` (optionally) resets the state to the measured CoM, solves the QP of the
    module docstring for the 2m jerks and integrates the first jerk of each axis over the
    control period dt. If DAQP reports failure the previous solution, shifted by the time
    elapsed since it was computed, is used instead (``infeasible_count`` counts those cycles).
    """

    def __init__(
        self,
        com_xy_m: ArrayLike,
        com_height_m: float = DEFAULT_COM_HEIGHT_M,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        config: MpcConfig | None = None,
    ) -> None:
        """At rest at ``com_xy_m`` [m] (world x, y), with the CoM at ``com_height_m``."""
        if config is None:
            config = MpcConfig()
        if not isinstance(config, MpcConfig):
            raise ValueError(f"config must be an MpcConfig, got {type(config).__name__}")
        self.config = config
        self.com_height_m = check_positive(com_height_m, "com_height_m")
        self.gravity_m_s2 = check_positive(gravity_m_s2, "gravity_m_s2")
        self._state = np.zeros((STATE_DIM, XY_DIM))
        self._state[POS] = _finite_array(com_xy_m, (XY_DIM,), "com_xy_m")

        self.intervals_s = config.intervals_s()
        self._sample_offsets_s = np.cumsum(self.intervals_s)
        self.matrices = prediction_matrices(self.intervals_s, com_height_m, gravity_m_s2)
        self._a_dt, self._b_dt, self._c = cart_table(
            config.control_period_s, com_height_m, gravity_m_s2
        )
        m = self.intervals_s.size
        self.n_jerks = m
        self._first_steps = config.first_interval_steps()
        self._samplings: dict[int, QpSampling] = {}
        base = self._sampling(self._first_steps)  # the regular grid: N × T_mpc
        self._h = ca.DM(base.hessian)
        n_samples = base.sample_of_row.size
        self.n_constraint_rows = n_samples * MAX_SUPPORT_EDGES
        """S · K rows of A: K half-planes per constrained sample."""
        # A's nonzeros: row (s, i) has r_s n_x at column σ(s) and r_s n_y at m + σ(s).
        rows = np.repeat(np.arange(self.n_constraint_rows), XY_DIM)
        columns = np.repeat(base.sample_of_row, MAX_SUPPORT_EDGES * XY_DIM)
        columns = columns + np.tile([0, m], self.n_constraint_rows)
        self._a_sparsity = ca.Sparsity.triplet(
            self.n_constraint_rows, XY_DIM * m, rows.tolist(), columns.tolist()
        )
        self._a_order = np.lexsort((rows, columns))  # (s, i, axis) order → CasADi's (CCS)
        self._solver = ca.conic(
            "mpc",
            "daqp",
            {"h": self._h.sparsity(), "a": self._a_sparsity},
            {"error_on_fail": False},
        )
        # Called through CasADi's buffers (nonzeros read and written in place): converting
        # the ~600 numbers of A, g and the bounds to DM each cycle would cost more than DAQP.
        self._qp_in = {
            name: np.zeros(self._solver.nnz_in(i)) for i, name in enumerate(self._solver.name_in())
        }
        self._qp_out = {
            name: np.zeros(self._solver.nnz_out(i))
            for i, name in enumerate(self._solver.name_out())
        }
        self._qp_in["h"][:] = base.hessian.ravel(order="F")  # dense: CasADi's column order
        self._qp_in["lba"][:] = -np.inf
        self._qp_in["lbx"][:] = -np.inf
        self._qp_in["ubx"][:] = np.inf
        self._qp_buffer, self._qp_evaluate = bind_buffer(
            self._solver, list(self._qp_in.values()), list(self._qp_out.values())
        )
        self._schedule: list[SupportPolygon] = []
        self._starts_s = np.zeros(0)
        self._centres = np.zeros((0, XY_DIM))
        self._normals = np.zeros((0, MAX_SUPPORT_EDGES, XY_DIM))
        self._offsets = np.zeros((0, MAX_SUPPORT_EDGES))
        self._areas = np.zeros(0)
        self._ends_s = np.zeros(0)
        self._ramp_from = np.zeros((0, XY_DIM))
        self._ramp_to = np.zeros((0, XY_DIM))
        self._ramp_step = np.zeros((0, XY_DIM))
        """Each area's ramp to − from (2,) [m] (:meth:`_references`)."""
        self._durations_s = np.zeros(0)
        """Each area's max(t_end − t_start, ``TIME_TOL_S``) [s] (:meth:`_references`)."""
        self._row_offsets = np.zeros((base.constraint_offsets_s.size, XY_DIM))
        """Δ at this cycle's constrained instants (S, 2) [m] (:meth:`step`)."""
        self.last_zmp_offsets_m = self._row_offsets.copy()
        """Δ of the last cycle's constrained instants (S, 2) [m] (zero without zmp_offsets)."""
        self._plan: FloatArray | None = None
        self._plan_offsets_s = base.sample_offsets_s
        self._plan_t_s = 0.0
        self.last_solve_s = math.nan
        """Wall time of the last QP call (A from the normals, the buffers, DAQP) [s]."""
        self.solve_times_s: list[float] = []
        """Wall time of every QP call [s]."""
        self.infeasible_count = 0
        """Cycles where DAQP failed (with the fallback margin too, if any) and the shifted
        previous plan was applied."""
        self.relaxed_count = 0
        """Cycles solved only with ``MpcConfig.fallback_margin_m`` (not counted above)."""
        self.last_margin_m = config.safety_margin_m
        """The margin μ of the last cycle's applied solution [m]."""
        self.last_first_interval_s = base.sample_offsets_s[0]
        """T_0 of the last cycle's QP (shorter than T_mpc when aligned to a phase change) [s]."""
        self.last_feasible = True
        """Whether the last cycle's QP was solved."""
        self.last_status = DAQP_SUCCESS_MIN_STATUS
        """DAQP's exit flag of the last cycle."""

    @property
    def state(self) -> FloatArray:
        """The cart-table state (3, 2): rows c, ċ, c̈; columns x, y (a copy)."""
        return self._state.copy()

    @property
    def zmp_m(self) -> FloatArray:
        """The model ZMP c − (z_c/g) c̈ (2,) [m] of the current state."""
        return self._c @ self._state

    def set_supports(self, schedule: Sequence[Support]) -> None:
        """Set the support areas (ordered by start time; e.g. :func:`support_schedule`):
        :class:`SupportPolygon` of 3 to ``MAX_SUPPORT_EDGES`` edges, or
        :class:`SupportRectangle` (converted).

        A sample time is given the last area started at or before it: the first holds
        before the schedule starts, the last after it ends.
        """
        padded = padded_schedule(schedule)
        polygons, times, centres = padded.polygons, padded.times_s, padded.centres_m
        normals, offsets = padded.normals, padded.offsets_m
        n = len(polygons)
        self._schedule = polygons
        self._starts_s = times[:, 0]
        self._areas = padded.areas_m2
        # The ZMP reference: the area's centre, except in a double support between two
        # single supports (an area larger than both neighbours): from the previous area's
        # centre to the next one's, linearly over the area's time (as the preview's).
        self._ramp_from, self._ramp_to = centres.copy(), centres.copy()
        self._ends_s = times[:, 1]
        sizes = self._areas.tolist()  # a handful of areas: compared as Python floats
        for j in range(1, n - 1):
            if sizes[j] > sizes[j - 1] and sizes[j] > sizes[j + 1]:
                self._ramp_from[j] = centres[j - 1]
                self._ramp_to[j] = centres[j + 1]
        # per area, as _references used them per sample (the same operations, done once)
        self._ramp_step = self._ramp_to - self._ramp_from
        self._durations_s = np.maximum(self._ends_s - self._starts_s, TIME_TOL_S)
        self._centres, self._normals, self._offsets = centres, normals, offsets

    def _indices(self, times_s: ArrayLike) -> NDArray[np.intp]:
        """The schedule's area in force at each of ``times_s``."""
        if not self._schedule:
            raise RuntimeError("set_supports() must be called before using the generator")
        times = np.atleast_1d(np.asarray(times_s, dtype=np.float64)) + TIME_TOL_S
        # max(·, 0) on integers: np.clip(·, 0, None)'s result without its wrappers
        return np.maximum(self._starts_s.searchsorted(times, side="right") - 1, 0)

    def regions_at(self, times_s: ArrayLike) -> tuple[FloatArray, HalfPlanes]:
        """The ZMP references (n, 2) [m] (the areas' centres) and the margin-shrunk support
        polygons (:class:`HalfPlanes`) at ``times_s``."""
        idx = self._indices(times_s)
        shrunk = self._offsets[idx] - self.config.safety_margin_m  # +∞ stays +∞
        return self._centres[idx], HalfPlanes(self._normals[idx], shrunk)

    rectangles_at = regions_at
    """The former name of :meth:`regions_at` (its first element, the centres, unchanged)."""

    def centre_at(self, t_s: float) -> FloatArray:
        """The ZMP reference (2,) [m] at ``t_s``: the centre of the area in force then
        (:meth:`regions_at`'s first row, without the half-planes; a copy)."""
        return self._centres[int(self._indices(t_s)[0])].copy()

    def region_at(self, t_s: float) -> SupportPolygon:
        """The support polygon (unshrunk) in force at ``t_s``."""
        return self._schedule[int(self._indices(t_s)[0])]

    rectangle_at = region_at
    """The former name of :meth:`region_at`."""

    def _sampling(self, first_steps: int) -> QpSampling:
        """The QP's matrices with T_0 = min(j · dt, T_mpc), j = ``first_steps`` (cached: J
        of them at most; :func:`.mpc_model.qp_sampling`)."""
        cached = self._samplings.get(first_steps)
        if cached is not None:
            return cached
        cfg = self.config
        first = min(first_steps * cfg.control_period_s, cfg.mpc_period_s)
        if first_steps >= self._first_steps:
            first = cfg.mpc_period_s
        sampling = qp_sampling(cfg, first, self.com_height_m, self.gravity_m_s2)
        self._samplings[first_steps] = sampling
        return sampling

    def _first_steps_at(self, t_s: float) -> int:
        """j of T_0 = j · dt at ``t_s``: the next phase change (the next area's start after
        t + dt / 2) on a sample instant, t + T_0 + k T_mpc; J (T_0 = T_mpc) without a
        change ahead."""
        dt = self.config.control_period_s
        later = self._starts_s[self._starts_s > t_s + BOUNDARY_FRACTION * dt]
        if later.size == 0:
            return self._first_steps
        ahead = float(later[0]) - t_s
        steps = round((ahead % self.config.mpc_period_s) / dt)
        if steps <= 0 or steps >= self._first_steps:
            return self._first_steps
        return int(steps)

    def _instant_indices(
        self, control_s: float, times_s: FloatArray
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The areas of the constrained instants — the one in force at ``control_s`` (t + dt),
        then the samples' — and the samples' alone. A sample at a phase change (within dt/2)
        gets the smaller of the areas just before and just after it: for the nested areas of a
        walk (a sole inside the hull of both), their intersection. One search over the samples
        ∓ dt/2 and t + dt (elementwise: the same indices as three searches)."""
        half = BOUNDARY_FRACTION * self.config.control_period_s
        n = times_s.size
        found = self._indices(np.concatenate([times_s - half, times_s + half, [control_s]]))
        before, after = found[:n], found[n : 2 * n]
        samples = np.where(self._areas[before] < self._areas[after], before, after)
        return np.concatenate([found[2 * n :], samples]), samples

    def _references(self, times_s: FloatArray, idx: NDArray[np.intp]) -> FloatArray:
        """The ZMP references (n, 2) at ``times_s`` in the areas ``idx``: their centres, or
        the linear ramp of a double support (:meth:`set_supports`)."""
        share = ((times_s - self._starts_s[idx]) / self._durations_s[idx]).clip(0.0, 1.0)
        return self._ramp_from[idx] + share[:, None] * self._ramp_step[idx]

    def _solve(self, t_s: float, margin_m: float, sampling: QpSampling) -> FloatArray | None:
        """The 2m jerks (x then y) of the QP at ``t_s`` with the margin μ = ``margin_m``, or
        None if DAQP failed."""
        cfg = self.config
        sample_times = t_s + sampling.sample_offsets_s
        area_idx, sample_idx = self._instant_indices(t_s + cfg.control_period_s, sample_times)
        # Δ of the samples: the constrained instants less t + dt (if constrained)
        sample_delta = self._row_offsets[-sampling.sample_offsets_s.size :]
        centres = self._references(sample_times, sample_idx) - sample_delta
        free = sampling.pzx @ self._state  # (N, 2) f: the samples' ZMPs with zero jerk
        gradient = -(sampling.jerk_cost @ free + sampling.zmp_weights[:, None] * centres)
        normals = self._normals[area_idx]  # (S, K, 2)
        # n · (p + Δ) ≤ b − μ (+∞ stays +∞: the void rows' normals are 0)
        offsets = (
            self._offsets[area_idx] - margin_m - np.einsum("skj,sj->sk", normals, self._row_offsets)
        )
        if sampling.sample_offsets_s[0] <= cfg.control_period_s + TIME_TOL_S:
            offsets[0] = np.inf  # t + dt is the sample 0 itself: its rows are void
        state_part = sampling.row_state @ self._state  # (S, 2): D_s x̂
        upper = offsets - np.einsum("skj,sj->sk", normals, state_part)
        start = time.perf_counter()
        qp = self._qp_in
        values = (sampling.row_scale[:, None, None] * normals).ravel()
        qp["uba"][:] = upper.ravel()
        np.take(values, self._a_order, out=qp["a"])
        qp["g"][:] = gradient.T.ravel()
        qp["h"][:] = sampling.hessian.ravel(order="F")
        try:
            self._qp_evaluate()
            status = int(self._qp_buffer.stats()["return_status"])
        except RuntimeError as error:  # CasADi's ill-posed-problem checks
            LOGGER.warning("MPC QP at t = %.3f s raised: %s", t_s, error)
            status = 0
        self.last_solve_s = time.perf_counter() - start
        self.solve_times_s.append(self.last_solve_s)
        self.last_status = status
        if status < DAQP_SUCCESS_MIN_STATUS:
            return None
        zmps = self._qp_out["x"].reshape(XY_DIM, self.n_jerks).T
        jerks = (sampling.pzu_inv @ (zmps - free)).T.ravel()  # U = Q (Z − f), x then y
        return jerks if np.isfinite(jerks).all() else None

    def predicted_com(self, t_s: float, times_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The CoM (n, 2) [m] and its acceleration (n, 2) [m/s²] at ``times_s`` (increasing,
        after ``t_s``) from the current state under the previous plan's jerks
        (:meth:`_shifted_plan_jerk`, each interval's jerk taken at its middle; zero before
        any plan): x_{j+1} = A(T_j) x_j + B(T_j) u_j, the exact cart-table."""
        times = np.asarray(times_s, dtype=np.float64).tolist()
        return predicted_states(
            self._state,
            float(t_s),
            times,
            self._shifted_plan_jerks,
            (self.com_height_m, self.gravity_m_s2),
            TIME_TOL_S,
        )

    def _shifted_plan_jerks(self, times_s: Sequence[float]) -> FloatArray:
        """The previous plan's jerks (n, 2) in force at each of ``times_s``: the interval k of
        t − t_plan found by one search over all of them (zero before any plan and past its
        horizon)."""
        jerks = np.zeros((len(times_s), XY_DIM))
        if self._plan is None:
            return jerks
        shifted = np.asarray(times_s, dtype=np.float64) - self._plan_t_s
        k = self._plan_offsets_s.searchsorted(shifted, side="right")
        inside = k < self.n_jerks
        jerks[inside] = self._plan.reshape(XY_DIM, self.n_jerks)[:, k[inside]].T
        return jerks

    def _shifted_plan_jerk(self, t_s: float) -> FloatArray:
        """The previous plan's jerk (2,) in force at ``t_s`` (zero past its horizon)."""
        return self._shifted_plan_jerks([t_s])[0]

    def step(
        self,
        t_s: float,
        measured_com_xy: ArrayLike | None = None,
        measured_com_vel_xy: ArrayLike | None = None,
        safety_margin_m: float | None = None,
        zmp_offsets: ZmpOffsets | ArrayLike | None = None,
    ) -> MpcOutput:
        """Advance from ``t_s`` to ``t_s`` + dt; return the state and model ZMP at t_s + dt.

        ``measured_com_xy`` [m] and ``measured_com_vel_xy`` [m/s], if given, replace the CoM
        position / velocity of the state first (the acceleration stays the model's).
        ``safety_margin_m`` [m], if given, is this cycle's margin μ instead of the config's
        (e.g. a smaller one while recovering from a push). If the QP is infeasible it is
        solved again with ``MpcConfig.fallback_margin_m`` when that is smaller
        (``relaxed_count``), and if that fails too the previous plan is applied
        (``infeasible_count``).

        ``zmp_offsets``, if given, is Δ of :data:`ZmpOffsets`: the robot's ZMP at the
        constrained instant s is p_s + Δ_s (e.g. the multibody ZMP of the swinging legs less
        the cart-table's), Δ_s evaluated on the CoM the previous plan predicts there
        (:meth:`predicted_com`; Δ depends on it only weakly). The QP then keeps p_s + Δ_s in
        the shrunk polygon and tracks p_k + Δ_k to the reference:

            n_{s,i} · p_s ≤ b_{s,i} − μ − n_{s,i} · Δ_s,     ‖Z − (Z_ref − Δ)‖² .

        ``zmp_offsets`` may also be a constant Δ (2,) [m], the same at every instant: then no
        CoM is predicted for it (the same Δ_s as a callable returning it on every row).
        """
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        margin = self.config.safety_margin_m
        if safety_margin_m is not None:
            margin = float(safety_margin_m)
            smallest_half_m = HALF * min(self.config.sole_length_m, self.config.sole_width_m)
            if not (math.isfinite(margin) and 0.0 <= margin < smallest_half_m):
                raise ValueError(
                    f"safety_margin_m must be in [0, {smallest_half_m}), got {safety_margin_m!r}"
                )
        if measured_com_xy is not None:
            self._state[POS] = _finite_array(measured_com_xy, (XY_DIM,), "measured_com_xy")
        if measured_com_vel_xy is not None:
            self._state[VEL] = _finite_array(measured_com_vel_xy, (XY_DIM,), "measured_com_vel_xy")
        sampling = self._sampling(self._first_steps_at(t))
        self.last_first_interval_s = float(sampling.sample_offsets_s[0])
        self._row_offsets = np.zeros((sampling.constraint_offsets_s.size, XY_DIM))
        if zmp_offsets is not None:
            if callable(zmp_offsets):
                times = t + sampling.constraint_offsets_s
                com, acc = self.predicted_com(t, times)
                delta = np.asarray(zmp_offsets(times, com, acc), dtype=np.float64)
            else:
                constant = np.asarray(zmp_offsets, dtype=np.float64)
                if constant.shape != (XY_DIM,):
                    raise ValueError(f"zmp_offsets must be a callable or a ({XY_DIM},) offset")
                delta = np.empty_like(self._row_offsets)
                delta[:] = constant  # Δ_s = Δ on every row
            if delta.shape != self._row_offsets.shape or not np.isfinite(delta).all():
                raise ValueError(f"zmp_offsets must give finite {self._row_offsets.shape} offsets")
            self._row_offsets = delta
        self.last_zmp_offsets_m = self._row_offsets.copy()
        jerks = self._solve(t, margin, sampling)
        fallback = self.config.fallback_margin_m
        if jerks is None and fallback is not None and fallback < margin:
            jerks = self._solve(t, fallback, sampling)
            if jerks is not None:
                self.relaxed_count += 1
                margin = fallback
        if jerks is None:
            self.infeasible_count += 1
            log = LOGGER.warning if self.last_feasible else LOGGER.debug  # once per streak
            self.last_feasible = False
            log(
                "MPC QP infeasible at t = %.3f s (DAQP status %d): applying the previous plan",
                t,
                self.last_status,
            )
            jerk = self._shifted_plan_jerk(t)
        else:
            self.last_feasible = True
            self.last_margin_m = margin
            self._plan, self._plan_t_s = jerks, t
            self._plan_offsets_s = sampling.sample_offsets_s
            jerk = jerks.reshape(XY_DIM, self.n_jerks)[:, 0].copy()
        self._state = self._a_dt @ self._state + np.outer(self._b_dt, jerk)
        return MpcOutput(
            self._state[POS].copy(),
            self._state[VEL].copy(),
            self._state[ACC].copy(),
            self.zmp_m,
        )
