"""The writer process started afresh: a new interpreter that builds its own context, items in
order, errors raised in the caller, a refusal before any work; and a run log streamed through
it the same as through the writer thread, or left to a fork or to the loop's end."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import log_a_run, log_records

from drfctl.errors import InterruptedRunError
from drfctl.mcapio import logspawn, runlog
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.logprocess import WriterProcess
from drfctl.mcapio.logprocess import available as fork_available
from drfctl.mcapio.logspawn import SpawnedWriter, WriterRefusedError
from drfctl.mcapio.source import RunSource
from drfctl.outputs import OutputWriteError
from drfctl.profiles import load_scaling, load_task
from drfctl.runner import run_logged
from drfctl.stream import SimulatedStream

pytestmark = pytest.mark.skipif(not logspawn.available(), reason="no interpreter to start")


class Sink:
    def __init__(self, first: int) -> None:
        self.items = [first]
        self.pid = os.getpid()


def _start(first: int):
    """The child's start: its context built from ``init``."""
    if first < 0:
        raise ValueError(f"cannot start from {first}")
    return Sink(first), _append


def _append(sink: Sink, item: int) -> None:
    if item < 0:
        raise OutputWriteError(Path("x.mcap"), "No space left on device")
    sink.items.append(item)


def _items(sink: Sink) -> tuple[list[int], int]:
    return sink.items, sink.pid


def test_items_are_done_in_order_in_a_new_interpreter():
    w = SpawnedWriter(_start, 7)
    assert w.ready(30)
    for i in range(40):
        w.submit(i)
    items, pid = w.call(_items)
    assert items == [7, *range(40)] and pid not in (os.getpid(), 0)
    w.close()
    assert w._child.returncode == 0


def test_a_start_that_fails_is_a_refusal_with_its_reason():
    w = SpawnedWriter(_start, -1)
    with pytest.raises(WriterRefusedError, match=r"ValueError: cannot start from -1"):
        w.ready(30)
    assert w._child.returncode is not None  # ended
    with pytest.raises(WriterRefusedError):
        w.ready()


def test_a_child_that_cannot_start_is_a_refusal(monkeypatch):
    monkeypatch.setattr(logspawn, "_BOOT", "raise SystemExit(3)")
    w = SpawnedWriter(_start, 1)
    with pytest.raises(WriterRefusedError, match=r"exit code 3\) before it was ready"):
        w.ready(30)


def test_an_error_in_the_child_is_raised_in_the_caller_with_its_data():
    w = SpawnedWriter(_start, 1)
    assert w.ready(30)
    w.submit(-1)
    with pytest.raises(OutputWriteError) as err:  # at the next submit or at the wait
        w.submit(2)  # dropped
        w.wait()
    assert err.value.path == Path("x.mcap") and err.value.reason == "No space left on device"


def test_a_child_that_dies_is_a_one_line_error_naming_the_file_and_exit_code():
    w = SpawnedWriter(_start, 1, target=Path("runs/a.mcap"))
    assert w.ready(30)
    w._child.kill()
    w._child.wait()
    with pytest.raises(OutputWriteError) as err:
        for i in range(100):
            w.submit(i)
        w.wait()
    assert str(err.value) == "runs/a.mcap: cannot write: its writer process ended (exit code -9)"


def _niceness(sink: Sink) -> int:
    return os.nice(0)


def test_the_new_interpreter_runs_below_the_caller_s_priority():
    from drfctl.mcapio.logprocess import WRITER_NICE

    w = SpawnedWriter(_start, 1)
    assert w.ready(30)
    assert w.call(_niceness) == min(os.nice(0) + WRITER_NICE, 19)
    w.close()


def test_the_child_ignores_the_terminal_s_signals_in_its_own_session():
    w = SpawnedWriter(_start, 1)
    assert w.ready(30)
    assert os.getsid(w._child.pid) == w._child.pid != os.getsid(0)
    w._child.send_signal(2)  # SIGINT, sent to it alone: ignored
    w.submit(5)
    assert w.call(_items)[0] == [1, 5]
    w.close()


