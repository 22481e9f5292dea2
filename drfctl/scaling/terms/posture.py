"""Null-space posture of a redundant robot (more than six joints)."""

from __future__ import annotations

import numpy as np

from drfctl.scaling.terms.base import CycleContext, Objective, zeros


class Posture:
    """posture_weight ||N (qdot - qdot_p)||^2, N = I - J+ J the null-space projector of the
    tool Jacobian, qdot_p = posture_gain gamma_dot_prev (q_posture - q) [rad/s].

    The self-motion the pose error leaves free is drawn toward ``q_posture`` [rad] in
    proportion to the path's progress, so the arm comes to rest with the path (a term in
    time alone would keep it moving once the path has stopped). weight [s^2/rad^2],
    gain [1/s]. No weight on any tool motion: J times the Hessian is zero.
    """

    name = "posture"

    def __init__(self, weight: float, gain: float, q_posture: np.ndarray) -> None:
        self.weight = weight
        self.gain = gain
        self.q_posture = q_posture

    def objective(self, ctx: CycleContext) -> Objective:
        n, J, state = ctx.n, ctx.J, ctx.state
        JJt = J @ J.T + 1e-9 * np.eye(6)
        N = np.eye(n) - J.T @ np.linalg.solve(JJt, J)
        NtN = self.weight * (N.T @ N)
        qdot_p = self.gain * max(state.gamma_dot_prev, 0.0) * (self.q_posture - state.q)
        obj = zeros(n)
        obj.P[:n, :n] = NtN
        obj.c[:n] = -(NtN @ qdot_p)
        return obj
