"""Joint limits as per-cycle bounds on the commanded joint velocity."""

from __future__ import annotations

import numpy as np

from drfctl.limits.acceleration import AccelerationLimit
from drfctl.limits.base import Limit, VelocityBox
from drfctl.limits.position import PositionLimit
from drfctl.limits.velocity import VelocityLimit
from drfctl.robot import JointLimits

__all__ = [
    "AccelerationLimit",
    "JointBox",
    "Limit",
    "PositionLimit",
    "VelocityBox",
    "VelocityLimit",
    "default_limits",
]


def default_limits(limits: JointLimits) -> list[Limit]:
    """Position (with braking), velocity and acceleration limits of a robot: (3)-(5)."""
    return [
        PositionLimit(limits.q_min, limits.q_max, limits.qddot_max),
        VelocityLimit(limits.qdot_max),
        AccelerationLimit(limits.qddot_max),
    ]


class JointBox:
    """Intersection of several limits' velocity boxes."""

    def __init__(self, limits: list[Limit]) -> None:
        self.limits = limits

    def boxes(self, q: np.ndarray, qdot_prev: np.ndarray, T: float) -> list[VelocityBox]:
        return [lim.velocity_box(q, qdot_prev, T) for lim in self.limits]

    def velocity_box(self, q: np.ndarray, qdot_prev: np.ndarray, T: float) -> VelocityBox:
        boxes = self.boxes(q, qdot_prev, T)
        lower = np.max([b.lower for b in boxes], axis=0)
        upper = np.min([b.upper for b in boxes], axis=0)
        # Non-empty by construction (see PositionLimit); this only absorbs round-off, in
        # favour of the upper bound.
        return VelocityBox(np.minimum(lower, upper), upper)

    def active(
        self,
        qdot: np.ndarray,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        tol: float = 1e-7,
    ) -> dict[str, np.ndarray]:
        """Per limit, which joints have ``qdot`` on one of that limit's bounds."""
        return {
            lim.name: (np.abs(qdot - b.lower) <= tol) | (np.abs(qdot - b.upper) <= tol)
            for lim, b in zip(self.limits, self.boxes(q, qdot_prev, T), strict=True)
        }
