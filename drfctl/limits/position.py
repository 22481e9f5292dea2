"""Joint position limits (3), with the braking distance under the acceleration limit."""

from __future__ import annotations

import numpy as np

from drfctl.limits.base import VelocityBox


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

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        aT = self.a * T
        room_up = np.maximum(self.q_max - q, 0.0)
        room_down = np.maximum(q - self.q_min, 0.0)
        upper = -aT + np.sqrt(aT * aT + 2.0 * self.a * room_up)
        lower = aT - np.sqrt(aT * aT + 2.0 * self.a * room_down)
        return VelocityBox(lower, upper)
