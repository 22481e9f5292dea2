"""The timing-law term of (2): R (u - v)^2, v = gamma_dot following the requested u."""

from __future__ import annotations

import numpy as np

from drfctl.scaling.terms.base import CycleContext, Objective, read_only


class SpeedRatio:
    """R (u - v)^2 (constant dropped): P[v, v] = R, c[v] = -R u. R [-]."""

    name = "speed_ratio"

    def __init__(self, R: float) -> None:
        self.R = R
        self._P: tuple[float, int, np.ndarray] | None = None  # (R, n, P), P read-only

    def objective(self, ctx: CycleContext) -> Objective:
        n = ctx.n
        if self._P is None or self._P[:2] != (self.R, n):  # the same every cycle
            P = np.zeros((n + 1, n + 1))
            P[n, n] = self.R
            self._P = (self.R, n, read_only(P))
        c = np.zeros(n + 1)
        c[n] = -self.R * ctx.u
        return Objective(self._P[2], c)
