"""The run log: every control cycle of a run written to MCAP, and read back.

Writing: :class:`RunLogger` is the cycle hook of a logged run; it writes the metadata and
embedded profiles first (:class:`~drfctl.mcapio.source.RunSource`), then the cycles in
batches, each batch's tool poses and path errors computed once (and kept for the run's
:class:`~drfctl.record.RunRecord`). The control loop only appends its cycle to a list; the
batches are encoded and written as the run goes by a writer process forked for them
(:class:`~drfctl.mcapio.logprocess.WriterProcess`, where one may be) or a writer thread
(:class:`~drfctl.mcapio.logwriter.WriterThread`), so a killed run's log keeps all but its
last batches. A logger told to keep cycles holds them and writes them after the loop,
where no work shares the loop's time (a streaming writer slows a loop on the same cores:
the thread by 30-50 %, the process by 15-25 %): up to ``defer_cycles`` of them (a sweep's
worker, whose log is a memory buffer until its case ends) or those of the loop's first
``defer_s`` of wall time (a run log file: :data:`DEFER_S`, so a run that ends sooner is
written after it, and a killed one loses at most that much); past them a writer takes
over. Log times are wall-clock: the run's start (``log_time_origin_ns`` in the ``drfctl``
metadata) plus the run time t of the cycle; every message keeps t itself.

Reading: :func:`open_run_log` rebuilds a run's inputs
(robot, scaling, stream, method, t_end, override) from what the log embeds and its record
from the logged cycles, for replay, view, inspect and paper alike.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl import __version__
from drfctl.errors import McapFileError
from drfctl.inputs import load_input
from drfctl.limits import JointBox, default_limits
from drfctl.mcapio.cycles import (
    CYCLE_SCHEMA,
    CYCLE_TOPIC,
    CycleBatch,
    CycleColumns,
    cycle_messages,
    parse_cycles,
)
from drfctl.mcapio.foxglove import (
    FOXGLOVE_POSE_SCHEMA,
    FOXGLOVE_POSES_SCHEMA,
    FOXGLOVE_TRANSFORMS_SCHEMA,
    JOINT_STATE_SCHEMA,
    ROBOT_DESCRIPTION_SCHEMA,
    foxglove_pose,
    foxglove_poses,
    foxglove_transforms,
    joint_state,
    seconds_to_ns,
)
from drfctl.mcapio.frametree import FrameTree
from drfctl.mcapio.framing import KIND_RUN, PROFILE, McapContents, McapWriter, Source, read_mcap
from drfctl.mcapio.logprocess import ForwardedWriter, WriterProcess, available
from drfctl.mcapio.logwriter import WriterThread
from drfctl.mcapio.recording import LoadedStream
from drfctl.mcapio.source import (
    STREAM_ATTACHMENT,
    RunSource,
    embedded_robot,
    embedded_scaling,
    embedded_task,
)
from drfctl.metrics import RunMetrics
from drfctl.override import SpeedOverride, check_samples
from drfctl.planner import Pose
from drfctl.profiles import ScalingParams
from drfctl.record import RunRecord, ToolPoses, pose_errors
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
from drfctl.scaling.base import Command, CycleState, ScalerStep, reported_tool_poses
from drfctl.stream import ControllerStream, SimulatedStream

TOOL_POSE_TOPIC = "/drf/tool_pose"
NOMINAL_PATH_TOPIC = "/drf/nominal_path"
ROBOT_DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC = "/tf"
JOINT_STATES_TOPIC = "/joint_states"
BATCH = 100  # cycles processed and flushed together: 0.2 s at T = 2 ms
POSE_EVERY = 5  # tool pose, frame tree, joint states: every 5th cycle (100 Hz at T = 2 ms)
QUEUE_BATCHES = 64  # batches queued for the writer thread (12.8 s of run at 2 ms)
#: batches the loop holds beyond them while the writer thread is behind (~230 kB each,
#: measured: ~60 MB, 51 s of run at 2 ms); past them the loop waits
HOLD_BATCHES = 256
#: cycles a sweep's worker keeps and writes after the loop (60 s of run at T = 2 ms, ~50 MB);
#: past them the writer thread takes over
DEFER_CYCLES = 30_000
#: wall time [s] of a run log file's loop whose cycles are kept and written after the loop
#: (the default run's whole loop); past it the writer thread streams them
DEFER_S = 0.25
SLICE = 5  # cycles the writer thread writes between handing the GIL back to the loop

STATUS_COMPLETED = "completed"
STATUS_INTERRUPTED = "interrupted"
STATUS_FAILED = "failed"


Row = tuple[CycleState, Command, Pose | None]  # a cycle, and the desired pose at its gamma


@dataclass(frozen=True)
class PackedRows:
    """A batch of cycles packed to send to a writer process: the scalars as tuples, the
    joint vectors as one flat array each (100 cycles pickle in ~190 us this way, ~460 us
    as arrays of rows, ~2 ms as the objects). The desired poses are not sent: the child's
    copy of the stream computes them (the same numbers)."""

    state: list[tuple[Any, ...]]  # k, t [s], gamma [s], gamma_dot_prev [-], override [-]
    q: np.ndarray  # (N n,) [rad]
    qdot_prev: np.ndarray  # (N n,) [rad/s]
    qddot_prev: np.ndarray  # (N n,) [rad/s^2]
    outer: list[tuple[Any, ...]]  # u, u_f, e_gamma [s], gamma_ref [s], gamma_dot_ref
    step: list[tuple[Any, ...]]  # gamma_dot, status, solve_time_us, sigma_min, caps
    qdot: np.ndarray  # (N n,) [rad/s]

    @classmethod
    def of(cls, rows: list[Row]) -> PackedRows:
        states = [r[0] for r in rows]
        cmds = [r[1] for r in rows]
        steps = [c.step for c in cmds]
        return cls(
            [(s.k, s.t, s.gamma, s.gamma_dot_prev, s.override) for s in states],
            np.concatenate([s.q for s in states]),
            np.concatenate([s.qdot_prev for s in states]),
            np.concatenate([s.qddot_prev for s in states]),
            [c[1:] for c in cmds],
            [
                (
                    p.gamma_dot,
                    p.status,
                    p.solve_time_us,
                    p.sigma_min,
                    p.gamma_dot_cap,
                    p.envelope_cap,
                )
                for p in steps
            ],
            np.concatenate([p.qdot for p in steps]),
        )

    def rows(self, stream: ControllerStream) -> list[Row]:
        """The cycles again, with the desired poses from ``stream``."""
        shape = (len(self.state), -1)
        q, qdot_prev, qddot_prev, qdot = (
            a.reshape(shape) for a in (self.q, self.qdot_prev, self.qddot_prev, self.qdot)
        )
        out = []
        for i, ((k, t, gamma, gdp, ov), outer, (gd, status, *rest)) in enumerate(
            zip(self.state, self.outer, self.step, strict=True)
        ):
            state = CycleState(k, t, q[i], qdot_prev[i], gamma, gdp, qddot_prev[i], ov)
            step = ScalerStep(qdot[i], gd, status, *rest)
            out.append((state, Command(step, *outer), stream.pose(gamma)))
        return out


@dataclass(frozen=True)
class RunHeader:
    """The inputs of a run a log names: method, nominal duration t_end [s], task name and
    the command line; ``stream``: the replayed recording's file name, or "simulated"."""

    method: str
    t_end: float
    task: str
    stream: str
    command_line: list[str]


