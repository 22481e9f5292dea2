"""Controller streams: what the RP-1 controller sends each cycle, behind one interface.

A stream gives the nominal setpoint x_d(gamma) (gamma = nominal time [s]) at any gamma in
[0, t_end], its sample period, and where known the nominal joint setpoint.
"""

from __future__ import annotations

from functools import cached_property
from typing import Protocol

import numpy as np

from drfctl.path import Path
from drfctl.planner import (
    JointTrajectory,
    PlanCheck,
    Planner,
    Setpoint,
    check_plan,
    nominal_joint_trajectory,
    start_configuration,
)
from drfctl.profiles import ScalingParams, TaskProfile
from drfctl.robot import Robot


class ControllerStream(Protocol):
    """The interface every controller stream implements.

    Attributes:
        name: what the stream is (task name, file name).
        t_end: nominal duration of the task [s].
        sample_period: the controller's sample period [s].
        path: the geometric path, for the path-error metrics.
        q_start: joint configuration at the start of the task [rad].
    """

    name: str
    t_end: float
    sample_period: float
    path: Path
    q_start: np.ndarray

    def setpoint(self, gamma: float) -> Setpoint:
        """Nominal setpoint at nominal time ``gamma`` [s] (clamped into [0, t_end])."""
        ...

    def joint_setpoint(self, k: int) -> np.ndarray:
        """Nominal joint configuration [rad] at sample ``k`` (gamma = k * sample_period)."""
        ...


class SimulatedStream:
    """The simulated RP-1 controller: its planner's timing law for a task in ``t_end`` [s]."""

    def __init__(
        self, robot: Robot, task: TaskProfile, params: ScalingParams, t_end: float
    ) -> None:
        self.robot = robot
        self.task = task
        self.name = task.name
        self.sample_period = params.T
        self.path = Path.from_task(task)
        self.planner = Planner(self.path, t_end, params.planner_v_max, params.planner_a_max)
        self.t_end = self.planner.t_end
        self.q_start = start_configuration(robot, self.planner, task.start)

    def setpoint(self, gamma: float) -> Setpoint:
        return self.planner.setpoint(gamma)

    @property
    def n_samples(self) -> int:
        """Samples the controller emits: gamma = 0, T, ..., up to and including t_end."""
        return int(np.ceil(self.t_end / self.sample_period - 1e-9)) + 1

    @cached_property
    def joint_trajectory(self) -> JointTrajectory:
        """Nominal joint trajectory on the sample grid (IK of every setpoint)."""
        gammas = np.minimum(np.arange(self.n_samples) * self.sample_period, self.t_end)
        return nominal_joint_trajectory(self.robot, self.setpoint, gammas, self.q_start)

    def joint_setpoint(self, k: int) -> np.ndarray:
        traj = self.joint_trajectory
        return traj.q[min(k, len(traj.q) - 1)]

    @cached_property
    def plan_check(self) -> PlanCheck:
        """Nominal peak limit ratios at this t_end and the planner time t_plan (eq. 9)."""
        return check_plan(self.robot, self.planner, self.q_start)[0]
