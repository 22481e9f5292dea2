"""The forked writer process: items in order in a forked child, errors raised in the caller,
and a run log streamed through it the same as through the writer thread (the run logger's
writer started afresh, which it tries first, switched off here: see test_logspawn.py)."""

import io
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import log_a_run, log_records

from drfctl import outputs
from drfctl.errors import InterruptedRunError
from drfctl.mcapio import logprocess, runlog
from drfctl.mcapio.cycles import CYCLE_TOPIC
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.logprocess import WriterProcess, available
from drfctl.mcapio.runlog import STATUS_COMPLETED, RunLogger
from drfctl.mcapio.source import RunSource
from drfctl.outputs import OutputWriteError
from drfctl.profiles import load_scaling
from drfctl.runner import run_logged, run_stream
from drfctl.stream import SimulatedStream


@pytest.fixture(autouse=True)
def _forkable(monkeypatch):
    """Each test forks: skipped where no writer process may be (not Linux, or a thread left
    running by an earlier test, such as a local Ray's); a run logger forks its writer."""
    if not available():
        pytest.skip("no writer process may be forked here now")
    monkeypatch.setattr(runlog, "spawn_available", lambda: False)


class Sink:
    """A context for the child: what it was given, and the parent's pid at the fork."""

    def __init__(self) -> None:
        self.items: list[int] = []
        self.pid = os.getpid()


def _append(sink: Sink, item: int) -> None:
    if item < 0:
        raise OutputWriteError(Path("x.mcap"), "No space left on device")
    sink.items.append(item)


def _items(sink: Sink) -> list[int]:
    return sink.items


def _pid(sink: Sink) -> tuple[int, int]:
    return sink.pid, os.getpid()


def test_items_are_done_in_order_in_the_child_on_its_copy_of_the_context():
    sink = Sink()
    w = WriterProcess(sink, _append, first=[1, 2])
    for i in range(3, 40):
        w.submit(i)
    assert w.call(_items) == list(range(1, 40))
    parent, child = w.call(_pid)
    assert parent == os.getpid() and child != parent
    assert sink.items == []  # the parent's object is untouched: the child has a copy
    w.close()
    assert w._process.exitcode == 0


def _niceness(sink: Sink) -> int:
    return os.nice(0)


def test_the_writer_process_runs_below_the_caller_s_priority():
    w = WriterProcess(Sink(), _append)
    assert w.call(_niceness) == min(os.nice(0) + logprocess.WRITER_NICE, 19)
    w.close()


def _wait_for_file_then_keep(sink: Sink, item: tuple[str, bytes]) -> None:
    """The child's work: wait (at most 20 s) for the file ``item[0]`` before the first
    item, then keep each item's size."""
    name, data = item
    if not sink.items:
        for _ in range(2000):
            if os.path.exists(name):
                break
            time.sleep(0.01)
    sink.items.append(len(data))


def _sleep_then_keep(sink: Sink, item: tuple[float, bytes]) -> None:
    pause, data = item
    time.sleep(pause)
    sink.items.append(len(data))


def test_items_are_held_not_waited_for_while_the_child_is_behind(tmp_path):
    """A busy child: the pipe (1 MiB) fills, and the next items are held by the caller
    (submit returns at once) and written as the pipe takes them, in order."""
    go = str(tmp_path / "go")
    w = WriterProcess(Sink(), _wait_for_file_then_keep)
    sizes = [100_000 + i for i in range(40)]  # 4 MB of items
    for size in sizes:
        w.submit((go, bytes(size)))
    held = w.held_bytes
    assert held > 2_000_000  # not taken by the pipe: held here, without waiting
    Path(go).touch()
    assert w.call(_items) == sizes  # every item, in order
    assert w.held_bytes == 0
    w.close()
    assert w._process.exitcode == 0


def test_past_its_backlog_the_caller_waits_for_the_child():
    w = WriterProcess(Sink(), _sleep_then_keep, pipe_bytes=1 << 16, backlog_bytes=300_000)
    most = 0
    sizes = [50_000 + i for i in range(30)]
    for i, size in enumerate(sizes):
        w.submit((0.2 if i == 0 else 0.0, bytes(size)))
        most = max(most, w.held_bytes)
    assert 0 < most <= 300_000 + 60_000  # the limit, and at most the item that passed it
    assert w.call(_items) == sizes
    w.close()