class RunLogger:
    """Cycle hook that streams a run into an MCAP run log (call it with each cycle)."""

    def __init__(
        self,
        writer: McapWriter,
        robot: Robot,
        stream: ControllerStream,
        params: ScalingParams,
        method: str,
        source: RunSource,
        command_line: list[str],
        *,
        origin_ns: int | None = None,
        threaded: bool = True,
        defer_cycles: int = 0,
        defer_s: float = 0.0,
        process: bool = True,
    ) -> None:
        """``origin_ns``: the wall-clock time [ns since the epoch] of the first cycle's log
        time (now if None); ``threaded``: keep the first ``defer_cycles`` cycles, and all
        those handed over within ``defer_s`` [s] of wall time from the first batch, for
        after the loop (both 0: none, the log streams) and hand the rest to a writer thread
        (False: encode and write on the caller's thread at every batch, as drfctl did
        first; the same file every way); ``process``: the rest goes to a writer process
        forked then instead, where one may be (a file log, on Linux, from a process with
        one thread: :func:`~drfctl.mcapio.logprocess.available`), so that its work does
        not hold the loop's GIL."""
        self.writer = writer
        self.robot = robot
        self.stream = stream
        self.T = params.T
        self.singular_sigma = params.singular_sigma
        self.origin_ns = time.time_ns() if origin_ns is None else origin_ns
        self.box = JointBox(default_limits(robot.limits))
        self.tree = FrameTree.of(robot)
        self._rows: list[Row] = []
        self._poses: list[ToolPoses] = []
        writer.channel(CYCLE_TOPIC, CYCLE_SCHEMA)
        writer.channel(TOOL_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA)
        writer.channel(NOMINAL_PATH_TOPIC, FOXGLOVE_POSES_SCHEMA)
        writer.channel(ROBOT_DESCRIPTION_TOPIC, ROBOT_DESCRIPTION_SCHEMA)
        writer.channel(TF_TOPIC, FOXGLOVE_TRANSFORMS_SCHEMA)
        writer.channel(JOINT_STATES_TOPIC, JOINT_STATE_SCHEMA)
        writer.metadata(
            PROFILE,
            {
                "kind": KIND_RUN,
                "version": __version__,
                "command_line": json.dumps(command_line),
                "method": method,
                "t_end": repr(stream.t_end),
                "robot": source.robot_name,
                "task": source.task_name,
                "stream": source.stream_name or "simulated",
                "joint_names": json.dumps(robot.joint_names),
                "log_time_origin_ns": str(self.origin_ns),
                "frame_root": self.tree.root,
            },
        )
        source.write(writer)
        writer.metadata("scaling", {k: repr(v) for k, v in params.as_dict().items()})
        if stream.speed_override is not None:
            writer.metadata(
                "speed_override",
                {
                    "name": stream.speed_override.name,
                    "points": json.dumps(stream.speed_override.as_rows()),
                },
            )
        # the nominal path once, every 10 ms of nominal time, for a 3D panel
        gammas = np.append(np.arange(0.0, stream.t_end, 0.01), stream.t_end)
        sps = [stream.setpoint(float(g)) for g in gammas]
        positions = [sp.position.tolist() for sp in sps]
        quats = quaternions_xyzw(np.array([sp.rotation for sp in sps]))
        t0, root = self.origin_ns, self.tree.root
        writer.write(NOMINAL_PATH_TOPIC, t0, foxglove_poses(t0, root, positions, quats))
        urdf = robot.urdf_bytes.decode("utf-8", errors="replace")
        writer.write(ROBOT_DESCRIPTION_TOPIC, t0, {"data": urdf})
        writer.flush()
        self.threaded = threaded
        self.defer_cycles = defer_cycles
        self.defer_s = defer_s
        self.clock = time.monotonic  # [s], for defer_s
        self._first_batch_s: float | None = None  # the clock at the first hand-over
        self._deferred: list[list[Row]] = []
        self._thread: WriterThread | None = None
        self.process = process
        self._process: WriterProcess[RunLogger] | None = None
        self._inherited: list[list[Row]] = []  # the batches the writer process inherited

    def __call__(self, state: CycleState, cmd: Command) -> None:
        # the desired pose now, while the stream has it at hand from the controller's query
        # (a writer process computes its own: it is not sent)
        pose = self.stream.pose(state.gamma) if self._process is None else None
        self._rows.append((state, cmd, pose))
        if len(self._rows) >= BATCH:
            self._hand_over()

    on_cycle = __call__

    def _hand_over(self) -> None:
        rows, self._rows = self._rows, []
        if not rows:
            return
        if not self.threaded:
            self._write_batch(rows)
        elif self._process is not None:
            self._process.submit(PackedRows.of(rows))
        elif self._thread is not None:
            self._thread.submit(rows)
        elif self._keep(len(rows)):
            self._deferred.append(rows)
        else:  # a long run: a writer from here on, the kept cycles first
            pending, self._deferred = [*self._deferred, rows], []
            if self.process and self.writer.forkable and available():
                try:
                    self._start_process(pending)
                    return
                except OSError:  # no process to be had (a limit on processes, memory)
                    pass
            self._thread = WriterThread(
                self._write_batch, QUEUE_BATCHES, "drfctl-run-log", hold=HOLD_BATCHES
            )
            for batch in pending:
                self._thread.submit(batch)

    def _start_process(self, pending: list[list[Row]]) -> None:
        """Fork the writer process; it writes the ``pending`` batches it inherits first.

        After a fork every page the loop writes to is copied first (copy on write): the
        ``pending`` cycles are kept here until the loop ends (freeing them at once writes
        to each of their pages: the largest stall of a long run's loop was 17 ms so, 4-8 ms
        with them kept)."""
        self.writer.flush_file()
        written, self._poses = self._poses, []  # the child's list: what it writes
        try:
            self._process = WriterProcess(
                self, RunLogger._write_item, pending, target=self.writer.path, name="drfctl-run-log"
            )
        finally:
            self._poses = written
        self._inherited = pending
        self.writer.hand_over(ForwardedWriter(self._process))

    def _write_item(self, item: list[Row] | PackedRows) -> None:
        """In the writer process: a batch inherited at the fork, or one sent since."""
        self._write_batch(item.rows(self.stream) if isinstance(item, PackedRows) else item)

    def _take_poses(self) -> list[ToolPoses]:
        """In the writer process: the tool poses of the batches written since last asked."""
        poses, self._poses = self._poses, []
        return poses

    def _keep(self, rows: int) -> bool:
        """Whether a batch of ``rows`` cycles is kept for after the loop."""
        if sum(map(len, self._deferred)) + rows <= self.defer_cycles:
            return True
        if not self.defer_s:
            return False
        now = self.clock()
        if self._first_batch_s is None:
            self._first_batch_s = now
        return now - self._first_batch_s < self.defer_s

    def _drain(self) -> None:
        """Write what is buffered and wait until it is written (errors raised here)."""
        self._hand_over()
        deferred, self._deferred = self._deferred, []
        for batch in deferred:
            self._write_batch(batch)
        if self._thread is not None:
            self._thread.wait()
        if self._process is not None:
            self._poses.extend(self._process.call(RunLogger._take_poses))
            self._inherited = []

    def tool_poses(self) -> ToolPoses | None:
        """Write what is buffered; the tool poses and errors of every cycle seen (None
        before the first)."""
        self._drain()
        return ToolPoses.concat(self._poses) if self._poses else None

    def _pause(self) -> None:
        """On the writer thread: hand the GIL back to the control loop (``time.sleep(0)``
        releases it), so the loop waits for one step of the batch at most."""
        if self._thread is not None:
            time.sleep(0)

    def _write_batch(self, rows: list[Row]) -> None:
        """Encode and write a batch: its tool poses, path errors, messages computed once for
        the batch (vectorised), with a pause between steps and every SLICE cycles written."""
        T, pause = self.T, self._pause
        states, cmds, sps = (list(x) for x in zip(*rows, strict=True))
        q = np.array([s.q for s in states])
        qdot = np.array([c.qdot for c in cmds])
        qdot_prev = np.array([s.qdot_prev for s in states])
        qddot_prev = np.array([s.qddot_prev for s in states])
        # the scaler's own kinematics where it reported them (the same bits), else the tree's
        reported = reported_tool_poses([c.step for c in cmds])
        positions, rotations = reported or self.tree.tool_poses(q)
        pause()
        tool = ToolPoses(positions, rotations, pose_errors(self.stream.path, positions, rotations))
        self._poses.append(tool)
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
                pose = foxglove_pose(
                    t_ns, root, tool.positions[i].tolist(), batch.tool_quat[i].tolist()
                )
                write(TOOL_POSE_TOPIC, t_ns, pose, sequence=state.k)
                write(TF_TOPIC, t_ns, foxglove_transforms(t_ns, frames[i]), sequence=state.k)
                joints = joint_state(t_ns, names, q[i], qdot[i])
                write(JOINT_STATES_TOPIC, t_ns, joints, sequence=state.k)
            if i % SLICE == SLICE - 1:
                pause()
        self.writer.flush()

    def finish(
        self,
        status: str,
        metrics: RunMetrics | None = None,
        error: str = "",
        q_final: np.ndarray | None = None,
    ) -> None:
        """Write what is buffered, end the writer thread, and write the summary record
        (status, metrics, error)."""
        self._drain()
        if self._thread is not None:
            self._thread.close()
        summary: dict[str, Any] = {"status": status, "error": error}
        if metrics is not None:
            summary.update(metrics.as_dict())
        if q_final is not None:
            summary["q_final"] = q_final.tolist()
        self.writer.metadata("summary", summary)


