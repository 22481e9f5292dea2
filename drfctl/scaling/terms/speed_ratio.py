"""The timing-law term of (2): R (u - v)^2, v = gamma_dot following the requested u."""

from __future__ import annotations

from drfctl.scaling.terms.base import CycleContext, Objective, zeros


class SpeedRatio:
    """R (u - v)^2 (constant dropped): P[v, v] = R, c[v] = -R u. R [-]."""

    name = "speed_ratio"

    def __init__(self, R: float) -> None:
        self.R = R

    def objective(self, ctx: CycleContext) -> Objective:
        n = ctx.n
        obj = zeros(n)
        obj.P[n, n] = self.R
        obj.c[n] = -self.R * ctx.u
        return obj
