"""A writer process: work items done in order in a forked child, off the caller's GIL.

The writer thread (:mod:`drfctl.mcapio.logwriter`) keeps encoding off the control loop's
thread, but not off its interpreter: its work holds the GIL the loop needs, and slowed a
long streamed run's loop by 30-60 %. A :class:`WriterProcess` is a child forked from the
caller, so it starts with the caller's objects (the logger, its robot and stream, the open
file), and does the work on its own interpreter; the caller only sends each item (pickled
and written to a pipe on the caller's thread: no feeder thread; a run log's batch of cycles
packed and written in one compiled call instead, :meth:`ItemWriter.send_cycles`) and may
``call`` a function on the child's objects and get its result back. The caller never
waits for a full pipe while the child is behind: what the pipe does not take is held (up
to :data:`BACKLOG_BYTES`) and written at the next item, or when a call or the end needs it.
An error in the child is kept and raised in the caller at its next
:meth:`~WriterProcess.submit` or :meth:`~WriterProcess.call` (items after it are
dropped); a child that dies is an error naming its exit code.

The child ignores Ctrl-C and SIGTERM (the caller, told of them, finishes the log through
it), runs :data:`WRITER_NICE` below the caller's priority (the loop first where the cores
are all busy), and ends by itself when the caller is gone. Forking is only safe where the
caller has no other thread (a lock held there would stay held in the child):
:func:`available` says whether this process may fork one now (Linux, one thread).
"""

from __future__ import annotations

import abc
import contextlib
import multiprocessing
import os
import pickle
import select
import signal
import struct
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Generic, NoReturn, TypeVar

from mcap.writer import Writer

from drfctl.mcapio.packing import FRAME_CYCLES, send_cycles, unframe_cycles
from drfctl.outputs import OutputWriteError

Context = TypeVar("Context")
_ITEM, _CALL, _STOP = 0, 1, 2
_OK, _ERROR = 0, 1
#: a call's result sent as raw bytes after its reply (a memoryview: a memory buffer's log,
#: hundreds of MB for a long case, without a pickled copy on either side)
_BYTES = 4
PIPE_BYTES = 1 << 20  # [bytes] the pipe to the child: ~30 batches of 100 cycles
#: [bytes] items the caller holds while the pipe is full (~2000 batches of 100 cycles);
#: past it the caller waits for the child
BACKLOG_BYTES = 64 << 20
#: an item's pickled size before it on the pipe, or a packed batch of cycles' (its
#: FRAME_CYCLES bit set: drfctl.mcapio.packing.frame_cycles)
_FRAME = struct.Struct("!Q")


#: the writer child's niceness above its caller's: where the cores are all busy (a sweep, a
#: test run, another program), the control loop is served first and the log waits (up to
#: BACKLOG_BYTES held, then the caller waits for it)
WRITER_NICE = 10


def lower_priority() -> None:
    """The calling (writer) process :data:`WRITER_NICE` below its parent's priority, where
    the system allows (POSIX ``nice``); nothing elsewhere."""
    with contextlib.suppress(AttributeError, OSError):
        os.nice(WRITER_NICE)


def available() -> bool:
    """Whether a writer process may be forked now: on Linux, from a process running one
    thread (fork copies no other thread; one holding a lock would leave it held)."""
    return sys.platform == "linux" and threading.active_count() == 1


def picklable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its type and text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