@dataclass(frozen=True)
class LoggedRun:
    """A run log opened: the run's inputs rebuilt from what it embeds, and its cycles.

    ``record`` (the trace rebuilt from the logged cycles, with tool poses and path errors)
    and ``cycles`` (every logged field as columns) are None for a log without cycles;
    ``loaded``: the replayed recording, for a run on a recorded stream; ``status``: the
    summary's (completed, interrupted, failed), or "unfinished" for a truncated log.
    """

    path: Path
    contents: McapContents
    header: RunHeader
    robot: Robot
    params: ScalingParams
    stream: ControllerStream
    override: SpeedOverride | None
    source: RunSource
    loaded: LoadedStream | None
    cycles: CycleColumns | None
    record: RunRecord | None
    status: str

    @property
    def method(self) -> str:
        return self.header.method

    @property
    def t_end(self) -> float:
        return self.header.t_end

    @property
    def plane(self) -> str:
        """The task's working plane ("xy" if unknown)."""
        if isinstance(self.stream, SimulatedStream):
            return self.stream.task.plane
        return (self.loaded.plane if self.loaded else None) or "xy"


def _header(contents: McapContents) -> RunHeader:
    meta = contents.metadata.get(PROFILE, {})
    try:
        return RunHeader(
            method=meta["method"],
            t_end=float(meta["t_end"]),
            task=meta.get("task", ""),
            stream=meta.get("stream", "simulated"),
            command_line=json.loads(meta.get("command_line", "[]")),
        )
    except (KeyError, ValueError) as exc:
        raise McapFileError(contents.path, f"run metadata incomplete: {exc}") from None


