"""Method ``none``: the nominal joint trajectory sent to the robot without scaling.

Each cycle commands the velocity that would reach the next nominal joint setpoint, clipped
into the same joint limit box as the QP: this is what the limits of the robot do to a
trajectory that is too demanding when no scaling is used.
"""

from __future__ import annotations

import numpy as np

from drfctl.limits import JointBox
from drfctl.scaling.base import Command, CycleState, ScalerStep
from drfctl.scaling.feedforward import GAMMA_DOT_REF
from drfctl.stream import ControllerStream


class Unscaled:
    """Joint-space tracking of the nominal trajectory with clipped velocities; gamma = t."""

    def __init__(self, stream: ControllerStream, box: JointBox, T: float) -> None:
        self.stream = stream
        self.box = box
        self.T = T

    def step(self, state: CycleState) -> Command:
        target = self.stream.joint_setpoint(state.k + 1)
        box = self.box.velocity_box(state.q, state.qdot_prev, self.T)
        qdot = np.clip((target - state.q) / self.T, box.lower, box.upper)
        gamma_dot = min(GAMMA_DOT_REF, max(self.stream.t_end - state.gamma, 0.0) / self.T)
        step = ScalerStep(qdot, gamma_dot, "unscaled", 0.0)
        return Command(step, GAMMA_DOT_REF, 0.0, state.t - state.gamma, state.t, GAMMA_DOT_REF)