class ItemReader:
    """The child's end of the items' pipe: framed pickles, read blocking."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def _exactly(self, size: int) -> bytes:
        chunks = []
        while size:
            chunk = os.read(self.fd, min(size, PIPE_BYTES))
            if not chunk:  # the caller's end closed: the caller is gone
                raise EOFError
            chunks.append(chunk)
            size -= len(chunk)
        return b"".join(chunks)

    def recv(self) -> Any:
        (size,) = _FRAME.unpack(self._exactly(_FRAME.size))
        if size & FRAME_CYCLES:  # a batch the loop sent packed (ItemWriter.send_cycles)
            return _ITEM, unframe_cycles(self._exactly(size ^ FRAME_CYCLES))
        return pickle.loads(self._exactly(size))


class ItemWriter:
    """The caller's end of the items' pipe: each item pickled and framed, written without
    waiting where the pipe is full; what it does not take is held, written first at the
    next send, and waited for only past ``limit`` held bytes or at :meth:`flush`."""

    def __init__(self, fd: int, limit: int) -> None:
        self.fd = fd
        self.limit = limit
        self.held = 0  # [bytes] not yet taken by the pipe
        self._backlog: deque[memoryview] = deque()
        os.set_blocking(fd, False)

    def send(self, message: Any) -> None:
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        self._backlog.append(memoryview(_FRAME.pack(len(data)) + data))
        self.held += _FRAME.size + len(data)
        self._pump(self.limit)

    def send_cycles(self, rows: list[Any], n: int) -> bool:
        """The run log's ``rows`` (of a robot of ``n`` joints, without their desired poses)
        packed and sent as one item, a :class:`~drfctl.mcapio.packing.PackedCycles`, and
        ``rows`` emptied: by the compiled ``send_cycles`` (what :meth:`send` of the packed
        batch does, in one call: nothing runs between taking the rows and sending them, so
        a signal cannot come between). False (nothing done) where it is not built or the
        rows are not of its layout."""
        return send_cycles is not None and send_cycles(self, rows, n)

    def flush(self) -> None:
        """Wait until the pipe has taken everything."""
        self._pump(0)

    def pump(self) -> None:
        """Write what the pipe takes now (waiting only past ``limit`` held bytes)."""
        self._pump(self.limit)

    def _pump(self, most: int) -> None:
        """Write what the pipe takes now; wait for room while more than ``most`` bytes are
        held (BrokenPipeError where the child is gone)."""
        while self._backlog:
            head = self._backlog[0]
            try:
                written = os.write(self.fd, head)
            except BlockingIOError:
                if self.held <= most:
                    return
                select.select([], [self.fd], [])
                continue
            self.held -= written
            if written == len(head):
                self._backlog.popleft()
            else:
                self._backlog[0] = head[written:]

    def close(self) -> None:
        self._backlog.clear()
        os.close(self.fd)


def _serve(
    context: Any,
    work: Callable[[Any, Any], None],
    first: Iterable[Any],
    items_fd: int,
    replies: Connection,
    callers_items_fd: int,
    callers_replies: Connection,
) -> None:
    """The child: the ``first`` items (inherited), then every item and call sent, until
    told to stop or the caller is gone (its end of the pipe closed: end of file)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    lower_priority()
    os.close(callers_items_fd)  # the caller's ends, so that its exit closes the pipes
    callers_replies.close()
    with contextlib.suppress(BrokenPipeError, EOFError, ConnectionError):
        serve_items(context, work, first, ItemReader(items_fd), replies)


def serve_items(
    context: Any,
    work: Callable[[Any, Any], None],
    first: Iterable[Any],
    items: ItemReader,
    replies: Connection,
) -> None:
    error: BaseException | None = None
    try:
        for item in first:
            work(context, item)
    except BaseException as exc:
        error = picklable(exc)
        replies.send((_ERROR, error))
    while True:
        kind, payload = items.recv()
        if kind == _STOP:
            return
        if error is not None:
            if kind == _CALL:
                replies.send((_ERROR, error))
            continue
        try:
            if kind == _ITEM:
                work(context, payload)
            else:
                fn, args = payload
                result = fn(context, *args)
                if isinstance(result, memoryview):
                    replies.send((_BYTES, None))
                    replies.send_bytes(result)
                    result.release()
                else:
                    replies.send((_OK, result))
        except BaseException as exc:
            error = picklable(exc)
            replies.send((_ERROR, error))


def widen(fd: int, size: int) -> None:
    """Ask for a pipe of ``size`` bytes (Linux allows up to /proc/sys/fs/pipe-max-size;
    the default 64 KiB is kept if refused)."""
    import fcntl  # Linux's, as is the writer process

    with contextlib.suppress(OSError, AttributeError):
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, size)


