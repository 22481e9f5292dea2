"""Joint velocity limits (4)."""

from __future__ import annotations

import numpy as np

from drfctl.limits.base import VelocityBox


class VelocityLimit:
    """-qdot_max <= qdot <= qdot_max [rad/s]."""

    name = "velocity"
    hard = True  # always meets the acceleration box, since |qdot_prev| <= qdot_max

    def __init__(self, qdot_max: np.ndarray) -> None:
        self.qdot_max = qdot_max
        self._box = VelocityBox(-qdot_max, qdot_max)

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        return self._box  # the same every cycle (callers do not write into boxes)
