"""What a run or a file contributes to a Rerun recording: :class:`ViewSource`, built from a
run record (in memory, or rebuilt from a run log) or a stream recording."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drfctl.errors import McapFileError
from drfctl.limits import JointBox, default_limits
from drfctl.mcapio.framing import KIND_RUN, KIND_STREAM, McapContents, read_mcap
from drfctl.mcapio.recording import LoadedStream, load_stream
from drfctl.mcapio.runlog import open_run_log
from drfctl.override import SpeedOverride
from drfctl.planner import JointTrajectory
from drfctl.record import RunRecord
from drfctl.robot import Robot
from drfctl.scaling.feedforward import GAMMA_DOT_REF
from drfctl.stream import ControllerStream, SimulatedStream

PLANES = {"xy": (0, 1), "yz": (1, 2), "xz": (0, 2)}


def _empty(*shape: int) -> np.ndarray:
    return np.zeros(shape)


@dataclass(frozen=True)
class ViewSource:
    """What one run or file contributes to a recording (a run, or just a nominal stream).

    Per cycle: t [s], cycle index, q [rad], qdot [rad/s], qddot [rad/s^2], qdddot
    [rad/s^3], speed_ratio gamma_dot / gamma_dot_ref [-], override [-], u [-], saturated
    (some joint on a limit bound), envelope_cap [-] (the look-ahead envelope's bound on
    gamma_dot, NaN without it), tool position [m] and rotation, path errors [m], [rad].
    """

    label: str
    kind: str
    robot: Robot
    plane: str
    nominal_path: np.ndarray  # (M, 3) [m]
    nominal: JointTrajectory  # on the nominal time axis
    t_end: float
    method: str = ""
    t: np.ndarray = field(default_factory=lambda: _empty(0))
    cycle: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    q: np.ndarray = field(default_factory=lambda: _empty(0, 6))
    qdot: np.ndarray = field(default_factory=lambda: _empty(0, 6))
    qddot: np.ndarray = field(default_factory=lambda: _empty(0, 6))
    qdddot: np.ndarray | None = None
    speed_ratio: np.ndarray = field(default_factory=lambda: _empty(0))
    override: np.ndarray = field(default_factory=lambda: _empty(0))
    u: np.ndarray = field(default_factory=lambda: _empty(0))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    envelope_cap: np.ndarray = field(default_factory=lambda: _empty(0))
    tool: np.ndarray = field(default_factory=lambda: _empty(0, 3))
    tool_rotation: np.ndarray = field(default_factory=lambda: _empty(0, 3, 3))
    e_translation: np.ndarray = field(default_factory=lambda: _empty(0))
    e_angle: np.ndarray = field(default_factory=lambda: _empty(0))
    speed_override: SpeedOverride | None = None  # a recorded stream's override channel


def _nominal_path(stream: ControllerStream) -> np.ndarray:
    """Points along the nominal path: a task's curves finely, a recording's polyline as is."""
    return stream.path.sample_positions(400 if isinstance(stream, SimulatedStream) else 2)


def _nominal_joints(stream: ControllerStream) -> JointTrajectory:
    """The nominal joint trajectory drawn: a task's from its plan check (computed once per
    task and process), a recording's on its samples."""
    return (
        stream.plan_trajectory if isinstance(stream, SimulatedStream) else stream.joint_trajectory
    )


def run_view(
    label: str, stream: ControllerStream, method: str, plane: str, record: RunRecord
) -> ViewSource:
    """A run from its record (in memory, or rebuilt from a run log): the same either way."""
    tr, robot = record.trace, stream.robot
    zeros = np.zeros((1, robot.dof))
    qdot_prev = np.vstack([zeros, tr.qdot[:-1]])
    qddot_prev = np.vstack([zeros, tr.qddot[:-1]])
    active = JointBox(default_limits(robot.limits)).active(
        tr.qdot, tr.q, qdot_prev, tr.T, qddot_prev=qddot_prev
    )
    n = tr.cycles
    return ViewSource(
        label=label,
        kind=KIND_RUN,
        robot=robot,
        plane=plane,
        nominal_path=_nominal_path(stream),
        nominal=_nominal_joints(stream),
        t_end=stream.t_end,
        method=method,
        t=tr.t,
        cycle=np.arange(n),
        q=tr.q,
        qdot=tr.qdot,
        qddot=tr.qddot,
        qdddot=tr.qdddot,
        speed_ratio=tr.gamma_dot / GAMMA_DOT_REF,
        override=tr.override,
        u=tr.u,
        saturated=np.any([m.any(axis=1) for m in active.values()], axis=0),
        envelope_cap=tr.envelope_cap,
        tool=record.tool.positions[:n],
        tool_rotation=record.tool.rotations[:n],
        e_translation=record.errors.translation_m[:n],
        e_angle=record.errors.angle_rad[:n],
    )


def stream_view(label: str, loaded: LoadedStream) -> ViewSource:
    """A stream recording: its nominal path and trajectory, and its speed override."""
    stream = loaded.stream
    return ViewSource(
        label,
        KIND_STREAM,
        stream.robot,
        loaded.plane or "xy",
        _nominal_path(stream),
        _nominal_joints(stream),
        stream.t_end,
        speed_override=stream.speed_override,
    )


def _run_file(path: Path, contents: McapContents) -> ViewSource:
    run = open_run_log(path, contents)
    if run.record is None:
        raise McapFileError(path, "the run log holds no cycles")
    return run_view(path.stem, run.stream, run.method, run.plane, run.record)


def _stream_file(path: Path, contents: McapContents) -> ViewSource:
    return stream_view(path.stem, load_stream(path, contents=contents))


LOADERS = {KIND_RUN: _run_file, KIND_STREAM: _stream_file}


def load_source(path: Path) -> ViewSource:
    """Read a run log or a stream recording into a :class:`ViewSource`."""
    contents = read_mcap(path)
    loader = LOADERS.get(contents.kind)
    if loader is None:
        raise McapFileError(path, "neither a drfctl run log nor a controller stream")
    return loader(Path(path), contents)
