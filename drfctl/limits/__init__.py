"""Joint limits as per-cycle bounds on the commanded joint velocity."""

from __future__ import annotations

import numpy as np

from drfctl.limits.acceleration import AccelerationLimit
from drfctl.limits.base import Limit, VelocityBox
from drfctl.limits.compiled import default_box
from drfctl.limits.jerk import JerkLimit, JerkPositionLimit, JerkVelocityLimit
from drfctl.limits.position import PositionLimit
from drfctl.limits.velocity import VelocityLimit
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS
from drfctl.robot import JointLimits

try:  # the intersection compiled (drfctl/_kernels.c: numpy's bits); numpy without
    from drfctl._kernels import intersect as _intersect
except ImportError:  # pragma: no cover - a source tree without the build step
    _intersect = None

__all__ = [
    "AccelerationLimit",
    "JerkLimit",
    "JerkPositionLimit",
    "JerkVelocityLimit",
    "JointBox",
    "Limit",
    "PositionLimit",
    "VelocityBox",
    "VelocityLimit",
    "default_limits",
]


def default_limits(limits: JointLimits) -> list[Limit]:
    """Position (with braking), velocity and acceleration limits of a robot: (3)-(5);
    with a jerk limit, the jerk box and the jerk-aware position and velocity limits."""
    if limits.qdddot_max is None:
        return [
            PositionLimit(limits.q_min, limits.q_max, limits.qddot_max),
            VelocityLimit(limits.qdot_max),
            AccelerationLimit(limits.qddot_max),
        ]
    return [
        JerkPositionLimit(
            limits.q_min, limits.q_max, limits.qdot_max, limits.qddot_max, limits.qdddot_max
        ),
        JerkVelocityLimit(limits.qdot_max, limits.qdddot_max),
        AccelerationLimit(limits.qddot_max),
        JerkLimit(limits.qdddot_max),
    ]


def _intersection(boxes: list[VelocityBox], n: int | None) -> tuple[np.ndarray, np.ndarray, bool]:
    """The boxes' element-wise largest lower and smallest upper bound, and whether they meet:
    compiled for one cycle's boxes of ``n`` joints (None: a batch), numpy otherwise."""
    if _intersect is not None and n is not None:
        lower, upper = np.empty(n), np.empty(n)
        lowers, uppers = zip(*boxes, strict=True)
        try:
            return lower, upper, _intersect(lowers, uppers, lower, upper)
        except KERNEL_ARGUMENT_ERRORS:  # a limit's box not in float64 arrays: numpy
            pass
    lower, upper = boxes[0]
    for box in boxes[1:]:
        lower = np.maximum(lower, box.lower)
        upper = np.minimum(upper, box.upper)
    return lower, upper, not (lower > upper).any()


class JointBox:
    """Intersection of several limits' velocity boxes."""

    def __init__(self, limits: list[Limit]) -> None:
        self.limits = limits

    def boxes(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> list[VelocityBox]:
        return [lim.velocity_box(q, qdot_prev, T, qddot_prev) for lim in self.limits]

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        fused = default_box(self.limits, q, qdot_prev, T)  # the default limits, compiled
        if fused is not None:
            return fused
        boxes = self.boxes(q, qdot_prev, T, qddot_prev)
        lower, upper, meet = _intersection(boxes, len(q) if q.ndim == 1 else None)
        if meet:
            return VelocityBox(lower, upper)
        # Non-empty by construction (see PositionLimit and limits.jerk); where round-off
        # leaves it empty, the hard limits' box (acceleration, jerk) is kept, in favour of
        # the upper bound. (Where the box is not empty, this clipping changes nothing.)
        hard = [b for lim, b in zip(self.limits, boxes, strict=True) if lim.hard]
        if hard:
            hard_lo = np.max([b.lower for b in hard], axis=0)
            hard_hi = np.min([b.upper for b in hard], axis=0)
            lower = np.clip(lower, hard_lo, hard_hi)
            upper = np.clip(upper, hard_lo, hard_hi)
        return VelocityBox(np.minimum(lower, upper), upper)

    def active(
        self,
        qdot: np.ndarray,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        tol: float = 1e-7,
        qddot_prev: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Per limit, which joints have ``qdot`` on one of that limit's bounds."""
        return {
            lim.name: (np.abs(qdot - b.lower) <= tol) | (np.abs(qdot - b.upper) <= tol)
            for lim, b in zip(self.limits, self.boxes(q, qdot_prev, T, qddot_prev), strict=True)
        }
