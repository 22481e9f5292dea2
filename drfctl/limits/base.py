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

    The robot model integrates q_next = q + qdot * T; the joint acceleration of the cycle is
    (qdot - qdot_prev) / T and its jerk ((qdot - qdot_prev) / T - qddot_prev) / T.
    A ``hard`` limit's box always contains a command that keeps every other limit
    satisfiable; where the boxes of all limits do not meet (round-off), :class:`JointBox`
    keeps the hard ones.
    """

    name: str
    hard: bool

    def velocity_box(
        self,
        q: np.ndarray,
        qdot_prev: np.ndarray,
        T: float,
        qddot_prev: np.ndarray | None = None,
    ) -> VelocityBox:
        """Bounds for the cycle at configuration ``q`` [rad], previous command ``qdot_prev``
        [rad/s] and previous commanded acceleration ``qddot_prev`` [rad/s^2] (None: zero)."""
        ...