@pytest.fixture
def streams_at_once(monkeypatch):
    """The loop waits for the writer process at its second batch (else a short run's loop
    ends before the new interpreter is ready, and its log is written after it)."""
    monkeypatch.setattr(runlog, "START_BATCHES", 0)
    monkeypatch.setattr(runlog, "START_S", 30.0)


def test_a_log_streamed_by_a_new_interpreter_is_the_thread_s_log(
    robot, circle, tmp_path, streams_at_once, sent_packed
):
    params = load_scaling("paper")
    by_thread, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "t.mcap"),
                                  process=False)  # fmt: skip
    w.commit()
    by_process, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "p.mcap"))
    w.commit()
    assert isinstance(logger._process, SpawnedWriter) and logger.refused is None
    assert 0 < logger.streaming_from < by_process.trace.cycles
    # once the batches kept for it were sent, each went packed in one call, and was taken
    assert len(sent_packed) >= 2 and all(taken and left == 0 for taken, left in sent_packed)
    records = log_records((tmp_path / "p.mcap").read_bytes())
    assert len(records) > 600
    assert records == log_records((tmp_path / "t.mcap").read_bytes())
    a, b = by_thread.record.tool, by_process.record.tool
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.rotations, b.rotations)
    assert np.array_equal(a.errors.translation_m, b.errors.translation_m)
    assert by_process.metrics.e_max_m == by_thread.metrics.e_max_m
    assert logger._process._child.returncode == 0  # ended with the log


def test_the_batches_waiting_for_the_new_interpreter_are_packed(
    robot, circle, tmp_path, monkeypatch
):
    """A short run's loop ends before the writer started afresh is ready: its batches wait,
    packed (the rows of ~50 waiting batches, alive that long, brought on the garbage
    collector's full passes), and the log is the thread's all the same."""
    from drfctl.mcapio.packing import PackedCycles

    params = load_scaling("paper")
    log_a_run(robot, circle, params, w := McapWriter(tmp_path / "t.mcap"), process=False)
    w.commit()
    waiting = []
    real = runlog.RunLogger.__call__

    def hook(self, state, cmd):
        real(self, state, cmd)
        if self._starting is not None:
            waiting.append([type(b) for b in self._unsent])

    monkeypatch.setattr(runlog.RunLogger, "__call__", hook)
    _, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "p.mcap"))
    w.commit()
    assert logger.streaming_from is None  # never ready within the loop: written after it
    assert waiting and len(waiting[-1]) >= 3
    assert all(kind is PackedCycles for kinds in waiting for kind in kinds)
    records = log_records((tmp_path / "p.mcap").read_bytes())
    assert records == log_records((tmp_path / "t.mcap").read_bytes())


def test_a_run_whose_stream_is_not_the_log_s_is_refused_and_forked(
    robot, circle, tmp_path, streams_at_once
):
    if not fork_available():
        pytest.skip("no process may be forked here now")
    params = load_scaling("paper")
    stream = SimulatedStream(robot, circle, params, 0.85)
    # the log embeds another task than the one run: rebuilt, its desired poses differ
    source = RunSource.of(robot, load_task("pentagon"))
    writer = McapWriter(tmp_path / "r.mcap")
    logger = runlog.RunLogger(writer, robot, stream, params, "drf", source, [])
    from drfctl.runner import run_stream

    result = run_stream(robot, stream, params, "drf", circle.name, logger)
    logger.finish(runlog.STATUS_COMPLETED, result.metrics)
    writer.commit()
    assert logger.refused == "the rebuilt desired poses differ from the run's"
    assert isinstance(logger._process, WriterProcess)
    cycles = [m["cycle"] for _, m in read_mcap(tmp_path / "r.mcap").messages[CYCLE_TOPIC]]
    assert cycles == list(range(result.trace.cycles))


def test_a_loop_that_ends_before_the_writer_is_ready_is_written_after_it(
    robot, circle, tmp_path, monkeypatch
):
    started = []
    real = SpawnedWriter.__init__

    def spy(self, *args, **kwargs):
        real(self, *args, **kwargs)
        started.append(self)

    monkeypatch.setattr(SpawnedWriter, "__init__", spy)
    params = load_scaling("paper", ["T=0.008"])
    result, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "s.mcap"))
    w.commit()
    [child] = started
    assert logger._process is None and logger._starting is None
    assert child._child.poll() is not None  # ended, not left behind
    c = read_mcap(tmp_path / "s.mcap")
    assert [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]] == list(range(result.trace.cycles))


