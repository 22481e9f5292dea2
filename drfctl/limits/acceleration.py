"""Joint acceleration limits (5)."""

from __future__ import annotations

import numpy as np

from drfctl.limits.base import VelocityBox


class AccelerationLimit:
    """-qddot_max <= (qdot - qdot_prev) / T <= qddot_max [rad/s^2]."""

    name = "acceleration"
    hard = True

    def __init__(self, qddot_max: np.ndarray) -> None:
        self.qddot_max = qddot_max
        self._step: tuple[float, np.ndarray] | None = None  # (T, qddot_max T)

    def step(self, T: float) -> np.ndarray:
        """qddot_max T [rad/s]: the largest velocity change in a cycle of T [s]."""
        if self._step is None or self._step[0] != T:
            self._step = (T, self.qddot_max * T)
        return self._step[1]

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        step = self.step(T)
        return VelocityBox(qdot_prev - step, qdot_prev + step)
