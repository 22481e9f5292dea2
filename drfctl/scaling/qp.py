"""The per-cycle scaling QP (2)-(5), solved exactly: on the previous cycle's active set where
that is still optimal, else with piqp's dense solver (set up once, updated afterwards) and
the active set its interior point points at (see :func:`solve_on_active_set`).

Decision variables x = [qdot (n); v] with v = gamma_dot. The cost is the sum of the terms
in :mod:`drfctl.scaling.terms` (pink's ``solve_ik`` shape): path tracking one cycle ahead
(2), the speed ratio R (u - v)^2, joint-velocity damping (growing near singularities) and,
for a redundant robot, the null-space posture. The bounds are the per-joint velocity box of
:class:`~drfctl.limits.JointBox` on qdot and the caps of :mod:`drfctl.scaling.caps` on v:
gamma_dot_min <= v <= min(gamma_dot_max, (t_end - gamma) / T, override) and, by default,
v <= u (``gamma_dot_below_u``: the QP is the saturation block between u and gamma_dot of
Fig. 2). Extra caps (the look-ahead envelope) compose with these.

With ``K_track`` < 1/T the QP asks that (1 - K_track T) of the present error remain one
cycle ahead instead of none: the literal one-step form of (2) (K_track >= 1/T) is a
dead-beat tracker that, once the acceleration box binds, chatters between +-qddot_max.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import piqp

from drfctl import linalg
from drfctl.errors import ProfileError, SolverError
from drfctl.limits import JointBox, default_limits
from drfctl.limits.jerk import anticipate
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.params import ScalingParams
from drfctl.robot import Robot
from drfctl.scaling.base import CycleState, FormedWhenRead, ScalerStep
from drfctl.scaling.caps import (
    BelowRequest,
    Cap,
    CapSet,
    EndOfPath,
    GammaDotMax,
    SpeedBounds,
    SpeedOverrideCap,
)
from drfctl.scaling.terms import (
    CycleContext,
    Damping,
    Objective,
    Posture,
    Residual,
    SpeedRatio,
    Term,
    Tracking,
)
from drfctl.scaling.terms.compiled import default_objective
from drfctl.stream import ControllerStream

try:  # the compiled iterations (hatch_build.py builds them at install); numpy without
    from drfctl import _kernels as _kernel
except ImportError:  # pragma: no cover - a source tree without the build step
    _kernel = None


class QPProblem(NamedTuple):
    """The assembled QP: minimise 1/2 x^T P x + c^T x subject to x_l <= x <= x_u.

    A, b: the linearised one-cycle-ahead pose error A x + b [m; rad]; objectives: each
    term's (P, c) by name (a :class:`TermObjectives` where the sum was compiled: formed
    when read); caps: each cap's bounds on v by name; sigma_min: smallest singular value of
    the tool Jacobian; gamma_dot_cap [-]: the upper bound on v; tool_position [m],
    tool_rotation: the tool pose the kinematics gave (at the cycle's q).
    """

    P: np.ndarray
    c: np.ndarray
    x_l: np.ndarray
    x_u: np.ndarray
    A: np.ndarray
    b: np.ndarray
    objectives: Mapping[str, Objective]
    caps: Mapping[str, SpeedBounds]
    sigma_min: float
    gamma_dot_cap: float
    tool_position: np.ndarray | None = None
    tool_rotation: np.ndarray | None = None


class TermObjectives(FormedWhenRead[Objective]):
    """Each term's objective of one cycle by name, in the QP's order (tracking first),
    formed from the cycle's context when first read: where the QP's P and c come from the
    compiled sum (:func:`~drfctl.scaling.terms.compiled.default_objective`), the terms'
    own arrays are made only for an inspection."""

    __slots__ = ("_context", "_residual", "_terms", "_tracking")

    def __init__(
        self, context: CycleContext, tracking: Tracking, residual: Residual, terms: Sequence[Term]
    ) -> None:
        self._context = context
        self._tracking = tracking
        self._residual = residual
        self._terms = tuple(terms)
        self._values = None

    def _form(self) -> dict[str, Objective]:
        values = {self._tracking.name: self._tracking.objective_of(self._residual)}
        values |= {term.name: term.objective(self._context) for term in self._terms}
        return values


# active-set updates tried from the previous cycle's set (or piqp's) before falling back
ACTIVE_SET_ITERATIONS = 4


class ActiveSet(NamedTuple):
    """Which bounds of x hold with equality: at_lo (x = x_l), at_up (x = x_u), (n + 1,).

    Derived (see :meth:`of`): fixed = at_lo | at_up, free = ~fixed, sign = +1 at_lo, -1
    at_up, 0 free (the optimal multipliers satisfy sign (P x + c) >= 0), n_fixed.
    """

    at_lo: np.ndarray
    at_up: np.ndarray
    fixed: np.ndarray
    free: np.ndarray
    sign: np.ndarray
    n_fixed: int

    @staticmethod
    def of(at_lo: np.ndarray, at_up: np.ndarray) -> ActiveSet:
        fixed = at_lo | at_up
        sign = at_lo.astype(float) - at_up
        return ActiveSet(at_lo, at_up, fixed, ~fixed, sign, int(fixed.sum()))


def solve_on_active_set(
    problem: QPProblem, active: ActiveSet, max_iter: int = 1
) -> tuple[np.ndarray, ActiveSet] | None:
    """The QP's exact solution and active set, found from ``active``, or None.

    The bounds in ``active`` are fixed and the reduced KKT system is solved exactly; the
    result is the optimum (P is positive definite, so the KKT conditions are sufficient)
    if it lies within the bounds and the gradient P x + c has the right sign on every
    fixed bound (round-off tolerances 1e-12). Where it does not, up to ``max_iter`` - 1
    primal-dual active-set updates follow (Hintermueller, Ito and Kunisch 2002: fix the
    bounds the solution crosses, free those whose multiplier has the wrong sign).
    """
    if _kernel is None:
        with np.errstate(invalid="ignore"):  # a singular reduced system: NaN, rejected below
            return _active_set_iterations(problem, active, max_iter)
    m = len(problem.c)
    x = np.empty(m)
    at_lo, at_up = np.empty(m, dtype=bool), np.empty(m, dtype=bool)
    try:
        found = _kernel.active_set(
            problem.P, problem.c, problem.x_l, problem.x_u, active.at_lo, active.at_up,
            max_iter, x, at_lo, at_up,
        )  # fmt: skip
    except KERNEL_ARGUMENT_ERRORS:  # a term's P or c not float64 C-contiguous: numpy
        with np.errstate(invalid="ignore"):
            return _active_set_iterations(problem, active, max_iter)
    if found == 0:
        return None
    return x, (active if found == 1 else ActiveSet.of(at_lo, at_up))


def _active_set_iterations(
    problem: QPProblem, active: ActiveSet, max_iter: int
) -> tuple[np.ndarray, ActiveSet] | None:
    """The iterations of :func:`solve_on_active_set` in numpy: the reference of the
    compiled kernel (``drfctl/_kernels.c``, the same steps) and what serves without it."""
    P, c, lo, hi = problem.P, problem.c, problem.x_l, problem.x_u
    n_all = len(c)
    lo_tol, hi_tol = lo - 1e-12, hi + 1e-12
    tol = 1e-12 * max(1.0, float(np.abs(c).max()))
    for _ in range(max_iter):
        if active.n_fixed == 0:
            x = linalg.solve(P, -c)
        else:
            fixed, free = active.fixed, active.free
            x = np.where(active.at_lo, lo, hi)
            if active.n_fixed < n_all:
                P_free = P[free]
                rhs = -(c[free] + P_free[:, fixed] @ x[fixed])
                x[free] = linalg.solve(P_free[:, free], rhs)
        g = P @ x + c
        # NaN (a singular reduced system) fails every comparison: never accepted
        inside_lo, inside_hi = x >= lo_tol, x <= hi_tol
        if (
            inside_lo.all()
            and inside_hi.all()
            and (active.n_fixed == 0 or (active.sign * g >= -tol).all())
        ):
            return np.minimum(np.maximum(x, lo), hi), active
        active = ActiveSet.of(
            (active.at_lo & (g >= -tol)) | ~inside_lo, (active.at_up & (g <= tol)) | ~inside_hi
        )
    return None


def identify_active_set(problem: QPProblem, x_ipm: np.ndarray, gap: float = 1e-4) -> ActiveSet:
    """The active set an interior-point solution points at: the bounds within ``gap`` of
    ``x_ipm`` (clipped into the box) whose gradient sign says they push back."""
    lo, hi = problem.x_l, problem.x_u
    x = np.clip(x_ipm, lo, hi)
    g = problem.P @ x + problem.c
    at_lo = (x - lo <= gap) & (g >= 0.0)
    at_up = (hi - x <= gap) & (g <= 0.0) & ~at_lo
    return ActiveSet.of(at_lo, at_up)


def default_caps(
    params: ScalingParams, stream: ControllerStream, override_hard: bool = True
) -> list[Cap]:
    """The caps of FB and DRF: gamma_dot_max, end of path, v <= u (if set), override
    (``override_hard`` False: a lift may hold gamma_dot above it while it decelerates)."""
    caps: list[Cap] = [GammaDotMax(params.gamma_dot_max), EndOfPath(stream.t_end, params.T)]
    if params.gamma_dot_below_u:
        caps.append(BelowRequest())
    caps.append(SpeedOverrideCap(hard=override_hard))
    return caps


class QPScaler:
    """Feedback trajectory scaling of (2)-(5): the scaler of FB, DRF and the envelope.

    ``caps`` are extra bounds on v added to :func:`default_caps`. ``lookahead`` (the
    envelope's choice) clips u to the cap before the QP and linearises the prediction
    about the rate the QP is about to command rather than the previous gamma_dot.
    """

    def __init__(
        self,
        robot: Robot,
        stream: ControllerStream,
        params: ScalingParams,
        box: JointBox | None = None,
        caps: Sequence[Cap] = (),
        lookahead: bool = False,
        override_hard: bool = True,
    ) -> None:
        self.robot = robot
        self.stream = stream
        self.T = params.T
        self.box = box or JointBox(default_limits(robot.limits))
        n = robot.dof
        self.n = n
        lim = robot.limits
        self.qdddot_max = lim.qdddot_max  # [rad/s^3] or None
        # with a jerk limit the joints need t_ramp [s] to reach a new acceleration
        t_ramp = 0.0 if lim.ramp_time is None else float(np.max(lim.ramp_time))
        self.tracking = Tracking(
            params.Q_pos,
            params.Q_rot,
            params.K_track,
            params.T,
            params.track_accel,
            params.track_alpha,
            t_ramp,
        )
        self.damping = Damping(n, params.damping, params.singular_sigma, params.singular_damping)
        self.terms: list[Term] = [SpeedRatio(params.R), self.damping]
        if n > 6:
            if params.posture_weight <= 0.0:
                raise ProfileError(
                    "scaling",
                    "posture_weight",
                    f"must be > 0 for a robot with {n} joints: its self-motion would never "
                    "come to rest",
                )
            posture = robot.q_posture
            q_posture = stream.q_start if posture is None else posture  # [rad]
            self.terms.append(Posture(params.posture_weight, params.posture_gain, q_posture))
        self.caps: tuple[Cap, ...] = (*default_caps(params, stream, override_hard), *caps)
        self._caps = CapSet(self.caps)
        self.gamma_dot_min = params.gamma_dot_min
        self.lookahead = lookahead
        self.second_order = bool(params.second_order)
        self.budget_us = params.solve_budget_us  # 0: no budget
        self.solver = piqp.DenseSolver()
        self.solver.settings.verbose = False
        self.solver.settings.compute_timings = True
        self.solver.settings.eps_abs = 1e-10
        self.solver.settings.eps_rel = 1e-10
        self._is_setup = False
        # exact_qp 0: the polish of drfctl before it (one active set tried, else piqp's
        # interior point), what older run logs re-run with
        self.active_set_iterations = ACTIVE_SET_ITERATIONS if params.exact_qp else 1
        self.warm_start = bool(params.warm_start and params.exact_qp)
        self._active: ActiveSet | None = None  # the last cycle's optimal active set
        self.warm_hits = 0  # cycles solved on the previous active set
        self.piqp_solves = 0  # cycles solved by piqp

    def term(self, name: str) -> Term:
        """The cost term called ``name`` (tracking, speed_ratio, damping, posture)."""
        for term in [self.tracking, *self.terms]:
            if term.name == name:
                return term
        names = [t.name for t in [self.tracking, *self.terms]]
        raise KeyError(f"no term {name!r}; terms are {names}")

    def context(self, state: CycleState, u: float, v_lin: float) -> CycleContext:
        """Kinematics (one pass) and setpoints of the cycle, linearised about ``v_lin``."""
        position, rotation, J = self.robot.fk_and_jacobian(state.q)
        t_end = self.stream.t_end
        jdot_qdot = None
        if self.second_order:
            qdot = state.qdot_prev
            jdot_qdot = self.robot.jacobian_dot(state.q, qdot) @ qdot
        return CycleContext(  # positional: a third of the keywords' cost
            state,
            u,
            v_lin,
            self.T,
            position,
            rotation,
            J,
            linalg.smallest_singular_value(J),  # sigma_min
            self.stream.setpoint(min(state.gamma + v_lin * self.T, t_end)),  # ahead
            self.stream.pose(state.gamma),  # now
            jdot_qdot,
        )

    def build(self, state: CycleState, u: float) -> QPProblem:
        """Assemble the QP of one cycle (exposed so it can be inspected and tested)."""
        bounds = self._caps.combine(state, u)
        v_up = bounds.upper
        v_lo = min(max(self.gamma_dot_min, bounds.lift), v_up)
        if self.lookahead:
            u = min(u, v_up)
            v_lin = min(max(u, v_lo), v_up)
        else:
            v_lin = state.gamma_dot_prev
        ctx = self.context(state, u, v_lin)
        terms = self.terms
        summed = default_objective(self.tracking, terms[:2], ctx)
        objectives: Mapping[str, Objective]
        if summed is not None:  # the default terms, in one compiled call: the same bits
            residual, P, c = summed
            rest = [term.objective(ctx) for term in terms[2:]]  # a redundant robot's posture
            objectives = TermObjectives(ctx, self.tracking, residual, terms)
        else:
            residual = self.tracking.residual(ctx)
            objectives = {self.tracking.name: self.tracking.objective_of(residual)}
            objectives |= {term.name: term.objective(ctx) for term in terms}
            # summed in the terms' order into fresh arrays (the terms' own stay as they are)
            first, second, *rest = objectives.values()
            P, c = first.P + second.P, first.c + second.c
        for obj in rest:  # the terms after the first two, added in turn
            P += obj.P
            c += obj.c
        box = self.box.velocity_box(state.q, state.qdot_prev, self.T, state.qddot_prev)
        lower, upper = box.lower, box.upper
        if self.qdddot_max is not None:
            lower, upper = self._anticipate(P, c, state, lower, upper, min(max(u, 0.0), v_up))
        n = self.n
        x_l, x_u = np.empty(n + 1), np.empty(n + 1)
        x_l[:n], x_l[n] = lower, v_lo
        x_u[:n], x_u[n] = upper, v_up
        return QPProblem(
            P,
            c,
            x_l,
            x_u,
            residual.A,
            residual.b,
            objectives,
            bounds.each,
            ctx.sigma_min,
            v_up,
            ctx.tool_position,
            ctx.tool_rotation,
        )

    def _anticipate(
        self,
        P: np.ndarray,
        c: np.ndarray,
        state: CycleState,
        lower: np.ndarray,
        upper: np.ndarray,
        v: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """With a jerk limit: the box narrowed by :func:`~drfctl.limits.jerk.anticipate`
        toward the joint velocities the tracking asks for, the QP's optimum without the
        joint box at gamma_dot = v (the QP looks one cycle ahead: without this it overshoots
        them by up to qddot_max t_ramp / 2)."""
        n = self.n
        wanted = np.linalg.solve(P[:n, :n], -(c[:n] + P[:n, n] * v))
        return anticipate(lower, upper, state.qdot_prev, wanted, self.qdddot_max, self.T)

    def solve(self, problem: QPProblem, cycle: int = -1) -> tuple[np.ndarray, str, float]:
        """x, status, solve time [us]: on the previous cycle's active set where that is
        still optimal (``warm_start``), else with piqp (set up once, updated afterwards)
        and polished onto the active set its solution points at."""
        t0 = time.perf_counter()
        if self._active is not None:
            found = solve_on_active_set(problem, self._active, self.active_set_iterations)
            if found is not None:
                x, self._active = found
                self.warm_hits += 1
                elapsed_us = (time.perf_counter() - t0) * 1e6
                self._check_budget(elapsed_us, cycle)
                return x, "solved", elapsed_us
        P = np.asfortranarray(problem.P)
        if self._is_setup:
            self.solver.update(P=P, c=problem.c, x_l=problem.x_l, x_u=problem.x_u)
        else:
            self.solver.setup(P, problem.c, None, None, None, None, None, problem.x_l, problem.x_u)
            self._is_setup = True
        status = self.solver.solve()
        elapsed_us = (time.perf_counter() - t0) * 1e6
        self.piqp_solves += 1
        self._active = None
        if status != piqp.PIQP_SOLVED:
            self._is_setup = False  # set the solver up afresh next cycle
            raise SolverError(cycle, str(status).removeprefix("Status."))
        x_ipm = self.solver.result.x
        if not np.all(np.isfinite(x_ipm)):
            self._is_setup = False
            raise SolverError(cycle, "non-finite solution")
        self._check_budget(elapsed_us, cycle)
        found = solve_on_active_set(
            problem, identify_active_set(problem, x_ipm), self.active_set_iterations
        )
        if found is None:
            return np.clip(x_ipm, problem.x_l, problem.x_u), "solved", elapsed_us
        x, active = found
        if self.warm_start:
            self._active = active
        return x, "solved", elapsed_us

    def _check_budget(self, elapsed_us: float, cycle: int) -> None:
        if self.budget_us and elapsed_us > self.budget_us:
            self._active = None
            raise SolverError(
                cycle, f"time budget exceeded ({elapsed_us:.0f} us > {self.budget_us:.0f} us)"
            )

    def step(self, state: CycleState, u: float) -> ScalerStep:
        problem = self.build(state, u)
        x, status, us = self.solve(problem, state.k)
        envelope = problem.caps.get("envelope")
        return ScalerStep(
            x[: self.n],  # x is this cycle's own array
            float(x[self.n]),
            status,
            us,
            problem.sigma_min,
            problem.gamma_dot_cap,
            float("nan") if envelope is None else envelope.upper,
            problem.tool_position,
            problem.tool_rotation,
        )
