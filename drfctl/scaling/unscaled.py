"""Method ``none``: the nominal joint trajectory sent to the robot without scaling.

Each cycle commands the nominal joint velocity plus a correction of the lag behind the
nominal setpoint, clipped into the same joint limit box as the QP: this is what the limits
of the robot do to a trajectory that is too demanding when no scaling is used. The
correction follows the braking curve of each joint (the fastest approach that can still stop
at the setpoint under qddot_max), so a lagging joint catches up without overshooting once
the nominal motion stops; a plain clipped dead-beat command oscillates there forever.
"""

from __future__ import annotations

import numpy as np

from drfctl.limits import JointBox
from drfctl.limits.jerk import anticipate
from drfctl.robot import JointLimits
from drfctl.scaling.base import Command, CycleState, ScalerStep
from drfctl.scaling.feedforward import GAMMA_DOT_REF
from drfctl.stream import ControllerStream


class Unscaled:
    """Joint-space tracking of the nominal trajectory with clipped velocities.

    gamma advances at the nominal rate (gamma = t), or at the speed override when that is
    lower: the nominal timing law slowed by the safety system, with no scaling.
    """

    setup_s = 0.0  # [s] nothing computed before the first cycle

    def __init__(
        self,
        stream: ControllerStream,
        box: JointBox,
        limits: JointLimits,
        T: float,
    ) -> None:
        self.stream = stream
        self.box = box
        self.a = limits.qddot_max
        self.J = limits.qdddot_max
        self.T = T
        # with a jerk limit: t_ramp [s] per joint to reach qddot_max; the correction then
        # closes no faster than it can stop, v^2 / (2 a) + v t_ramp / 2 <= |lag|, with a
        # gain below 1 / (4 t_ramp) (faster, it cycles for ever: found by the property test)
        self.t_ramp = limits.ramp_time

    def step(self, state: CycleState) -> Command:
        T, a = self.T, self.a
        q_now = self.stream.joint_setpoint(state.gamma)
        feedforward = (self.stream.joint_setpoint(state.gamma + T) - q_now) / T
        lag = q_now - state.q
        if self.t_ramp is None:
            braking = -a * T + np.sqrt((a * T) ** 2 + 2.0 * a * np.abs(lag))
            gain = 1.0 / T
        else:
            h = 0.5 * self.t_ramp + T
            braking = a * (np.sqrt(h * h + 2.0 * np.abs(lag) / a) - h)
            gain = np.minimum(1.0 / T, 0.25 / self.t_ramp)
        correction = np.sign(lag) * np.minimum(np.abs(lag) * gain, braking)
        wanted = feedforward + correction
        lower, upper = self.box.velocity_box(state.q, state.qdot_prev, T, state.qddot_prev)
        if self.J is not None:
            lower, upper = anticipate(lower, upper, state.qdot_prev, wanted, self.J, T)
        qdot = np.clip(wanted, lower, upper)
        cap = min(GAMMA_DOT_REF, state.override, max(self.stream.t_end - state.gamma, 0.0) / T)
        step = ScalerStep(qdot, cap, "unscaled", 0.0, gamma_dot_cap=cap)
        return Command(step, GAMMA_DOT_REF, 0.0, state.t - state.gamma, state.t, GAMMA_DOT_REF)
