"""The interface of a QP cost term: one cycle's context in, a quadratic objective out."""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from drfctl.planner import Pose, Setpoint
from drfctl.scaling.base import CycleState


class Objective(NamedTuple):
    """The quadratic 1/2 x^T P x + c^T x over x = [qdot (n); v] (v = gamma_dot)."""

    P: np.ndarray
    c: np.ndarray


class CycleContext(NamedTuple):
    """What the terms of one cycle see.

    state: the cycle state; u [-]: the speed ratio asked of the QP; v_lin [-]: the
    gamma_dot the one-cycle-ahead prediction is linearised about; T [s]; tool_position
    (3,) [m] and tool_rotation (3, 3): the tool pose at state.q; J (6, n): tool Jacobian
    there (LOCAL_WORLD_ALIGNED); sigma_min [-]: its
    smallest singular value; ahead: x_d(gamma + v_lin T); now: the pose of x_d(gamma); jdot_qdot
    (6,) [m/s^2; rad/s^2]: Jdot qdot_prev qdot_prev-wise (the second-order term of the
    one-step prediction), or None when it is not used.
    """

    state: CycleState
    u: float
    v_lin: float
    T: float
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    J: np.ndarray
    sigma_min: float
    ahead: Setpoint
    now: Pose
    jdot_qdot: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.J.shape[1]


class Term(Protocol):
    """A cost term of the per-cycle QP (pink's task objective)."""

    name: str

    def objective(self, ctx: CycleContext) -> Objective:
        """This term's (P, c) for the cycle."""
        ...


def read_only(a: np.ndarray) -> np.ndarray:
    """``a`` marked read-only: a term's constant P, returned every cycle, cannot be written
    through an inspected problem."""
    a.flags.writeable = False
    return a


def zeros(n: int) -> Objective:
    """An all-zero objective over n joints and v."""
    return Objective(np.zeros((n + 1, n + 1)), np.zeros(n + 1))
