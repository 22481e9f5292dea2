"""The per-cycle scaling QP (2)-(5), solved with piqp's dense solver.

Decision variables x = [qdot (n); v] with v = gamma_dot. One cycle ahead the robot is at
q + qdot T and the path at gamma + v T; linearised about the previous gamma_dot v0,

    x_d(gamma + v T) - f(q + qdot T)  ~=  e0 + T (d (v - v0) - J qdot)  =  A x + b

with e0 the pose error to x_d(gamma + v0 T), d = dx_d/dgamma there and J the tool Jacobian,
A = T [-J, d] and b = e0 - T d v0. The cost (2) plus a small damping term is

    ||A x + b||_Q^2 + R (u - v)^2 + damping ||qdot - qdot_prev||^2

and the constraints (3)-(5) are the per-joint velocity box of :class:`JointBox` together
with gamma_dot_min <= v <= min(gamma_dot_max, (t_end - gamma) / T, override) and, by
default, v <= u (``gamma_dot_below_u``: the QP is the saturation block between u and
gamma_dot of Fig. 2). The speed override of the safety system caps v inside the QP, so the
joint limits hold while the path slows down.

With ``K_track`` < 1/T the QP asks that (1 - K_track T) of the present error remain one
cycle ahead instead of none: the literal one-step form of (2) (K_track >= 1/T) is a
dead-beat tracker that, once the acceleration box binds, chatters between +-qddot_max.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
import piqp

from drfctl.errors import ProfileError, SolverError
from drfctl.limits import JointBox, default_limits
from drfctl.limits.jerk import anticipate
from drfctl.override import gamma_dot_cap
from drfctl.profiles import ScalingParams
from drfctl.robot import Robot, pose_difference
from drfctl.scaling.base import CycleState, ScalerStep
from drfctl.stream import ControllerStream


class QPProblem(NamedTuple):
    """The assembled QP: minimise 1/2 x^T P x + c^T x subject to x_l <= x <= x_u.

    A, b: the linearised one-cycle-ahead pose error A x + b [m; rad] (for inspection).
    """

    P: np.ndarray
    c: np.ndarray
    x_l: np.ndarray
    x_u: np.ndarray
    A: np.ndarray
    b: np.ndarray


def polish(problem: QPProblem, x_ipm: np.ndarray, gap: float = 1e-4) -> np.ndarray:
    """Exact solution on the active set that the interior-point solution points at.

    An interior-point solution approaches its active bounds only to within the solver
    tolerance (seen: gamma_dot = 0.99995 for a bound u = 1). Bounds within ``gap`` are
    fixed, the reduced KKT system is solved exactly, and the result is kept only if it
    is feasible and its gradient has the right sign on every fixed bound; otherwise the
    interior-point solution, projected onto the box, is returned.
    """
    P, c, lo, hi = problem.P, problem.c, problem.x_l, problem.x_u
    x = np.clip(x_ipm, lo, hi)
    g = P @ x + c
    at_lo = (x - lo <= gap) & (g >= 0.0)
    at_up = (hi - x <= gap) & (g <= 0.0) & ~at_lo
    fixed = at_lo | at_up
    cand = np.where(at_lo, lo, np.where(at_up, hi, x))
    free = ~fixed
    if free.all():
        cand = np.linalg.solve(P, -c)
    elif free.any():
        P_free = P[free]
        rhs = -(c[free] + P_free[:, fixed] @ cand[fixed])
        cand[free] = np.linalg.solve(P_free[:, free], rhs)
    g = P @ cand + c
    tol = 1e-12 * max(1.0, float(np.abs(c).max()))
    ok = bool((cand >= lo - 1e-12).all() and (cand <= hi + 1e-12).all()) and bool(
        (g[at_lo] >= -tol).all() and (g[at_up] <= tol).all()
    )
    return np.clip(cand, lo, hi) if ok else x


class QPScaler:
    """Feedback trajectory scaling of (2)-(5): the scaler of FB and of DRF."""

    def __init__(
        self,
        robot: Robot,
        stream: ControllerStream,
        params: ScalingParams,
        box: JointBox | None = None,
    ) -> None:
        self.robot = robot
        self.stream = stream
        self.T = params.T
        self.box = box or JointBox(default_limits(robot.limits))
        n = robot.dof
        self.n = n
        self.W = np.diag([params.Q_pos] * 3 + [params.Q_rot] * 3)
        self.R = params.R
        self.damping = params.damping
        self.gamma_dot_min = params.gamma_dot_min
        self.gamma_dot_max = params.gamma_dot_max
        lim = robot.limits
        self.qdddot_max = lim.qdddot_max  # [rad/s^3] or None
        # with a jerk limit the joints need t_ramp [s] to reach a new acceleration; a
        # correction faster than that overshoots and, seen in the property test, cycles
        # for ever: the tracking gain is kept below 1 / (4 t_ramp)
        self.t_ramp = 0.0 if lim.ramp_time is None else float(np.max(lim.ramp_time))
        k_track = params.K_track if self.t_ramp == 0.0 else min(params.K_track, 0.25 / self.t_ramp)
        self.kappa = min(k_track * params.T, 1.0)
        self.track_accel = params.track_accel
        self.track_alpha = params.track_alpha
        self.budget_us = params.solve_budget_us  # 0: no budget
        self.singular_sigma = params.singular_sigma
        self.singular_damping = params.singular_damping
        self.sigma_min = float("nan")
        self.gamma_dot_cap = float("nan")
        self.saturate = bool(params.gamma_dot_below_u)
        self.posture_weight = params.posture_weight
        self.posture_gain = params.posture_gain
        posture = robot.q_posture
        self.q_posture = stream.q_start if posture is None else posture  # [rad]
        if n > 6 and self.posture_weight <= 0.0:
            raise ProfileError(
                "scaling",
                "posture_weight",
                f"must be > 0 for a robot with {n} joints: its self-motion would never come "
                "to rest",
            )
        self.solver = piqp.DenseSolver()
        self.solver.settings.verbose = False
        self.solver.settings.compute_timings = True
        self.solver.settings.eps_abs = 1e-10
        self.solver.settings.eps_rel = 1e-10
        self._is_setup = False

    def build(self, state: CycleState, u: float) -> QPProblem:
        """Assemble the QP of one cycle (exposed so it can be inspected and tested)."""
        n, T = self.n, self.T
        v0 = state.gamma_dot_prev
        t_end = self.stream.t_end
        sp = self.stream.setpoint(min(state.gamma + v0 * T, t_end))
        tool, J = self.robot.fk_and_jacobian(state.q)  # one kinematics pass per cycle
        e0 = pose_difference(tool, sp.pose)
        self.sigma_min = float(np.linalg.svd(J, compute_uv=False)[-1])
        d = sp.velocity
        A = np.empty((6, n + 1))
        A[:, :n] = -T * J
        A[:, n] = T * d
        b = e0 - T * d * v0
        e_now = pose_difference(tool, self.stream.setpoint(state.gamma).pose)
        # ask for (1 - kappa) of the present error to remain one cycle ahead, kappa capped by
        # the braking curve: closing at most at the speed v that can still stop at the path,
        # v^2 / (2 a) + v t_ramp / 2 = |e| (sqrt(2 a |e|) without a jerk limit; a
        # proportional correction alone overshoots and cycles once the joints' acceleration
        # limits bind on a large error)
        kappa = np.full(6, self.kappa)
        half_ramp = 0.5 * self.t_ramp
        for rows, accel in ((slice(0, 3), self.track_accel), (slice(3, 6), self.track_alpha)):
            size = float(np.linalg.norm(e_now[rows]))
            if size > 0.0:
                v = accel * (np.sqrt(half_ramp * half_ramp + 2.0 * size / accel) - half_ramp)
                kappa[rows] = min(self.kappa, T * v / size)
        b -= (1.0 - kappa) * e_now
        WA = self.W @ A
        P = A.T @ WA
        P[n, n] += self.R
        # damped least squares near singular configurations: extra damping grows as
        # sigma_min falls below singular_sigma, keeping the step bounded and well posed
        ratio = self.sigma_min / self.singular_sigma
        damping = self.damping + (
            self.singular_damping * (1.0 - ratio * ratio) if ratio < 1.0 else 0.0
        )
        P[np.arange(n), np.arange(n)] += damping
        c = WA.T @ b
        c[n] -= self.R * u
        c[:n] -= damping * state.qdot_prev
        if n > 6:
            self._add_posture(P, c, J, state)
        box = self.box.velocity_box(state.q, state.qdot_prev, T, state.qddot_prev)
        v_up = min(self.gamma_dot_max, max((t_end - state.gamma) / T, 0.0))
        if self.saturate:
            # the QP as the saturation block of Fig. 2: it may slow the path, not run ahead
            v_up = min(v_up, max(u, 0.0))
        v_up = min(v_up, gamma_dot_cap(state.override))  # the safety system's speed override
        self.gamma_dot_cap = v_up
        lower, upper = box.lower, box.upper
        if self.qdddot_max is not None:
            lower, upper = self._anticipate(P, c, state, lower, upper, min(max(u, 0.0), v_up))
        x_l = np.append(lower, min(self.gamma_dot_min, v_up))
        x_u = np.append(upper, v_up)
        return QPProblem(np.asfortranarray(P), c, x_l, x_u, A, b)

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

    def _add_posture(self, P: np.ndarray, c: np.ndarray, J: np.ndarray, state: CycleState) -> None:
        """The null-space posture term of a redundant robot, added to P and c in place.

        posture_weight ||N (qdot - qdot_p)||^2 with N = I - J+ J the projector onto the
        null space of the tool Jacobian and qdot_p = posture_gain gamma_dot_prev
        (q_posture - q), q_posture the robot's or else the start configuration: the
        self-motion that the pose error leaves free is drawn toward the posture, in
        proportion to the path's progress, so that the arm comes to rest with
        the path (a term in time alone would keep it moving once the path has stopped).
        """
        n = self.n
        JJt = J @ J.T + 1e-9 * np.eye(6)
        N = np.eye(n) - J.T @ np.linalg.solve(JJt, J)
        NtN = self.posture_weight * (N.T @ N)
        gain = self.posture_gain * max(state.gamma_dot_prev, 0.0)
        qdot_p = gain * (self.q_posture - state.q)
        P[:n, :n] += NtN
        c[:n] -= NtN @ qdot_p

    def solve(self, problem: QPProblem, cycle: int = -1) -> tuple[np.ndarray, str, float]:
        """Solve with piqp (set up once, updated afterwards): x, status, solve time [us]."""
        t0 = time.perf_counter()
        if self._is_setup:
            self.solver.update(P=problem.P, c=problem.c, x_l=problem.x_l, x_u=problem.x_u)
        else:
            self.solver.setup(
                problem.P, problem.c, None, None, None, None, None, problem.x_l, problem.x_u
            )
            self._is_setup = True
        status = self.solver.solve()
        elapsed_us = (time.perf_counter() - t0) * 1e6
        if status != piqp.PIQP_SOLVED:
            self._is_setup = False  # set the solver up afresh next cycle
            raise SolverError(cycle, str(status).removeprefix("Status."))
        if not np.all(np.isfinite(self.solver.result.x)):
            self._is_setup = False
            raise SolverError(cycle, "non-finite solution")
        if self.budget_us and elapsed_us > self.budget_us:
            raise SolverError(
                cycle, f"time budget exceeded ({elapsed_us:.0f} us > {self.budget_us:.0f} us)"
            )
        x = polish(problem, self.solver.result.x)
        return x, "solved", elapsed_us

    def step(self, state: CycleState, u: float) -> ScalerStep:
        problem = self.build(state, u)
        x, status, us = self.solve(problem, state.k)
        return ScalerStep(
            x[: self.n].copy(), float(x[self.n]), status, us, self.sigma_min, self.gamma_dot_cap
        )
