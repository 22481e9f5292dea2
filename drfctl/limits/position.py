"""Joint position limits (3), with the braking distance under the acceleration limit."""

from __future__ import annotations

import numpy as np

from drfctl.limits.base import VelocityBox
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS

try:  # the same arithmetic compiled (drfctl/_kernels.c: numpy's bits); numpy without
    from drfctl._kernels import braking_box as _braking_box
except ImportError:  # pragma: no cover - a source tree without the build step
    _braking_box = None


class PositionLimit:
    """q_min <= q <= q_max, kept for every future cycle.

    A command qdot is admitted only if, after this cycle, the joint can still stop before
    its limit by braking at qddot_max:  q + qdot T + qdot^2 / (2 a) <= q_max, i.e.
    qdot <= -a T + sqrt(a^2 T^2 + 2 a (q_max - q)), and symmetrically at q_min.
    The set of such states is invariant: braking at a from an admitted command is admitted
    again at the next cycle, so the bound never conflicts with the acceleration limit.
    """

    name = "position"
    hard = False

    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, qddot_max: np.ndarray) -> None:
        self.q_min = q_min
        self.q_max = q_max
        self.a = qddot_max
        self._per_T: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None

    def constants(self, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """a T [rad/s], (a T)^2 [rad^2/s^2], 2 a [rad/s^2] for the period T [s]."""
        if self._per_T is None or self._per_T[0] != T:
            aT = self.a * T
            self._per_T = (T, aT, aT * aT, 2.0 * self.a)
        return self._per_T[1:]

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        aT, aT2, two_a = self.constants(T)
        if _braking_box is not None and q.ndim == 1:  # one cycle's (batches: numpy)
            lower, upper = np.empty(len(q)), np.empty(len(q))
            try:
                _braking_box(q, self.q_min, self.q_max, aT, aT2, two_a, lower, upper)
                return VelocityBox(lower, upper)
            except KERNEL_ARGUMENT_ERRORS:  # not float64 (a stream's start, say): numpy
                pass
        room_up = np.maximum(self.q_max - q, 0.0)
        room_down = np.maximum(q - self.q_min, 0.0)
        upper = np.sqrt(aT2 + two_a * room_up) - aT
        lower = aT - np.sqrt(aT2 + two_a * room_down)
        return VelocityBox(lower, upper)