def test_a_writer_not_ready_when_too_many_batches_wait_is_given_up(
    robot, circle, tmp_path, monkeypatch
):
    """Past START_BATCHES waiting batches the loop does not wait for the new interpreter
    (START_S 0 by default): the log goes to a fork or the thread, every cycle in it."""
    monkeypatch.setattr(runlog, "START_BATCHES", 1)
    params = load_scaling("paper")
    result, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "g.mcap"))
    w.commit()
    assert logger.refused == "it was not ready when 2 batches waited"
    assert logger._starting is None and not isinstance(logger._process, SpawnedWriter)
    cycles = [m["cycle"] for _, m in read_mcap(tmp_path / "g.mcap").messages[CYCLE_TOPIC]]
    assert cycles == list(range(result.trace.cycles))


def test_no_interpreter_to_start_leaves_the_log_to_a_fork_or_the_thread(
    robot, circle, tmp_path, monkeypatch, streams_at_once
):
    def no_process(*args, **kwargs):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(subprocess, "Popen", no_process)
    params = load_scaling("paper")
    result, logger = log_a_run(robot, circle, params, w := McapWriter(tmp_path / "n.mcap"))
    w.commit()
    assert logger._starting is None and not isinstance(logger._process, SpawnedWriter)
    c = read_mcap(tmp_path / "n.mcap")
    assert len(c.messages[CYCLE_TOPIC]) == result.trace.cycles


def test_an_interrupted_run_is_finished_by_the_new_interpreter(
    robot, circle, tmp_path, streams_at_once
):
    def interrupt(t, gamma, t_end):
        if t > 0.5:  # [s] of run: at cycle 500 (T = 2 ms)
            raise KeyboardInterrupt

    params = load_scaling("paper")
    stream = SimulatedStream(robot, circle, params, 0.85)
    path = tmp_path / "int.mcap"
    with pytest.raises(InterruptedRunError):
        run_logged(
            robot, stream, params, "drf", circle.name, path, RunSource.of(robot, circle), ["x"],
            progress=interrupt, keep_s=0.0,
        )  # fmt: skip
    c = read_mcap(path)
    assert not c.truncated and c.metadata["summary"]["status"] == "interrupted"
    cycles = [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]]
    assert cycles == list(range(500))
    assert [p.name for p in tmp_path.iterdir()] == ["int.mcap"]


def test_a_ctrl_c_during_a_hand_over_loses_no_batch(
    robot, circle, tmp_path, monkeypatch, another_thread, streams_at_once
):
    """A signal that arrives while a batch is between the loop's list and the writer (here:
    while the second batch is packed to wait for the writer started afresh, in the loop)
    takes effect once the batch is handed over, so that the interrupted log's cycles run on
    without a gap; also with another thread waiting (as numpy's BLAS threads do), which a
    blocked signal mask would hand the signal to."""
    import signal

    real, calls = runlog.pack, []

    def pack_then_interrupted(rows, n):
        calls.append(len(rows))
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return real(rows, n)

    monkeypatch.setattr(runlog, "pack", pack_then_interrupted)
    params = load_scaling("paper")
    stream = SimulatedStream(robot, circle, params, 0.85)
    writer = McapWriter(tmp_path / "c.mcap")
    logger = runlog.RunLogger(writer, robot, stream, params, "drf", RunSource.of(robot, circle), [])
    from drfctl.runner import run_stream

    with pytest.raises(KeyboardInterrupt):
        run_stream(robot, stream, params, "drf", circle.name, logger)
    logger.finish(runlog.STATUS_INTERRUPTED, error="interrupted by signal")
    writer.commit()
    assert isinstance(logger._process, SpawnedWriter) and calls[0] == runlog.BATCH
    cycles = [m["cycle"] for _, m in read_mcap(tmp_path / "c.mcap").messages[CYCLE_TOPIC]]
    # raised at the second batch's hand-over, in the loop: the two batches, then its cycle
    assert cycles == list(range(2 * runlog.BATCH))
