"""The run log: every control cycle of a run written to MCAP as it happens."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl import __version__
from drfctl.limits import JointBox, default_limits
from drfctl.mcaplog import (
    CYCLE_SCHEMA,
    CYCLE_TOPIC,
    FOXGLOVE_POSE_SCHEMA,
    FOXGLOVE_POSES_SCHEMA,
    KIND_RUN,
    NOMINAL_PATH_TOPIC,
    TOOL_POSE_TOPIC,
    McapWriter,
    foxglove_pose,
    foxglove_poses,
    seconds_to_ns,
)
from drfctl.metrics import RunMetrics, pose_errors
from drfctl.planner import Setpoint
from drfctl.profiles import ScalingParams
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
from drfctl.scaling.base import Command, CycleState
from drfctl.stream import ControllerStream

BATCH = 100  # cycles processed and flushed together: 0.2 s at T = 2 ms
POSE_EVERY = 5  # the Foxglove tool-pose channel at every 5th cycle (100 Hz at T = 2 ms)

STATUS_COMPLETED = "completed"
STATUS_INTERRUPTED = "interrupted"
STATUS_FAILED = "failed"


@dataclass(frozen=True)
class RunSource:
    """What a run log must embed to be re-run: profiles as text, the URDF, the stream.

    robot_toml / task_toml: profile texts (task_toml is empty for a recorded stream);
    urdf_name: the URDF path relative to the robot profile, urdf: its bytes;
    stream_mcap: the recorded stream file the run replayed, if any.
    """

    robot_name: str
    robot_toml: str
    urdf_name: str
    urdf: bytes
    task_name: str
    task_toml: str
    stream_name: str = ""
    stream_mcap: bytes = b""


class RunLogger:
    """Cycle hook that streams a run into an MCAP run log."""

    def __init__(
        self,
        writer: McapWriter,
        robot: Robot,
        stream: ControllerStream,
        params: ScalingParams,
        method: str,
        t_end: float,
        source: RunSource,
        command_line: list[str],
    ) -> None:
        self.writer = writer
        self.robot = robot
        self.stream = stream
        self.T = params.T
        self.singular_sigma = params.singular_sigma
        self.box = JointBox(default_limits(robot.limits))
        self._rows: list[tuple[CycleState, Command, Setpoint]] = []
        writer.channel(CYCLE_TOPIC, CYCLE_SCHEMA)
        writer.channel(TOOL_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA)
        writer.channel(NOMINAL_PATH_TOPIC, FOXGLOVE_POSES_SCHEMA)
        writer.metadata(
            "drfctl",
            {
                "kind": KIND_RUN,
                "version": __version__,
                "command_line": json.dumps(command_line),
                "method": method,
                "t_end": repr(t_end),
                "robot": source.robot_name,
                "task": source.task_name,
                "stream": source.stream_name or "simulated",
                "joint_names": json.dumps(robot.joint_names),
            },
        )
        writer.metadata(
            "robot_profile",
            {"name": source.robot_name, "toml": source.robot_toml, "urdf": source.urdf_name},
        )
        writer.metadata("task_profile", {"name": source.task_name, "toml": source.task_toml})
        writer.metadata("scaling", {k: repr(v) for k, v in params.as_dict().items()})
        if stream.speed_override is not None:
            writer.metadata(
                "speed_override",
                {
                    "name": stream.speed_override.name,
                    "points": json.dumps(stream.speed_override.as_rows()),
                },
            )
        writer.attachment(source.urdf_name, "application/xml", source.urdf)
        if source.stream_mcap:
            writer.attachment("stream.mcap", "application/x-mcap", source.stream_mcap)
        # the nominal path once, every 10 ms of nominal time, for a 3D panel
        gammas = np.append(np.arange(0.0, stream.t_end, 0.01), stream.t_end)
        sps = [stream.setpoint(float(g)) for g in gammas]
        writer.write(
            NOMINAL_PATH_TOPIC,
            0,
            foxglove_poses(
                0,
                "base",
                [sp.position.tolist() for sp in sps],
                quaternions_xyzw(np.array([sp.rotation for sp in sps])),
            ),
        )
        writer.flush()

    def on_cycle(self, state: CycleState, cmd: Command) -> None:
        # the desired pose now, while the stream has it at hand from the controller's query
        self._rows.append((state, cmd, self.stream.setpoint(state.gamma)))
        if len(self._rows) >= BATCH:
            self._write_batch()

    def _write_batch(self) -> None:
        rows, self._rows = self._rows, []
        if not rows:
            return
        robot, T = self.robot, self.T
        q = np.array([r[0].q for r in rows])
        qdot = np.array([r[1].qdot for r in rows])
        qdot_prev = np.array([r[0].qdot_prev for r in rows])
        qddot_prev = np.array([r[0].qddot_prev for r in rows])
        positions, rotations = robot.tool_poses(q)
        errors = pose_errors(self.stream.path, positions, rotations)
        tool_quat = quaternions_xyzw(rotations)
        desired_quat = quaternions_xyzw(np.array([r[2].rotation for r in rows]))
        active = self.box.active(qdot, q, qdot_prev, T, qddot_prev=qddot_prev)
        qddot = (qdot - qdot_prev) / T
        qdddot = (qddot - qddot_prev) / T
        for i, (state, cmd, sp) in enumerate(rows):
            t_ns = seconds_to_ns(state.t)
            tool_q = tool_quat[i]
            self.writer.write(
                CYCLE_TOPIC,
                t_ns,
                {
                    "cycle": state.k,
                    "t": state.t,
                    "gamma": state.gamma,
                    "gamma_ref": cmd.gamma_ref,
                    "gamma_dot": cmd.gamma_dot,
                    "gamma_dot_ref": cmd.gamma_dot_ref,
                    "u": cmd.u,
                    "u_f": cmd.u_f,
                    "e_gamma": cmd.e_gamma,
                    "override": state.override,
                    "gamma_dot_cap": cmd.step.gamma_dot_cap,
                    "q": q[i],
                    "qdot": qdot[i],
                    "qddot": qddot[i],
                    "qdddot": qdddot[i],
                    "tool_pose": {"position": positions[i], "quaternion": tool_q},
                    "desired_pose": {"position": sp.position, "quaternion": desired_quat[i]},
                    "e_translation_m": float(errors.translation_m[i]),
                    "e_angle_rad": float(errors.angle_rad[i]),
                    "active": {name: mask[i] for name, mask in active.items()},
                    "qp_status": cmd.step.status,
                    "solve_time_us": cmd.step.solve_time_us,
                    "sigma_min": cmd.step.sigma_min,
                    "near_singular": bool(cmd.step.sigma_min < self.singular_sigma),
                },
                sequence=state.k,
            )
            if state.k % POSE_EVERY == 0:
                self.writer.write(
                    TOOL_POSE_TOPIC,
                    t_ns,
                    foxglove_pose(t_ns, "base", positions[i].tolist(), tool_q.tolist()),
                    sequence=state.k,
                )
        self.writer.flush()

    def finish(
        self,
        status: str,
        metrics: RunMetrics | None = None,
        error: str = "",
        q_final: np.ndarray | None = None,
    ) -> None:
        """Write what is buffered and the summary record (status, metrics, error)."""
        self._write_batch()
        summary: dict[str, Any] = {"status": status, "error": error}
        if metrics is not None:
            summary.update(metrics.as_dict())
        if q_final is not None:
            summary["q_final"] = q_final.tolist()
        self.writer.metadata("summary", summary)


def source_from_profiles(
    robot_path: Path, task_path: Path | None, robot: Robot, task_name: str
) -> RunSource:
    """The :class:`RunSource` of a run on profile files."""
    return RunSource(
        robot_name=robot.name,
        robot_toml=robot_path.read_text(),
        urdf_name=robot.urdf_path.name,
        urdf=robot.urdf_path.read_bytes(),
        task_name=task_name,
        task_toml=task_path.read_text() if task_path else "",
    )
