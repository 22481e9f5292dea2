"""Path tracking (2): the pose error one cycle ahead, linearised, weighted by Q."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.scaling.terms.base import CycleContext, Objective

try:  # the same arithmetic compiled (drfctl/_kernels.c); numpy without
    from drfctl._kernels import tracking_residual as _residual
    from drfctl._kernels import weighted_gram as _gram
except ImportError:  # pragma: no cover - a source tree without the build step
    _residual = _gram = None


class Residual(NamedTuple):
    """The linearised one-cycle-ahead pose error A x + b [m; rad] over x = [qdot; v]."""

    A: np.ndarray
    b: np.ndarray


class Tracking:
    """||A x + b||_Q^2 with x_d(gamma + v T) - f(q + qdot T) ~= A x + b.

    Linearised about v_lin: e0 = pose error to x_d(gamma + v_lin T), d = dx_d/dgamma there,
    A = T [-J, d], b = e0 - T d v_lin - (1 - kappa) e_now. kappa = K_track T asks that
    (1 - kappa) of the present error remain one cycle ahead, and is capped by the braking
    curve v^2 / (2 a) + v t_ramp / 2 = |e| (a = track_accel [m/s^2] for the position,
    track_alpha [rad/s^2] for the angle; t_ramp [s] the jerk limit's ramp time, 0 without):
    a proportional correction alone overshoots and cycles once the acceleration limits bind
    on a large error. With a jerk limit K_track is kept below 1 / (4 t_ramp). Where the
    context carries Jdot qdot (``second_order``), the prediction of the tool one cycle ahead
    includes its second-order term, f(q + qdot T) ~= f(q) + T J qdot + T^2/2 Jdot qdot, with
    Jdot qdot taken at the previous command.
    """

    name = "tracking"

    def __init__(
        self,
        Q_pos: float,
        Q_rot: float,
        K_track: float,
        T: float,
        track_accel: float,
        track_alpha: float,
        t_ramp: float = 0.0,
    ) -> None:
        self.w = np.array([Q_pos] * 3 + [Q_rot] * 3)  # [1/m^2] x3, [1/rad^2] x3
        self.W = np.diag(self.w)
        k_track = K_track if t_ramp == 0.0 else min(K_track, 0.25 / t_ramp)
        self.kappa = min(k_track * T, 1.0)
        self.track_accel = track_accel
        self.track_alpha = track_alpha
        self.t_ramp = t_ramp

    def kernel_inputs(self, ctx: CycleContext) -> tuple:
        """The compiled residual's 15 inputs (``tracking_residual`` of drfctl/_kernels.c,
        also the first of ``qp_objective``'s): the cycle's arrays and this term's
        constants, with the two rotation errors log3(R_d R^T) [rad] from pinocchio."""
        ahead, now = ctx.ahead, ctx.now
        RT = ctx.tool_rotation.T.copy()  # contiguous: two products with it
        return (
            ctx.J, ctx.T, ctx.v_lin, ahead.position, ahead.dpos, ahead.omega, now.position,
            ctx.tool_position, pin.log3(ahead.rotation.dot(RT)),
            pin.log3(now.rotation.dot(RT)), ctx.jdot_qdot, self.kappa, self.track_accel,
            self.track_alpha, 0.5 * self.t_ramp,
        )  # fmt: skip

    def residual(self, ctx: CycleContext) -> Residual:
        n, T = ctx.n, ctx.T
        p, ahead, now = ctx.tool_position, ctx.ahead, ctx.now
        if _residual is not None:
            A, b = np.empty((6, n + 1)), np.empty(6)
            try:
                _residual(*self.kernel_inputs(ctx), A, b)
                return Residual(A, b)
            except KERNEL_ARGUMENT_ERRORS:  # a stream's setpoint as lists, float32: numpy
                pass
        RT = ctx.tool_rotation.T.copy()  # contiguous: two products with it below
        A = np.empty((6, n + 1))
        np.multiply(ctx.J, -T, out=A[:, :n])
        Td = A[:, n]
        Td[:3] = ahead.dpos
        Td[3:] = ahead.omega
        Td *= T
        b = np.empty(6)  # the pose error to x_d(gamma + v_lin T), then b
        np.subtract(ahead.position, p, out=b[:3])
        b[3:] = pin.log3(ahead.rotation.dot(RT))
        b -= Td * ctx.v_lin
        if ctx.jdot_qdot is not None:
            b -= (0.5 * T * T) * ctx.jdot_qdot
        e_now = np.empty(6)  # the present pose error, to x_d(gamma)
        np.subtract(now.position, p, out=e_now[:3])
        e_now[3:] = pin.log3(now.rotation.dot(RT))
        keep = []  # 1 - kappa of the position rows, then of the rotation rows
        half_ramp = 0.5 * self.t_ramp
        for part, accel in ((e_now[:3], self.track_accel), (e_now[3:], self.track_alpha)):
            kappa = self.kappa
            size = math.sqrt(part.dot(part))
            if size > 0.0:
                v = accel * (math.sqrt(half_ramp * half_ramp + 2.0 * size / accel) - half_ramp)
                kappa = min(kappa, T * v / size)
            keep.append(1.0 - kappa)
        k_pos, k_rot = keep
        b -= np.array((k_pos, k_pos, k_pos, k_rot, k_rot, k_rot)) * e_now
        return Residual(A, b)

    def objective_of(self, res: Residual) -> Objective:
        if _gram is not None:
            m = res.A.shape[1]
            P, c = np.empty((m, m)), np.empty(m)
            try:
                _gram(res.A, self.w, res.b, P, c)
                return Objective(P, c)
            except KERNEL_ARGUMENT_ERRORS:  # more than 15 joints: numpy
                pass
        WA = self.w[:, None] * res.A
        return Objective(res.A.T @ WA, WA.T @ res.b)

    def objective(self, ctx: CycleContext) -> Objective:
        return self.objective_of(self.residual(ctx))