def test_an_error_in_the_child_is_raised_in_the_caller_with_its_data():
    w = WriterProcess(Sink(), _append)
    w.submit(1)
    w.submit(-1)
    with pytest.raises(OutputWriteError) as err:  # at the next submit or at the wait
        w.submit(2)  # dropped: the child stopped at its error
        w.wait()
    assert err.value.path == Path("x.mcap") and err.value.reason == "No space left on device"
    assert str(err.value) == "x.mcap: cannot write: No space left on device"
    assert w._process.exitcode is not None  # ended


def test_an_error_in_an_inherited_item_is_raised_at_the_next_submit():
    w = WriterProcess(Sink(), _append, first=[-1])
    assert w._replies.poll(30)  # sent as it happens
    with pytest.raises(OutputWriteError):
        w.submit(1)


def test_a_child_that_dies_is_a_one_line_error_naming_the_file_and_exit_code():
    w = WriterProcess(Sink(), _append, target=Path("runs/a.mcap"))
    w._process.kill()
    w._process.join()
    with pytest.raises(OutputWriteError) as err:
        w.submit(1)  # its end of the pipe is closed
    assert str(err.value) == "runs/a.mcap: cannot write: its writer process ended (exit code -9)"


def test_no_writer_process_is_forked_beside_another_thread():
    assert available()
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not available()  # a fork would copy none of it, and any lock it holds
    finally:
        stop.set()
        t.join()
    assert available()


def _streamed(robot, task, params, path: Path, process: bool):
    writer = McapWriter(path)
    result, logger = log_a_run(robot, task, params, writer, process=process)  # streamed
    writer.commit()
    return result, logger._process is not None


def test_a_log_streamed_by_the_writer_process_is_the_thread_s_log(robot, circle, tmp_path):
    params = load_scaling("paper", ["T=0.008"])
    by_thread, forked = _streamed(robot, circle, params, tmp_path / "t.mcap", False)
    assert not forked
    by_process, forked = _streamed(robot, circle, params, tmp_path / "p.mcap", True)
    assert forked
    records = log_records((tmp_path / "p.mcap").read_bytes())
    assert len(records) > 300
    assert records == log_records((tmp_path / "t.mcap").read_bytes())
    # the tool poses and path errors came back from the child for the run's record
    a, b = by_thread.record.tool, by_process.record.tool
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.rotations, b.rotations)
    assert np.array_equal(a.errors.translation_m, b.errors.translation_m)
    assert by_thread.metrics.as_dict().keys() == by_process.metrics.as_dict().keys()
    assert by_process.metrics.e_max_m == by_thread.metrics.e_max_m


def test_streamed_batches_go_to_the_forked_writer_packed_in_one_call(
    robot, circle, tmp_path, sent_packed
):
    params = load_scaling("paper")  # T = 2 ms: ~520 cycles, forked at the first batch
    _streamed(robot, circle, params, tmp_path / "t.mcap", False)
    assert sent_packed == []  # no writer process
    _, forked = _streamed(robot, circle, params, tmp_path / "p.mcap", True)
    assert forked and len(sent_packed) >= 3
    assert all(taken and left == 0 for taken, left in sent_packed)
    records = log_records((tmp_path / "p.mcap").read_bytes())
    assert len(records) > 500 and records == log_records((tmp_path / "t.mcap").read_bytes())


def test_a_batch_sent_packed_to_a_child_that_died_is_a_one_line_error(robot, circle):
    params = load_scaling("paper", ["T=0.008"])
    rows = []
    stream = SimulatedStream(robot, circle, params, 0.85)
    run_stream(robot, stream, params, "drf", circle.name, lambda s, c: rows.append((s, c, None)))
    w = WriterProcess(Sink(), _append, target=Path("runs/a.mcap"))
    w._process.kill()
    w._process.join()
    with pytest.raises(OutputWriteError) as err:
        w.submit_rows(rows[:50], 6)
    assert str(err.value) == "runs/a.mcap: cannot write: its writer process ended (exit code -9)"
    assert not w.submit_rows(rows[50:], 6)  # ended: nothing taken


