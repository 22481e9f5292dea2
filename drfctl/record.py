"""The run record: every cycle of a run (the :class:`~drfctl.simulate.Trace`) with the tool
poses and path errors computed once, for the run log, the metrics, the paper and the viewer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from drfctl.path import CartesianPath
from drfctl.robot import Robot
from drfctl.rotations import angles_between
from drfctl.simulate import Trace


@dataclass(frozen=True)
class PathErrors:
    """Per-sample path errors of the tool: translation [m] and angle [rad]."""

    translation_m: np.ndarray
    angle_rad: np.ndarray


def pose_errors(path: CartesianPath, positions: np.ndarray, rotations: np.ndarray) -> PathErrors:
    """Errors of tool positions (N, 3) [m] and rotation matrices (N, 3, 3) w.r.t. ``path``.

    Translation: distance from the tool position to the closest point of the path (not to
    the time-indexed setpoint). Angle: between the tool frame and the path's frame at that
    closest point.
    """
    dist, move, ell = path.distance(positions)
    on_path = np.empty((len(ell), 3, 3))
    for m in sorted(set(move.tolist())):  # np.unique would import numpy.ma (10 ms)
        at = move == m
        on_path[at] = path.moves[m].orientation.rotations_at(ell[at])
    return PathErrors(dist, angles_between(on_path, np.asarray(rotations)))


@dataclass(frozen=True)
class ToolPoses:
    """Tool positions (N, 3) [m], rotations (N, 3, 3) and their path errors."""

    positions: np.ndarray
    rotations: np.ndarray
    errors: PathErrors

    @classmethod
    def of(cls, robot: Robot, path: CartesianPath, q: np.ndarray) -> ToolPoses:
        """Poses and errors of configurations ``q`` (N, n) [rad]."""
        positions, rotations = robot.tool_poses(q)
        return cls(positions, rotations, pose_errors(path, positions, rotations))

    @classmethod
    def concat(cls, parts: list[ToolPoses]) -> ToolPoses:
        return cls(
            np.concatenate([p.positions for p in parts]),
            np.concatenate([p.rotations for p in parts]),
            PathErrors(
                np.concatenate([p.errors.translation_m for p in parts]),
                np.concatenate([p.errors.angle_rad for p in parts]),
            ),
        )


@runtime_checkable
class PoseRecorder(Protocol):
    """A cycle hook that computes the tool poses of the cycles it sees (the run logger)."""

    def tool_poses(self) -> ToolPoses | None:
        """Poses of every cycle seen so far, in order (None before the first)."""
        ...


@dataclass(frozen=True)
class RunRecord:
    """A run: its trace and the tool poses over q_0 .. q_N (the final configuration too)."""

    trace: Trace
    tool: ToolPoses

    @property
    def errors(self) -> PathErrors:
        return self.tool.errors

    @classmethod
    def of(
        cls, robot: Robot, path: CartesianPath, trace: Trace, cycles: ToolPoses | None = None
    ) -> RunRecord:
        """The record of ``trace``; ``cycles``: the poses of its N cycles, if already
        computed (by the logger during the run), else the trace's (the scaler's kinematics)
        or computed here."""
        if cycles is None and trace.tool_positions is not None:
            positions, rotations = trace.tool_positions, trace.tool_rotations
            cycles = ToolPoses(positions, rotations, pose_errors(path, positions, rotations))
        if cycles is None or len(cycles.positions) != trace.cycles:
            return cls(trace, ToolPoses.of(robot, path, trace.q_all))
        final = ToolPoses.of(robot, path, trace.q_final[None, :])
        return cls(trace, ToolPoses.concat([cycles, final]))