class ChildWriter(abc.ABC):
    """The caller's side of a writer process, however the child was started: items sent
    (held while the pipe is full), calls answered, errors raised, the end.

    Subclasses start the child and say how to end and wait for it (:meth:`_kill_child`,
    :meth:`_join_child`, returning its exit code); ``target``: the file the work writes,
    named in the error for a child that died.
    """

    target: Path | None
    _items: ItemWriter
    _replies: Connection
    _stopped: bool
    _poller: Any = None  # a select.poll on the replies, made at the first submit

    @abc.abstractmethod
    def _kill_child(self) -> None:
        """Kill the child (SIGKILL); nothing if it has ended."""

    @abc.abstractmethod
    def _join_child(self) -> int | None:
        """Wait for the child to end; its exit code."""

    def _failed(self, exc: BaseException) -> NoReturn:
        self._end(kill=True)
        raise exc

    def _died(self) -> NoReturn:
        code = self._join_child()
        self._failed(
            OutputWriteError(
                self.target or Path("(log)"), f"its writer process ended (exit code {code})"
            )
        )

    def _reply(self) -> Any:
        """The child's next reply: its value, or its error raised."""
        try:
            kind, value = self._replies.recv()
        except (EOFError, ConnectionError):  # the child is gone
            self._died()
        if kind == _ERROR:
            self._failed(value)
        if kind == _BYTES:
            try:
                return self._replies.recv_bytes()
            except (EOFError, ConnectionError):
                self._died()
        return value

    def _send(self, message: tuple[int, Any], flush: bool = False) -> None:
        try:
            self._items.send(message)
            if flush:
                self._items.flush()
        except (BrokenPipeError, ConnectionError):  # the child is gone
            self._died()

    @property
    def held_bytes(self) -> int:
        """[bytes] sent but not yet taken by the pipe (the child is behind)."""
        return self._items.held

    def submit(self, item: Any) -> None:
        """Send ``item`` (held here while the pipe is full, up to ``backlog_bytes``);
        raises a pending error."""
        if self._stopped:
            return
        if self._unasked():  # only errors come unasked
            self._reply()
        self._send((_ITEM, item))

    def submit_rows(self, rows: list[Any], n: int) -> bool:
        """The run log's ``rows`` sent as one packed item and emptied, where they are of
        the packed layout (:meth:`ItemWriter.send_cycles`); False (nothing done) where not,
        or where the child has stopped; raises a pending error."""
        if self._stopped:
            return False
        if self._unasked():
            self._reply()
        try:
            return self._items.send_cycles(rows, n)
        except (BrokenPipeError, ConnectionError):  # the child is gone
            self._died()

    def _unasked(self) -> bool:
        """Whether a reply (an error) or the end of the replies' pipe waits: a poll object
        kept for it (``Connection.poll`` builds a selector each time: 4.5 us a call against
        0.9 us, and a submit is on the control loop's thread)."""
        poller = self._poller
        if poller is None:
            poller = self._poller = select.poll()
            poller.register(self._replies.fileno(), select.POLLIN)
        return bool(poller.poll(0))

    def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(context, *args)`` in the child once every item before is done; its result
        (pickled back). ``fn``: a module-level function or a class's, so it pickles."""
        if self._stopped:
            raise OutputWriteError(self.target or Path("(log)"), "its writer process has ended")
        self._send((_CALL, (fn, args)), flush=True)
        return self._reply()

    def wait(self) -> None:
        """Wait until every submitted item is done; raises a pending error."""
        self.call(_nothing)

    def close(self) -> None:
        """End the child once every item is done (no error raised here: :meth:`call`
        first to see them)."""
        self._end(kill=False)

    def _end(self, kill: bool) -> None:
        if self._stopped:
            return
        self._stopped = True
        if not kill:
            try:
                self._items.send((_STOP, None))
                self._items.flush()
            except (BrokenPipeError, ConnectionError):
                kill = True
        if kill:
            self._kill_child()
        self._join_child()
        self._items.close()
        self._replies.close()

    def kill(self) -> None:
        """End the child now, whatever it is doing (a log given up)."""
        self._end(kill=True)