def test_an_in_memory_log_is_forked_and_its_bytes_come_back(robot, circle):
    """A memory buffer's log (a sweep case's) streams through a forked writer too: the
    child fills its copy of the buffer and hands the whole back at the end: the thread's
    log to the record, complete."""
    params = load_scaling("paper", ["T=0.008"])
    logs = []
    for process in (False, True):
        stream = SimulatedStream(robot, circle, params, 0.85)
        buffer = io.BytesIO()
        writer = McapWriter(buffer)
        logger = RunLogger(
            writer,
            robot,
            stream,
            params,
            "drf",
            RunSource.of(robot, circle),
            [],
            origin_ns=0,
            process=process,
        )
        result = run_stream(robot, stream, params, "drf", circle.name, logger)
        assert (logger._process is not None, logger._thread is not None) == (process, not process)
        logger.finish(STATUS_COMPLETED, result.metrics)
        writer.close()
        logs.append(buffer.getvalue())
    records = log_records(logs[1])
    assert len(records) > 300 and records == log_records(logs[0])
    contents = read_mcap(logs[1])
    assert not contents.truncated and contents.damage is None
    assert [m["cycle"] for _, m in contents.messages[CYCLE_TOPIC]] == list(
        range(len(result.trace.t))
    )


def _run(robot, circle, path: Path, progress=None, T: float = 0.008):
    params = load_scaling("paper", [f"T={T}"])
    stream = SimulatedStream(robot, circle, params, 0.85)
    return run_logged(
        robot,
        stream,
        params,
        "drf",
        circle.name,
        path,
        RunSource.of(robot, circle),
        ["x"],
        progress=progress,
        keep_s=0.0,  # streamed from the first batch: the writer process
    )


def test_a_full_disk_in_the_writer_process_is_one_line_and_leaves_no_file(
    robot, circle, tmp_path, monkeypatch
):
    parent = os.getpid()
    real = outputs._write

    def full_in_child(f, data):
        if os.getpid() != parent:
            return outputs.no_space()
        return real(f, data)

    monkeypatch.setattr(outputs, "_write", full_in_child)
    path = tmp_path / "full.mcap"
    with pytest.raises(OutputWriteError) as err:
        _run(robot, circle, path)
    assert str(err.value) == f"{path}: cannot write: No space left on device"
    assert list(tmp_path.iterdir()) == []  # neither the placeholder nor the partial file


def test_an_interrupted_run_is_finished_by_the_writer_process(robot, circle, tmp_path):
    def interrupt(t, gamma, t_end):
        if t > 0.5:  # [s] of run: at cycle 500 (T = 2 ms), 5 batches streamed
            raise KeyboardInterrupt

    path = tmp_path / "int.mcap"
    with pytest.raises(InterruptedRunError):
        _run(robot, circle, path, progress=interrupt, T=0.002)
    c = read_mcap(path)
    assert not c.truncated and c.metadata["summary"]["status"] == "interrupted"
    cycles = [m["cycle"] for _, m in c.messages[CYCLE_TOPIC]]
    assert cycles == list(range(len(cycles))) and len(cycles) == 500
    assert [p.name for p in tmp_path.iterdir()] == ["int.mcap"]


def test_the_writer_process_is_used_for_a_streamed_file_log(robot, circle, tmp_path, monkeypatch):
    started = []
    real = logprocess.WriterProcess.__init__

    def spy(self, *args, **kwargs):
        started.append(os.getpid())
        real(self, *args, **kwargs)

    monkeypatch.setattr(logprocess.WriterProcess, "__init__", spy)
    result = _run(robot, circle, tmp_path / "s.mcap")
    assert started == [os.getpid()]
    c = read_mcap(tmp_path / "s.mcap")
    assert c.metadata["summary"]["status"] == "completed"
    assert len(c.messages[CYCLE_TOPIC]) == result.trace.cycles


def test_a_call_after_the_child_ended_is_a_one_line_error():
    w = WriterProcess(Sink(), _append, target=Path("runs/b.mcap"))
    w.close()
    with pytest.raises(OutputWriteError, match=r"runs/b.mcap: cannot write: its writer process"):
        w.call(_items)
    w.submit(1)  # dropped: nothing to send it to


def test_a_fork_that_fails_leaves_the_log_to_the_writer_thread(
    robot, circle, tmp_path, monkeypatch
):
    import errno

    def no_fork():
        raise OSError(errno.EAGAIN, "Resource temporarily unavailable")

    monkeypatch.setattr(os, "fork", no_fork)
    params = load_scaling("paper", ["T=0.008"])
    result, logger = log_a_run(robot, circle, params, writer := McapWriter(tmp_path / "f.mcap"))
    writer.commit()
    assert logger._process is None and logger._thread is not None
    c = read_mcap(tmp_path / "f.mcap")
    assert c.metadata["summary"]["status"] == "completed"
    assert len(c.messages[CYCLE_TOPIC]) == result.trace.cycles


