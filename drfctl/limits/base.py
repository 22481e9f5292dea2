"""The limit interface: each joint limit becomes a per-cycle box on the commanded qdot."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class VelocityBox(NamedTuple):
    """Per-cycle bounds on the commanded joint velocity [rad/s]: lower <= qdot <= upper."""

    lower: np.ndarray
    upper: np.ndarray


class Limit(Protocol):
    """A joint limit turned into bounds on the next commanded joint velocity.

    The robot model integrates q_next = q + qdot * T, and the joint acceleration of the
    cycle is (qdot - qdot_prev) / T.
    """

    name: str

    def velocity_box(self, q: np.ndarray, qdot_prev: np.ndarray, T: float) -> VelocityBox:
        """Bounds for the cycle at configuration ``q`` [rad], previous command ``qdot_prev``."""
        ...