class ForkedChild:
    """A child process forked with ``os.fork`` that runs ``run()`` and exits (0, or 1 if it
    raised): its pid, :meth:`kill`, :meth:`join` and exit code (negative: the signal that
    ended it), as multiprocessing's Process has them. Not that Process: it refuses to start
    a child from a daemonic process ("daemonic processes are not allowed to have
    children"), and a process pool's workers, a sweep's, are daemonic. The child ends by
    itself when its caller is gone, so none is left behind. OSError where no process may be
    forked (a limit on processes, on memory)."""

    def __init__(self, run: Callable[[], None]) -> None:
        self.exitcode: int | None = None  # None until joined (or if another reaped it)
        self._joined = False
        for stream in (sys.stdout, sys.stderr):  # nothing buffered written twice
            with contextlib.suppress(Exception):
                stream.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child (its coverage is not gathered)
            code = 1
            try:
                run()
                code = 0
            finally:
                os._exit(code)  # no atexit handler, no buffer, of the caller's
        self.pid = pid

    def kill(self) -> None:
        """SIGKILL the child; nothing if it has ended (and been joined)."""
        if not self._joined:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)

    def join(self) -> None:
        """Wait for the child to end (once; later calls return at once). Its exit code
        stays None where it was reaped by another (a caller that ignores SIGCHLD)."""
        if self._joined:
            return
        try:
            _, status = os.waitpid(self.pid, 0)
            self.exitcode = os.waitstatus_to_exitcode(status)
        except ChildProcessError:
            pass
        self._joined = True


class WriterProcess(ChildWriter, Generic[Context]):
    """Runs ``work(context, item)`` for each submitted item in a forked child, in order.

    ``context``: the object the child works on (its copy, as it was at the fork);
    ``first``: items the child does first, inherited rather than sent; ``pipe_bytes``: the
    pipe's size asked for; ``backlog_bytes``: what the caller holds beyond it while the
    child is behind (a caller that far ahead waits; items are pickled and written on the
    caller's thread, no feeder thread); ``target``: the file the work writes, named in the
    error for a child that died.
    """

    def __init__(
        self,
        context: Context,
        work: Callable[[Context, Any], None],
        first: Iterable[Any] = (),
        pipe_bytes: int = PIPE_BYTES,
        target: Path | None = None,
        backlog_bytes: int = BACKLOG_BYTES,
    ) -> None:
        self.target = target
        items_out, items_in = os.pipe()
        self._replies, replies_in = multiprocessing.Pipe(duplex=False)
        widen(items_in, pipe_bytes)
        args = (context, work, list(first), items_out, replies_in, items_in, self._replies)
        try:
            self._process = ForkedChild(lambda: _serve(*args))
        except OSError:  # no fork (a limit on processes, memory): nothing was started
            for fd in (items_out, items_in):
                os.close(fd)
            replies_in.close()
            self._replies.close()
            raise
        os.close(items_out)
        replies_in.close()
        self._items = ItemWriter(items_in, backlog_bytes)
        self._stopped = False

    def _kill_child(self) -> None:
        self._process.kill()

    def _join_child(self) -> int | None:
        self._process.join()
        return self._process.exitcode


def _nothing(_context: Any) -> None:
    return None


class ForwardedWriter:
    """An MCAP writer's calls forwarded to the real one, held by a writer process's child
    (whose context has it as ``writer``, a :class:`~drfctl.mcapio.framing.McapWriter`):
    what a :class:`~drfctl.mcapio.framing.McapWriter` handed over writes after the fork
    (the summary, the end of the file), in order after the items before it."""

    def __init__(self, process: ChildWriter) -> None:
        self.process = process

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        return self.process.call(_records_call, Writer.register_schema, (name, encoding, data))

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        args = (topic, message_encoding, schema_id)
        return self.process.call(_records_call, Writer.register_channel, args)

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        args = (channel_id, log_time, data, publish_time, sequence)
        self.process.call(_records_call, Writer.add_message, args)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self.process.call(_records_call, Writer.add_metadata, (name, data))

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        args = (create_time, log_time, name, media_type, data)
        self.process.call(_records_call, Writer.add_attachment, args)

    def flush(self) -> None:
        self.process.call(_records_call, Writer.flush, ())

    def finish(self) -> bytes | None:
        """Finish the file in the child (summary, footer, closed), then end the child; an
        in-memory buffer's whole content, as the child wrote it (None for a file)."""
        try:
            return self.process.call(_close_file)
        finally:
            self.process.close()

    def abort(self) -> None:
        """The file given up: end the child now."""
        self.process.kill()


def _records_call(context: Any, method: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    """In the child: ``method`` (one of mcap's ``Writer``'s) on the real writer."""
    return method(context.writer.records, *args)


def _close_file(context: Any) -> memoryview | None:
    """In the child: the file finished; an in-memory buffer's bytes, to send back (as raw
    bytes: see :data:`_BYTES`)."""
    context.writer.close()
    return context.writer.buffer_content()
