"""Joint-velocity damping, growing near singular configurations (damped least squares)."""

from __future__ import annotations

import numpy as np

from drfctl.scaling.terms.base import CycleContext, Objective, read_only


class Damping:
    """d ||qdot - qdot_prev||^2 with d = damping + singular_damping (1 - (s / s0)^2) below
    s0 = singular_sigma (s = sigma_min of the tool Jacobian), damping [s^2/rad^2]: the step
    stays bounded and the QP well posed at a singularity."""

    name = "damping"

    def __init__(
        self, n: int, damping: float, singular_sigma: float, singular_damping: float
    ) -> None:
        self.damping = damping
        self.singular_sigma = singular_sigma
        self.singular_damping = singular_damping
        self.joints = np.diag(np.append(np.ones(n), 0.0))  # I on the n joints, 0 on v
        self._P: tuple[float, np.ndarray] | None = None  # the last weight's P (read-only)

    def weight(self, sigma_min: float) -> float:
        """The damping weight d [s^2/rad^2] at smallest singular value ``sigma_min``."""
        ratio = sigma_min / self.singular_sigma
        extra = self.singular_damping * (1.0 - ratio * ratio) if ratio < 1.0 else 0.0
        return self.damping + extra

    def objective(self, ctx: CycleContext) -> Objective:
        n = ctx.n
        d = self.weight(ctx.sigma_min)
        if self._P is None or self._P[0] != d:  # d changes only near a singularity
            self._P = (d, read_only(d * self.joints))
        c = np.zeros(n + 1)
        c[:n] = ctx.state.qdot_prev * -d  # -(d qdot_prev): the same bits, one product
        return Objective(self._P[1], c)