def _override(contents: McapContents) -> SpeedOverride | None:
    ov = contents.metadata.get("speed_override")
    if ov is None:
        return None
    try:
        rows = [tuple(r) for r in json.loads(ov.get("points", "[]"))]
    except (ValueError, TypeError) as exc:
        raise McapFileError(contents.path, f"speed_override metadata: {exc}") from None
    source = f"{contents.path} (speed_override metadata)"
    return check_samples(source, rows, name=ov.get("name", ""))


def open_run_log(source: Source, contents: McapContents | None = None) -> LoggedRun:
    """Open a run log (a path or its bytes; ``contents`` if already read): its robot,
    scaling, stream and override rebuilt from the embedded profiles, its cycles parsed."""
    contents = contents or read_mcap(source)
    path = contents.path
    if contents.kind != KIND_RUN:
        raise McapFileError(path, "not a drfctl run log")
    header = _header(contents)
    override = _override(contents)
    robot = embedded_robot(contents)
    params = embedded_scaling(contents)
    loaded = None
    if STREAM_ATTACHMENT in contents.attachments:
        loaded = load_input(  # a CSV or a bag is read again as it was replayed
            contents.attachments[STREAM_ATTACHMENT],
            robot,
            speed_override=override,
            name=f"{path} ({STREAM_ATTACHMENT} attachment)",
            file_name=header.stream,
        )
        stream: ControllerStream = loaded.stream
        override = loaded.stream.speed_override
        run_source = RunSource.of_recording(
            robot,
            loaded.stream.name,
            loaded.task_toml,
            header.stream,
            contents.attachments[STREAM_ATTACHMENT],
        )
    else:
        task = embedded_task(contents)
        stream = SimulatedStream(robot, task, params, header.t_end, override)
        run_source = RunSource.of(robot, task)
    messages = [m for _, m in contents.messages.get(CYCLE_TOPIC, [])]
    cycles = parse_cycles(str(path), messages) if messages else None
    record = None
    if cycles is not None:
        record = RunRecord.of(robot, stream.path, cycles.trace(params.T, header.t_end))
    summary = contents.metadata.get("summary")
    status = summary.get("status", "unfinished") if summary else "unfinished"
    return LoggedRun(
        path,
        contents,
        header,
        robot,
        params,
        stream,
        override,
        run_source,
        loaded,
        cycles,
        record,
        status,
    )
