"""The default limits' box in one compiled call: position (with braking), velocity and
acceleration, (3)-(5).

:class:`~drfctl.limits.JointBox` intersects its limits' boxes every cycle; for exactly the
limits of :func:`~drfctl.limits.default_limits` without a jerk limit
(:class:`PositionLimit`, :class:`VelocityLimit`, :class:`AccelerationLimit`, in that
order) the three boxes and their intersection are one call of ``default_box``
(drfctl/_kernels.c), the same bits as the boxes intersected one by one (tested). Other
limits (jerk, a limit of one's own, a subclass), a batch of configurations, or arrays the
kernel refuses take the generic intersection.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drfctl.limits.acceleration import AccelerationLimit
from drfctl.limits.base import Limit, VelocityBox
from drfctl.limits.position import PositionLimit
from drfctl.limits.velocity import VelocityLimit
from drfctl.linalg import KERNEL_ARGUMENT_ERRORS

try:  # built at install (hatch_build.py); the generic intersection without it
    from drfctl._kernels import default_box as _default_box
except ImportError:  # pragma: no cover - a source tree without the build step
    _default_box = None


def default_box(
    limits: Sequence[Limit], q: np.ndarray, qdot_prev: np.ndarray, T: float
) -> VelocityBox | None:
    """The intersected box of ``limits`` [rad/s] at one configuration ``q`` [rad] in one
    compiled call, or None where that call does not apply (then intersect them
    generically): other limits, a batch, no compiled kernels, refused arrays, or a box
    left empty by round-off (the generic path resolves it)."""
    if _default_box is None or len(limits) != 3 or q.ndim != 1:
        return None
    position, velocity, acceleration = limits
    if (
        type(position) is not PositionLimit
        or type(velocity) is not VelocityLimit
        or type(acceleration) is not AccelerationLimit
    ):
        return None
    n = len(q)
    lower, upper = np.empty(n), np.empty(n)
    try:
        meet = _default_box(
            q, position.q_min, position.q_max, *position.constants(T), velocity.qdot_max,
            qdot_prev, acceleration.step(T), lower, upper,
        )  # fmt: skip
    except KERNEL_ARGUMENT_ERRORS:  # not float64 (a stream's start, say), > 15 joints
        return None
    return VelocityBox(lower, upper) if meet else None
