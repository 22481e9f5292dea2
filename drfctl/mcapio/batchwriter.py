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
from drfctl.mcapio.packing import Batch, BatchColumns, columns
from drfctl.profiles import ScalingParams
from drfctl.record import ToolPoses, pose_errors
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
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

    def write_item(self, item: Batch) -> None:
        """A batch in any form: rows, or packed (kept, or a writer process's items)."""
        self.write(columns(item))

    def take_poses(self) -> list[ToolPoses]:
        """The tool poses of the batches written since last asked."""
        poses, self.poses = self.poses, []
        return poses

    def write(self, cols: BatchColumns) -> None:
        """Encode and write a batch: its tool poses, path errors, messages computed once for
        the batch (vectorised), with a pause between steps and every SLICE cycles written;
        a batch without its desired poses has them from the stream."""
        T, pause = self.T, self.pause
        desired = cols.desired
        if desired is None:
            sps = [self.stream.pose(g) for g in cols.gamma]
            desired = np.array([sp.position for sp in sps]), np.array([sp.rotation for sp in sps])
        q, qdot, qddot_prev = cols.q, cols.qdot, cols.qddot_prev
        # the scaler's own kinematics where it reported them (the same bits), else the tree's
        positions, rotations = cols.reported or self.tree.tool_poses(q)
        pause()
        tool = ToolPoses(positions, rotations, pose_errors(self.stream.path, positions, rotations))
        self.poses.append(tool)
        pause()
        qddot = (qdot - cols.qdot_prev) / T
        batch = CycleBatch(
            columns=cols,
            qddot=qddot,
            qdddot=(qddot - qddot_prev) / T,
            desired_positions=desired[0],
            tool=tool,
            tool_quat=quaternions_xyzw(tool.rotations),
            desired_quat=quaternions_xyzw(desired[1]),
            active=self.box.active(qdot, q, cols.qdot_prev, T, qddot_prev=qddot_prev),
            singular_sigma=self.singular_sigma,
        )
        pause()
        messages = cycle_messages(batch)
        pause()
        root, names, write = self.tree.root, self.robot.joint_names, self.writer.write
        shown = [i for i, k in enumerate(cols.k) if k % POSE_EVERY == 0]
        at = {i: j for j, i in enumerate(shown)}  # a shown cycle's row among the shown
        translations, quaternions = self.tree.transforms(q[shown])
        frame_t, frame_q = translations.tolist(), quaternions.tolist()
        tool_p, tool_q = tool.positions[shown].tolist(), batch.tool_quat[shown].tolist()
        edges = self.tree.edges
        pause()
        origin_ns = self.origin_ns
        for i, (k, t, message) in enumerate(zip(cols.k, cols.t, messages, strict=True)):
            t_ns = origin_ns + seconds_to_ns(t)
            write(CYCLE_TOPIC, t_ns, message, sequence=k)
            j = at.get(i)
            if j is not None:
                pose_msg = foxglove_pose(t_ns, root, tool_p[j], tool_q[j])
                write(TOOL_POSE_TOPIC, t_ns, pose_msg, sequence=k)
                tf_msg = foxglove_transforms(t_ns, edges, frame_t[j], frame_q[j])
                write(TF_TOPIC, t_ns, tf_msg, sequence=k)
                joints = joint_state(t_ns, names, q[i], qdot[i])
                write(JOINT_STATES_TOPIC, t_ns, joints, sequence=k)
            if i % SLICE == SLICE - 1:
                pause()
        self.writer.flush()


def write_item(writer: BatchWriter, item: Batch) -> None:
    """A writer process's work: one item (see :meth:`BatchWriter.write_item`)."""
    writer.write_item(item)


def take_poses(writer: BatchWriter) -> list[ToolPoses]:
    """A writer process's call: the tool poses written since last asked."""
    return writer.take_poses()
