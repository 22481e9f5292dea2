"""The run log: every control cycle of a run written to MCAP, and read back.

Writing: :class:`RunLogger` is the cycle hook of a logged run; it writes the metadata and
embedded profiles first (:class:`~drfctl.mcapio.source.RunSource`), then the cycles in
batches, each batch's tool poses and path errors computed once (and kept for the run's
:class:`~drfctl.record.RunRecord`). The control loop only appends its cycle to a list and,
every :data:`BATCH` cycles, hands the list over (packed: :mod:`~drfctl.mcapio.packing`; in
one compiled call where it can be, else with Ctrl-C and SIGTERM held back around it); the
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
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl import __version__
from drfctl.errors import McapFileError
from drfctl.inputs import load_input
from drfctl.mcapio.batchwriter import (
    JOINT_STATES_TOPIC,
    NOMINAL_PATH_TOPIC,
    POSE_EVERY,
    ROBOT_DESCRIPTION_TOPIC,
    TF_TOPIC,
    TOOL_POSE_TOPIC,
    BatchWriter,
    take_poses,
    write_item,
)
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC, CycleColumns, parse_cycles
from drfctl.mcapio.foxglove import (
    FOXGLOVE_POSE_SCHEMA,
    FOXGLOVE_POSES_SCHEMA,
    FOXGLOVE_TRANSFORMS_SCHEMA,
    JOINT_STATE_SCHEMA,
    ROBOT_DESCRIPTION_SCHEMA,
    foxglove_poses,
)
from drfctl.mcapio.framing import KIND_RUN, PROFILE, McapContents, McapWriter, Source, read_mcap
from drfctl.mcapio.journal import Journal, JournalMismatchError
from drfctl.mcapio.logprocess import ChildWriter, ForwardedWriter, WriterProcess, available
from drfctl.mcapio.logspawn import SpawnedWriter, WriterRefusedError
from drfctl.mcapio.logspawn import available as spawn_available
from drfctl.mcapio.logwriter import WriterThread
from drfctl.mcapio.packing import (
    Batch,
    PackedCycles,
    PackedRows,
    Row,
    first,
    keep,
    keep_into,
    last,
    pack,
)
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
from drfctl.profiles import ScalingParams
from drfctl.record import RunRecord, ToolPoses
from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw
from drfctl.scaling.base import Command, CycleState
from drfctl.stream import ControllerStream, SimulatedStream

try:  # the signal module's C functions, without its enum wrappers (see _signals_deferred)
    import _signal
except ImportError:  # an interpreter without it
    _signal = signal  # type: ignore[assignment]

__all__ = [  # the run log's names its readers and tests take from here
    "BATCH",
    "JOINT_STATES_TOPIC",
    "NOMINAL_PATH_TOPIC",
    "POSE_EVERY",
    "ROBOT_DESCRIPTION_TOPIC",
    "TF_TOPIC",
    "TOOL_POSE_TOPIC",
    "PackedCycles",
    "PackedRows",
    "RunLogger",
    "open_run_log",
]

BATCH = 100  # cycles processed and flushed together: 0.2 s at T = 2 ms
QUEUE_BATCHES = 64  # batches queued for the writer thread (12.8 s of run at 2 ms)
#: batches the loop holds beyond them while the writer thread is behind (~230 kB each,
#: measured: ~60 MB, 51 s of run at 2 ms); past them the loop waits
HOLD_BATCHES = 256
#: cycles a sweep's worker keeps and writes after the loop (60 s of run at T = 2 ms, ~50 MB);
#: past them a forked writer process takes over (its copy of the log's memory buffer sent
#: back at the end), else the writer thread
DEFER_CYCLES = 30_000
#: wall time [s] of a run log file's loop whose cycles are kept and written after the loop
#: (the default run's whole loop); past it a writer process streams them
DEFER_S = 0.25
#: batches sent to a writer process per batch of the loop while some wait to be sent (those
#: kept before it, and those of its start): the backlog shrinks by two a batch
FEED_BATCHES = 3
#: batches a writer process started afresh may leave waiting while it starts (~1.1-1.5 s of
#: loop at 55-75 us a cycle, 3-4 x its usual start); past them the loop waits START_S [s]
#: more for it, none by default (no stall on the loop: a start that slow means a loaded
#: machine), and then gives it up for a forked writer or the thread
START_BATCHES = 200
START_S = 0.0

#: the signals a run turns into KeyboardInterrupt (Ctrl-C, and SIGTERM in run_logged)
INTERRUPTS = {signal.SIGINT, signal.SIGTERM}

STATUS_COMPLETED = "completed"
STATUS_INTERRUPTED = "interrupted"
STATUS_FAILED = "failed"


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Ctrl-C and SIGTERM held back until the block ends, then raised again (so that their
    own handlers run, once each, in the order they came): a KeyboardInterrupt raised inside
    a hand-over would lose the batch it had taken from the loop's list and not yet given to
    its writer. Outside the main thread (where Python runs no signal handler): nothing. A
    batch kept or sent in one compiled call (:meth:`RunLogger._at_once`) needs none: no
    Python code, so no signal handler, runs between taking its rows and giving them away.

    Not a blocked signal mask: a signal sent to the process is then taken by any other
    thread (numpy's BLAS has some), and Python still runs its handler in the main thread.
    The handlers are swapped with ``_signal``'s own functions, which :mod:`signal` wraps to
    turn handlers into enums (by raising and catching a ValueError for a Python handler):
    a hand-over's swap took 27 us so, 5.7 us this way (alone; 14-17 us in the loop, where
    its code is cold), and a kept hand-over's whole cycle went from 119 to 36 us."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        if signum not in held:
            held.append(signum)

    previous = {}
    for signum in INTERRUPTS:
        handler = _signal.getsignal(signum)
        # None: a handler set outside Python, which signal.signal could not put back
        if handler is not None and handler != _signal.SIG_IGN:
            previous[signum] = _signal.signal(signum, hold)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            _signal.signal(signum, handler)
        for i, signum in enumerate(held):
            try:
                _signal.raise_signal(signum)  # its handler runs here
            except BaseException:
                for later in held[i + 1 :]:  # their handlers run at the next check
                    os.kill(os.getpid(), later)
                raise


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
        spawn: bool = True,
    ) -> None:
        """``origin_ns``: the wall-clock time [ns since the epoch] of the first cycle's log
        time (now if None); ``threaded``: keep the first ``defer_cycles`` cycles, and all
        those handed over within ``defer_s`` [s] of wall time from the first batch, for
        after the loop (both 0: none, the log streams) and hand the rest to a writer
        (False: encode and write on the caller's thread at every batch, as drfctl did
        first; the same file every way); ``process``: the writer is a process where one
        may be (a file log, or an in-memory one forked), else a thread; ``spawn``: that
        process is a new interpreter (:class:`~drfctl.mcapio.logspawn.SpawnedWriter`) where
        it can be, else (or where it refuses) forked
        (:class:`~drfctl.mcapio.logprocess.WriterProcess`, from a process with one thread:
        :func:`~drfctl.mcapio.logprocess.available`)."""
        self.writer = writer
        self.robot = robot
        self.stream = stream
        self.params = params
        self.origin_ns = time.time_ns() if origin_ns is None else origin_ns
        self._rows: list[Row] = []
        self._poses: list[ToolPoses] = []
        writer.channel(CYCLE_TOPIC, CYCLE_SCHEMA)
        writer.channel(TOOL_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA)
        writer.channel(NOMINAL_PATH_TOPIC, FOXGLOVE_POSES_SCHEMA)
        writer.channel(ROBOT_DESCRIPTION_TOPIC, ROBOT_DESCRIPTION_SCHEMA)
        writer.channel(TF_TOPIC, FOXGLOVE_TRANSFORMS_SCHEMA)
        writer.channel(JOINT_STATES_TOPIC, JOINT_STATE_SCHEMA)
        self.encoder = BatchWriter(writer, robot, stream, params, self.origin_ns)
        tree = self.encoder.tree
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
                "frame_root": tree.root,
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
        t0, root = self.origin_ns, tree.root
        writer.write(NOMINAL_PATH_TOPIC, t0, foxglove_poses(t0, root, positions, quats))
        urdf = robot.urdf_bytes.decode("utf-8", errors="replace")
        writer.write(ROBOT_DESCRIPTION_TOPIC, t0, {"data": urdf})
        writer.flush()
        self.threaded = threaded
        self.defer_cycles = defer_cycles
        self.defer_s = defer_s
        self.clock = time.monotonic  # [s], for defer_s
        self._first_batch_s: float | None = None  # the clock at the first hand-over
        self._deferred: list[Batch] = []  # kept for after the loop
        self._kept = 0  # the cycles in them
        self._thread: WriterThread | None = None
        self.process = process
        self.spawn = process and spawn
        if not (threaded and self.spawn):
            writer.end_journal()  # no other interpreter will go on writing the file
        self._starting: SpawnedWriter | None = None  # a writer process not yet ready
        self._process: ChildWriter | None = None  # the writer process at work
        self._unsent: deque[Batch] = deque()  # batches for it, not yet sent
        self._inherited: list[Batch] = []  # the batches a forked writer inherited
        #: a batch is kept in one compiled call (see _at_once) until a writer takes over
        self._keeping = threaded
        #: the writer process's submit_rows once every batch before it is sent: a batch
        #: then goes to it in one compiled call
        self._send_rows: Callable[[list[Row], int], bool] | None = None
        #: why the writer process started afresh did not take the log (then forked)
        self.refused: str | None = None
        #: the first cycle the loop ran with a writer process at work (the cycles before it
        #: were kept for it); None if none took the log
        self.streaming_from: int | None = None

    def __call__(self, state: CycleState, cmd: Command) -> None:
        # the desired pose now, while the stream has it at hand from the controller's query
        # (a writer process computes its own: it is not sent)
        streaming = self._process is not None or self._starting is not None
        rows = self._rows
        rows.append((state, cmd, None if streaming else self.stream.pose(state.gamma)))
        if len(rows) >= BATCH and not self._at_once(rows):
            with _signals_deferred():
                self._hand_over()

    on_cycle = __call__

    def _at_once(self, rows: list[Row]) -> bool:
        """The batch ``rows`` kept or sent in one compiled call, where it can be: nothing
        then runs between taking the rows and giving them away, so no signal handlers are
        swapped around it (as :meth:`_hand_over`'s are: 6-17 us a batch); False where not
        (nothing done)."""
        send = self._send_rows
        if send is not None:
            return send(rows, self.robot.dof)
        return self._keeping and self._keep_rows(rows, self.robot.dof)

    def _hand_over(self) -> None:
        rows, self._rows = self._rows, []
        if not rows:
            return
        if not self.threaded:
            self.encoder.write_item(rows)
        elif self._process is not None or self._starting is not None:
            # packed now: a batch may wait here while the writer starts (~50 batches), and
            # its rows, alive that long, brought on the collector's full passes
            self._unsent.append(pack(rows, self.robot.dof))
            self._feed()
        elif self._thread is not None:
            self._thread.submit(rows)
        elif self._keep(len(rows)):
            self._deferred.append(keep(rows, self.robot.dof))  # packed: no objects for the gc
            self._kept += len(rows)
        else:  # a long run: a writer from here on, the kept cycles first
            self._keeping = False
            batch = keep(rows, self.robot.dof)  # packed as the kept ones, with their poses
            pending, self._deferred, self._kept = [*self._deferred, batch], [], 0
            if self.spawn and self.writer.resumable and spawn_available():
                try:
                    self._spawn(pending)
                    return
                except OSError:  # no process to be had (a limit on processes, memory)
                    pass
            self._start_writer(pending)

    def _spawn(self, pending: list[Batch]) -> None:
        """Start the writer process afresh; the ``pending`` batches wait until it is ready."""
        journal = self.writer.journal
        assert journal is not None  # resumable
        self.writer.flush_file()  # the file's bytes all written: the child compares them
        _, gamma, q = first(pending[0])
        gammas = [gamma, last(pending[-1])[1], self.stream.t_end]
        limits = self.robot.limits
        init = SpawnInit(
            path=self.writer.path,
            partial=self.writer.partial_path,
            journal=journal,
            origin_ns=self.origin_ns,
            T=self.params.T,
            singular_sigma=self.params.singular_sigma,
            joint_names=list(self.robot.joint_names),
            limits=[limits.q_min, limits.q_max, limits.qdot_max, limits.qddot_max],
            jerk=limits.qdddot_max,
            gammas=gammas,
            poses=[tuple(self.stream.pose(g)) for g in gammas],
            q=q,
            tool=self.encoder.tree.tool_poses(q[None]),
        )
        self._starting = SpawnedWriter(resume_batches, init, target=self.writer.path)
        self._unsent.extend(pending)

    def _start_writer(self, pending: list[Batch]) -> None:
        """A forked writer process, else the writer thread, for the ``pending`` batches
        first and every later one."""
        self.writer.end_journal()
        if self.process and self.writer.forkable and available():
            try:
                self._fork(pending)
                return
            except OSError:  # no process to be had (a limit on processes, memory)
                pass
        self.encoder.pause = _yield_gil
        self._thread = WriterThread(
            self.encoder.write_item, QUEUE_BATCHES, "drfctl-run-log", hold=HOLD_BATCHES
        )
        for batch in pending:
            self._thread.submit(batch)

    def _fork(self, pending: list[Batch]) -> None:
        """Fork the writer process; it writes the ``pending`` batches it inherits first.

        After a fork every page the loop writes to is copied first (copy on write): the
        ``pending`` cycles are kept here until the loop ends (freeing them at once writes
        to each of their pages: the largest stall of a long run's loop was 17 ms so, 4-8 ms
        with them kept)."""
        self.writer.flush_file()
        encoder = self.encoder
        written, encoder.poses = encoder.poses, []  # the child's list: what it writes
        try:
            self._process = WriterProcess(encoder, write_item, pending, target=self.writer.path)
        finally:
            encoder.poses = written
        self._inherited = pending
        self.streaming_from = last(pending[-1])[0] + 1
        self.writer.hand_over(ForwardedWriter(self._process))
        self._send_rows = self._process.submit_rows

    def _feed(self, most: int = FEED_BATCHES) -> None:
        """Send the writer process up to ``most`` waiting batches, in order; a process
        started afresh is first asked whether it is ready (handed the file then), and if it
        refused, the batches go to a forked process or the thread instead."""
        starting = self._starting
        if starting is not None:
            try:
                ready = starting.ready()
                if not ready and len(self._unsent) > START_BATCHES:
                    ready = starting.ready(START_S)
                    if not ready:
                        starting.kill()
                        raise WriterRefusedError(
                            f"it was not ready when {len(self._unsent)} batches waited"
                        )
            except WriterRefusedError as exc:
                self.refused = exc.reason
                self._starting = None
                pending = list(self._unsent)
                self._unsent.clear()
                self._start_writer(pending)
                return
            if not ready:
                return
            self._starting, self._process = None, starting
            self.writer.hand_over(ForwardedWriter(starting))
            self.streaming_from = last(self._unsent[-1])[0] + 1
        process = self._process
        assert process is not None
        dof = self.robot.dof
        for _ in range(min(most, len(self._unsent))):
            batch = self._unsent.popleft()  # a kept one packed already
            process.submit(pack(batch, dof) if isinstance(batch, list) else batch)
        if not self._unsent:
            self._send_rows = process.submit_rows

    def _keep_rows(self, rows: list[Row], n: int) -> bool:
        """The batch ``rows`` kept for after the loop in one compiled call, and emptied,
        where it is to be kept (see :meth:`_keep`) and of the packed layout."""
        count = len(rows)
        if not self._keep(count) or not keep_into(self._deferred, rows, n):
            return False
        self._kept += count
        return True

    def _keep(self, rows: int) -> bool:
        """Whether a batch of ``rows`` cycles is kept for after the loop."""
        if self._kept + rows <= self.defer_cycles:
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
        starting = self._starting
        if starting is not None:
            try:
                ready = starting.ready()
            except WriterRefusedError as exc:
                self.refused, ready = exc.reason, False
            if not ready:  # the loop is over before it was: the rest is written here
                starting.kill()
                self._starting = None
                self._deferred.extend(self._unsent)
                self._unsent.clear()
                self.writer.end_journal()
        if self._starting is not None or self._process is not None:
            self._feed(len(self._unsent))
        deferred, self._deferred, self._kept = self._deferred, [], 0
        for batch in deferred:
            self.encoder.write_item(batch)
        if self._thread is not None:
            self._thread.wait()
        if self._process is not None:
            self._poses.extend(self._process.call(take_poses))
            self._inherited = []

    def tool_poses(self) -> ToolPoses | None:
        """Write what is buffered; the tool poses and errors of every cycle seen (None
        before the first)."""
        self._drain()
        poses = [*self._poses, *self.encoder.take_poses()]
        self._poses = poses
        return ToolPoses.concat(poses) if poses else None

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


def _yield_gil() -> None:
    """On the writer thread: hand the GIL back to the control loop (``time.sleep(0)``
    releases it), so the loop waits for one step of a batch at most."""
    time.sleep(0)


@dataclass(frozen=True)
class SpawnInit:
    """What a run log's writer process started afresh is given: the log's file and the
    journal of its header (from which it rebuilds the run's robot, scaling and stream as a
    reader would), and values of the run's own to check what it rebuilt against: T [s],
    singular_sigma, the joint names and limits, the desired poses at ``gammas`` [s], the
    tool pose (positions (1, 3) [m], rotations (1, 3, 3)) at ``q`` [rad]."""

    path: Path
    partial: Path  # the file being written: ``path``'s partial name in the run's process
    journal: Journal
    origin_ns: int
    T: float
    singular_sigma: float
    joint_names: list[str]
    limits: list[np.ndarray]  # q_min, q_max [rad], qdot_max [rad/s], qddot_max [rad/s^2]
    jerk: np.ndarray | None  # qdddot_max [rad/s^3]
    gammas: list[float]
    poses: list[tuple[np.ndarray, np.ndarray]]
    q: np.ndarray
    tool: tuple[np.ndarray, np.ndarray]


def _same(a: Any, b: Any) -> bool:
    """Equal to the bit (arrays, or sequences of them, NaN equal to NaN)."""
    if a is None or b is None:
        return a is b
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    x, y = np.asarray(a), np.asarray(b)
    return x.shape == y.shape and x.tobytes() == y.tobytes()


def resume_batches(init: SpawnInit) -> tuple[BatchWriter, Any]:
    """In a writer process started afresh: the run's inputs rebuilt from the log's header
    (the journal's metadata and attachments, as :func:`open_run_log` reads them), checked
    against the run's own values, and a batch writer going on with the file. Raises
    WriterRefusedError where they differ (the run's stream or robot is not the one the log
    embeds), or the file is not what the journal wrote."""
    metadata, attachments = init.journal.embedded()
    contents = McapContents(init.path, metadata=metadata, attachments=attachments)
    inputs = run_inputs(contents)
    robot, params, stream = inputs.robot, inputs.params, inputs.stream
    lim = robot.limits
    checks = {
        "T": (params.T, init.T),
        "singular_sigma": (params.singular_sigma, init.singular_sigma),
        "joint limits": ([lim.q_min, lim.q_max, lim.qdot_max, lim.qddot_max], init.limits),
        "jerk limit": (lim.qdddot_max, init.jerk),
        "desired poses": ([tuple(stream.pose(g)) for g in init.gammas], init.poses),
    }
    if robot.joint_names != init.joint_names:
        raise WriterRefusedError("the rebuilt robot's joints differ from the run's")
    for name, (rebuilt, run) in checks.items():
        if not _same(rebuilt, run):
            raise WriterRefusedError(f"the rebuilt {name} differ from the run's")
    try:
        writer = McapWriter.resume(init.path, init.partial, init.journal)
    except JournalMismatchError as exc:
        raise WriterRefusedError(str(exc)) from None
    encoder = BatchWriter(writer, robot, stream, params, init.origin_ns)
    if not _same(encoder.tree.tool_poses(init.q[None]), init.tool):
        writer.close()
        raise WriterRefusedError("the rebuilt robot's tool pose differs from the run's")
    return encoder, write_item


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


@dataclass(frozen=True)
class RunInputs:
    """A run log's inputs rebuilt from what it embeds (see :class:`LoggedRun`)."""

    header: RunHeader
    robot: Robot
    params: ScalingParams
    stream: ControllerStream
    override: SpeedOverride | None
    source: RunSource
    loaded: LoadedStream | None


def run_inputs(contents: McapContents) -> RunInputs:
    """The robot, scaling, stream and override of a run log, rebuilt from its embedded
    profiles (its ``metadata`` and ``attachments``)."""
    path = contents.path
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
    return RunInputs(header, robot, params, stream, override, run_source, loaded)


def open_run_log(source: Source, contents: McapContents | None = None) -> LoggedRun:
    """Open a run log (a path or its bytes; ``contents`` if already read): its robot,
    scaling, stream and override rebuilt from the embedded profiles, its cycles parsed."""
    contents = contents or read_mcap(source)
    path = contents.path
    if contents.kind != KIND_RUN:
        raise McapFileError(path, "not a drfctl run log")
    inputs = run_inputs(contents)
    header, robot, params, stream = inputs.header, inputs.robot, inputs.params, inputs.stream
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
        inputs.override,
        inputs.source,
        inputs.loaded,
        cycles,
        record,
        status,
    )
