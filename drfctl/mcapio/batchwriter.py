"""A run log's batches of cycles encoded and written: the work of its writer, wherever it runs.

A :class:`BatchWriter` holds what a batch's messages are computed from (the robot's frame
tree and joint box, the stream's path and desired poses, the scaling's T, the log's time
origin) and the MCAP writer they go to. The run logger's own thread runs it (a log written
inline or after the loop), or its writer thread, or a writer process: a fork inherits the
logger's, one started afresh builds its own from the log's header
(:func:`~drfctl.mcapio.runlog.resume_batches`). Each batch's tool poses and path errors are
kept (:attr:`BatchWriter.poses`) for the run's record.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from drfctl.limits import JointBox, default_limits
from drfctl.mcapio.cycles import CYCLE_TOPIC, CycleBatch, cycle_messages
from drfctl.mcapio.foxglove import foxglove_pose, foxglove_transforms, joint_state, seconds_to_ns
from drfctl.mcapio.frametree import FrameTree
from drfctl.mcapio.framing import McapWriter
from drfctl.mcapio.packing import PackedCycles, PackedRows, Row
from drfctl.profiles import ScalingParams
from drfctl.record import ToolPoses, pose_errors
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
from drfctl.scaling.base import reported_tool_poses
from drfctl.stream import ControllerStream

TOOL_POSE_TOPIC = "/drf/tool_pose"
NOMINAL_PATH_TOPIC = "/drf/nominal_path"
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC = "/tf"
JOINT_STATES_TOPIC = "/joint_states"
POSE_EVERY = 5  # tool pose, frame tree, joint states: every 5th cycle (100 Hz at T = 2 ms)
SLICE = 5  # cycles written between two pauses (a writer thread's, to hand the GIL back)


def _no_pause() -> None:
    return None


class BatchWriter:
    """Encodes batches of cycles into ``writer``'s channels (see
    :class:`~drfctl.mcapio.runlog.RunLogger`); ``origin_ns`` [ns since the epoch]: the log
    time of the run's t = 0; ``pause``: called between the steps of a batch (a writer
    thread's hand-back of the GIL)."""

    def __init__(
        self,
        writer: McapWriter,
        robot: Robot,
        stream: ControllerStream,
        params: ScalingParams,
        origin_ns: int,
        pause: Callable[[], None] = _no_pause,
    ) -> None:
        self.writer = writer
        self.robot = robot
        self.stream = stream
        self.T = params.T
        self.singular_sigma = params.singular_sigma
        self.origin_ns = origin_ns
        self.pause = pause
        self.box = JointBox(default_limits(robot.limits))
        self.tree = FrameTree.of(robot)
        self.poses: list[ToolPoses] = []  # each batch's, in order

    def write_item(self, item: list[Row] | PackedRows | PackedCycles) -> None:
        """A batch of rows, or one packed to send (a writer process's items)."""
        self.write(item if isinstance(item, list) else item.rows())

    def take_poses(self) -> list[ToolPoses]:
        """The tool poses of the batches written since last asked."""
        poses, self.poses = self.poses, []
        return poses

    def write(self, rows: list[Row]) -> None:
        """Encode and write a batch: its tool poses, path errors, messages computed once for
        the batch (vectorised), with a pause between steps and every SLICE cycles written;
        a row without its desired pose has it from the stream."""
        T, pause, pose = self.T, self.pause, self.stream.pose
        states, cmds, sps = (list(x) for x in zip(*rows, strict=True))
        sps = [pose(s.gamma) if sp is None else sp for s, sp in zip(states, sps, strict=True)]
        q = np.array([s.q for s in states])
        qdot = np.array([c.qdot for c in cmds])
        qdot_prev = np.array([s.qdot_prev for s in states])
        qddot_prev = np.array([s.qddot_prev for s in states])
        # the scaler's own kinematics where it reported them (the same bits), else the tree's
        reported = reported_tool_poses([c.step for c in cmds])
        positions, rotations = reported or self.tree.tool_poses(q)
        pause()
        tool = ToolPoses(positions, rotations, pose_errors(self.stream.path, positions, rotations))
        self.poses.append(tool)
        pause()
        qddot = (qdot - qdot_prev) / T
        batch = CycleBatch(
            states=states,
            cmds=cmds,
            setpoints=sps,
            q=q,
            qdot=qdot,
            qddot=qddot,
            qdddot=(qddot - qddot_prev) / T,
            tool=tool,
            tool_quat=quaternions_xyzw(tool.rotations),
            desired_quat=quaternions_xyzw(np.array([sp.rotation for sp in sps])),
            active=self.box.active(qdot, q, qdot_prev, T, qddot_prev=qddot_prev),
            singular_sigma=self.singular_sigma,
        )
        pause()
        messages = cycle_messages(batch)
        pause()
        root, names, write = self.tree.root, self.robot.joint_names, self.writer.write
        shown = [i for i, s in enumerate(states) if s.k % POSE_EVERY == 0]
        frames = dict(zip(shown, self.tree.transforms(q[shown]), strict=True))
        pause()
        for i, (state, message) in enumerate(zip(states, messages, strict=True)):
            t_ns = self.origin_ns + seconds_to_ns(state.t)
            write(CYCLE_TOPIC, t_ns, message, sequence=state.k)
            if i in frames:
                pose_msg = foxglove_pose(
                    t_ns, root, tool.positions[i].tolist(), batch.tool_quat[i].tolist()
                )
                write(TOOL_POSE_TOPIC, t_ns, pose_msg, sequence=state.k)
                write(TF_TOPIC, t_ns, foxglove_transforms(t_ns, frames[i]), sequence=state.k)
                joints = joint_state(t_ns, names, q[i], qdot[i])
                write(JOINT_STATES_TOPIC, t_ns, joints, sequence=state.k)
            if i % SLICE == SLICE - 1:
                pause()
        self.writer.flush()


def write_item(writer: BatchWriter, item: list[Row] | PackedRows | PackedCycles) -> None:
    """A writer process's work: one item (see :meth:`BatchWriter.write_item`)."""
    writer.write_item(item)


def take_poses(writer: BatchWriter) -> list[ToolPoses]:
    """A writer process's call: the tool poses written since last asked."""
    return writer.take_poses()