class Holder:
    """A child's context holding a file's writer."""

    def __init__(self, writer: McapWriter) -> None:
        self.writer = writer


def _ignore(_context: Holder, _item: object) -> None:
    return None


def test_every_record_of_a_handed_over_writer_is_written_by_the_child(tmp_path):
    from drfctl.mcapio.logprocess import ForwardedWriter

    schema = {"title": "t.Num", "type": "object", "properties": {"x": {"type": "number"}}}
    path = tmp_path / "h.mcap"
    writer = McapWriter(path)
    writer.channel("/before", schema)
    writer.write("/before", 1, {"x": 1.0})
    writer.flush_file()
    process = WriterProcess(Holder(writer), _ignore, target=path)
    writer.hand_over(ForwardedWriter(process))
    writer.channel("/after", schema)  # a schema and a channel registered in the child
    writer.write("/after", 2, {"x": 2.0})
    writer.metadata("m", {"k": "v"})
    writer.attachment("a.txt", "text/plain", b"hello")
    writer.flush()
    writer.commit()
    assert process._process.exitcode == 0  # ended with the file
    c = read_mcap(path)
    assert not c.truncated
    assert [m for _, m in c.messages["/before"]] == [{"x": 1.0}]
    assert [m for _, m in c.messages["/after"]] == [{"x": 2.0}]
    assert c.metadata["m"] == {"k": "v"}
    assert c.attachments["a.txt"] == b"hello"


def test_a_handed_over_writer_given_up_ends_the_child_and_leaves_no_file(tmp_path):
    from drfctl.mcapio.logprocess import ForwardedWriter

    path = tmp_path / "g.mcap"
    writer = McapWriter(path)
    writer.flush_file()
    process = WriterProcess(Holder(writer), _ignore, target=path)
    writer.hand_over(ForwardedWriter(process))
    writer.discard()
    assert process._process.exitcode is not None
    assert list(tmp_path.iterdir()) == []


def _writer_in_a_daemon(results) -> None:
    """In a daemonic process (a process pool's worker, a sweep's): a writer process."""
    try:
        w = WriterProcess(Sink(), _append, first=[1])
        for i in range(2, 6):
            w.submit(i)
        items = w.call(_items)
        w.close()
        results.put((items, w._process.exitcode))
    except BaseException as exc:
        results.put(repr(exc))


def test_a_daemonic_process_forks_its_writer_process():
    """multiprocessing refuses to start a child from a daemonic process, which a process
    pool's worker is: the writer process is forked without it, so a sweep case's log can
    stream through one too."""
    import multiprocessing

    fork = multiprocessing.get_context("fork")
    results = fork.Queue()
    daemon = fork.Process(target=_writer_in_a_daemon, args=(results,), daemon=True)
    daemon.start()
    try:
        assert results.get(timeout=30) == ([1, 2, 3, 4, 5], 0)
    finally:
        daemon.join(30)


def test_a_child_reaped_by_another_is_joined_without_its_exit_code():
    """Where the caller ignores SIGCHLD the kernel reaps the child itself: joining it then
    returns (its exit code unknown) rather than raising."""
    import signal

    previous = signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    try:
        w = WriterProcess(Sink(), _append)
        w.submit(1)
        assert w.call(_items) == [1]
        w.close()
    finally:
        signal.signal(signal.SIGCHLD, previous)
    assert w._process.exitcode is None


def _view_of(_sink: Sink, size: int) -> memoryview:
    return memoryview(bytes(range(256)) * (size // 256))


def test_a_call_s_memoryview_comes_back_as_its_bytes():
    """A memory buffer's log comes back from the child as raw bytes, not pickled (a long
    case's is hundreds of MB): a memoryview result is its bytes in the caller."""
    w = WriterProcess(Sink(), _append)
    got = w.call(_view_of, 8 << 20)
    assert isinstance(got, bytes) and got == bytes(range(256)) * ((8 << 20) // 256)
    assert w.call(_items) == []  # the replies go on after it
    w.close()
