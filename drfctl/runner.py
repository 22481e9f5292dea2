"""One run end to end: stream, controller, closed loop, record, metrics, and the run log."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import IO, TYPE_CHECKING

from drfctl.errors import DrfctlError, InterruptedRunError, PathNotTraversedError
from drfctl.metrics import RunMetrics, run_metrics
from drfctl.outputs import OutputWriteError
from drfctl.profiles import ScalingParams, TaskProfile, load_robot, load_scaling, load_task
from drfctl.record import PoseRecorder, RunRecord
from drfctl.robot import Robot
from drfctl.scaling import make_controller
from drfctl.simulate import CycleHook, ProgressHook, Trace, cycle_budget, simulate
from drfctl.stream import ControllerStream, SimulatedStream

if TYPE_CHECKING:
    from drfctl.mcapio.source import RunSource

UNSCALED = "none"  # the method that sends the nominal trajectory as it is

__all__ = [
    "InterruptedRunError",
    "Progress",
    "RunResult",
    "run_case",
    "run_logged",
    "run_stream",
]


@dataclass(frozen=True)
class RunResult:
    """A finished run: its inputs, its record (every cycle, tool poses) and the metrics;
    setup_s [s]: the time the method's controller took to set up before the first cycle
    (the look-ahead envelope's computation; about 0 for the feedback methods)."""

    robot: Robot
    params: ScalingParams
    method: str
    stream: ControllerStream
    record: RunRecord
    metrics: RunMetrics
    setup_s: float = 0.0

    @property
    def trace(self) -> Trace:
        return self.record.trace


def run_stream(
    robot: Robot,
    stream: ControllerStream,
    params: ScalingParams,
    method: str,
    task_name: str,
    on_cycle: CycleHook | None = None,
    progress: ProgressHook | None = None,
) -> RunResult:
    """Scale ``stream`` with ``method`` on ``robot`` in closed loop and measure the run.

    A hook that already computes the tool poses (the run logger) hands them to the record;
    ``progress``: see :func:`~drfctl.simulate.simulate`.
    """
    cycle_budget(params, stream.t_end)  # the work bound, before the controller's set-up
    controller = make_controller(method, robot, stream, params)
    trace = simulate(robot, stream, controller, params, on_cycle, progress)
    poses = on_cycle.tool_poses() if isinstance(on_cycle, PoseRecorder) else None
    record = RunRecord.of(robot, stream.path, trace, poses)
    metrics = run_metrics(robot, record, task_name, method, params.singular_sigma, stream.path)
    if not metrics.traversed and method != UNSCALED:  # a scaler's one job; none: a warning
        raise PathNotTraversedError(metrics.path_miss_m, metrics.e_max_m)
    return RunResult(robot, params, method, stream, record, metrics, controller.setup_s)


def run_case(
    robot: Robot,
    task: TaskProfile,
    params: ScalingParams,
    method: str,
    t_end: float,
    on_cycle: CycleHook | None = None,
) -> RunResult:
    """Scale ``task`` at nominal duration ``t_end`` [s] on the simulated RP-1 stream."""
    stream = SimulatedStream(robot, task, params, t_end)
    return run_stream(robot, stream, params, method, task.name, on_cycle)


def run_profiles(
    robot: str | FilePath = "er3a-c60",
    task: str | FilePath = "circle",
    scaling: str | FilePath = "paper",
    overrides: list[str] = (),
    method: str = "drf",
    t_end: float = 0.85,
) -> RunResult:
    """:func:`run_case` from profile names or paths."""
    return run_case(
        load_robot(robot), load_task(task), load_scaling(scaling, list(overrides)), method, t_end
    )


class Progress:
    """A progress hook that prints a line on stderr every ``every_s`` [s] of wall time once
    a run has taken ``after_s`` [s]: what is run, the run time t [s] and gamma [s] of t_end.
    Quiet unless stderr is a terminal (``always``: print anyway, for tests)."""

    def __init__(
        self, label: str, after_s: float = 3.0, every_s: float = 5.0, always: bool = False
    ) -> None:
        import sys
        import time

        self.label = label
        self.after_s, self.every_s = after_s, every_s
        self._clock = time.monotonic
        self._start = self._clock()
        self._next = self._start + after_s
        self._stream = sys.stderr
        self.enabled = always or sys.stderr.isatty()

    def __call__(self, t: float, gamma: float, t_end: float) -> None:
        if not self.enabled:
            return
        now = self._clock()
        if now < self._next:
            return
        self._next = now + self.every_s
        print(
            f"drfctl: {self.label}: run time {t:.1f} s, gamma {gamma:.2f} of t_end "
            f"{t_end:.2f} s ({100 * gamma / t_end:.0f} %), {now - self._start:.0f} s elapsed",
            file=self._stream,
            flush=True,
        )


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    mp = sys.modules.get("multiprocessing")  # a process that never imported it is no worker
    if mp is not None and mp.parent_process() is not None:
        # a sweep's pool worker: SIGTERM is its parent's terminate(), which must end it (an
        # interrupted case would let it wait for the next one, and the pool's join hang)
        yield
        return
    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_logged(
    robot: Robot,
    stream: ControllerStream,
    params: ScalingParams,
    method: str,
    task_name: str,
    log: FilePath | IO[bytes],
    source: RunSource,
    command_line: list[str],
    force: bool = False,
    progress: ProgressHook | None = None,
    keep_cycles: int = 0,
    keep_s: float | None = None,
) -> RunResult:
    """:func:`run_stream` with every cycle written to the MCAP run log ``log`` (a path,
    or an open binary file), as the run goes, or after the loop for up to ``keep_cycles``
    cycles and for the loop's first ``keep_s`` [s] of wall time (None:
    :data:`~drfctl.mcapio.runlog.DEFER_S`; see :class:`~drfctl.mcapio.runlog.RunLogger`).

    Whatever happens the log is finished and readable: its summary says completed,
    interrupted (Ctrl-C, SIGTERM) or failed, with the error. A path ``log`` is written to
    its partial name and renamed into place when finished; with ``force`` an interrupted
    or failed run's log is not renamed over an existing file but kept beside it
    (``NAME.interrupted.mcap``, ``NAME.failed.mcap``), and the error says where. A write
    error (full disk, ...) leaves no file: one line naming the log.
    """
    # the log's modules only for a logged run: an unlogged one starts 0.07 s sooner
    from drfctl.mcapio.framing import McapWriter
    from drfctl.mcapio.runlog import (
        DEFER_S,
        STATUS_COMPLETED,
        STATUS_FAILED,
        STATUS_INTERRUPTED,
        RunLogger,
    )

    writer = McapWriter(log, force)
    try:
        logger = RunLogger(
            writer,
            robot,
            stream,
            params,
            method,
            source,
            command_line,
            defer_cycles=keep_cycles,
            defer_s=DEFER_S if keep_s is None else keep_s,
        )
        try:
            with _sigterm_as_interrupt():
                result = run_stream(robot, stream, params, method, task_name, logger, progress)
        except KeyboardInterrupt:
            logger.finish(STATUS_INTERRUPTED, error="interrupted by signal")
            kept = writer.keep(STATUS_INTERRUPTED)
            raise InterruptedRunError(kept, writer.path if kept != writer.path else None) from None
        except OutputWriteError:
            raise
        except DrfctlError as exc:
            logger.finish(STATUS_FAILED, error=str(exc))
            kept = writer.keep(STATUS_FAILED)
            if kept != writer.path:
                exc.args = (
                    f"{exc}; its log is kept as {kept}, marked failed ({writer.path} is unchanged)",
                )
            raise
        logger.finish(STATUS_COMPLETED, result.metrics, q_final=result.trace.q_final)
        writer.commit()
    finally:
        writer.discard()  # a no-op once the log is in place
    return result
