"""A writer process started afresh: a new interpreter, not a fork of the caller.

A forked writer (:class:`~drfctl.mcapio.logprocess.WriterProcess`) shares every page of the
caller's memory with it, copy on write: each page the control loop then writes to first is
copied, which slowed a long streamed run's loop by ~11 % with a child that did nothing. A
:class:`SpawnedWriter` is a new Python interpreter (started by ``vfork`` and ``exec``, with
the caller's ``sys.path``, in its own session so that a terminal's Ctrl-C goes to the
caller alone; it also ignores SIGINT and SIGTERM), so nothing is shared; it cannot inherit
the caller's objects, so it builds its own: ``start(init)`` runs in it first and returns
the context and the work function. Until it has, the child is not :meth:`~SpawnedWriter.ready`
(and nothing is to be submitted); where it cannot (its inputs do not rebuild, or differ from
the caller's), :meth:`~SpawnedWriter.ready` raises :class:`WriterRefusedError` with its reason,
and the caller does the work another way: nothing was done. Once ready, items, calls, errors
and the end are those of the forked writer (:class:`~drfctl.mcapio.logprocess.ChildWriter`);
a child whose caller is gone (killed) ends before its next item, not after the items still
in the pipe.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import drfctl
from drfctl.mcapio.logprocess import (
    BACKLOG_BYTES,
    PIPE_BYTES,
    ChildWriter,
    ItemReader,
    ItemWriter,
    lower_priority,
    serve_items,
    widen,
)

_READY, _REFUSED = 2, 3  # the child's first reply (its others: logprocess's _OK, _ERROR)

_BOOT = """\
import signal, sys
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
sys.path[:] = sys.argv[3:]
from drfctl.mcapio.logspawn import child_main
child_main(int(sys.argv[1]), int(sys.argv[2]))
"""


class WriterRefusedError(Exception):
    """A spawned writer could not take the work (``reason``); it did none."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def available() -> bool:
    """Whether a writer process may be started afresh here: POSIX, with the interpreter's
    executable known."""
    return os.name == "posix" and bool(sys.executable) and os.path.isfile(sys.executable)


class SpawnedWriter(ChildWriter):
    """Runs ``work(context, item)`` for each submitted item in a new interpreter, in order,
    where ``(context, work) = start(init)`` ran there first (``start``: a module-level
    function, pickled by name with ``init``). ``pipe_bytes``, ``backlog_bytes``,
    ``target``: as :class:`~drfctl.mcapio.logprocess.WriterProcess`'s. Raises OSError where
    no process can be started."""

    def __init__(
        self,
        start: Callable[[Any], tuple[Any, Callable[[Any, Any], None]]],
        init: Any,
        pipe_bytes: int = PIPE_BYTES,
        target: Path | None = None,
        backlog_bytes: int = BACKLOG_BYTES,
    ) -> None:
        self.target = target
        items_out, items_in = os.pipe()
        replies_out, replies_in = os.pipe()
        widen(items_in, pipe_bytes)
        try:
            self._child = subprocess.Popen(
                [sys.executable, "-c", _BOOT, str(items_out), str(replies_in), *sys.path],
                pass_fds=(items_out, replies_in),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        except BaseException:
            for fd in (items_in, replies_out):
                os.close(fd)
            raise
        finally:
            os.close(items_out)
            os.close(replies_in)
        self._items = ItemWriter(items_in, backlog_bytes)
        self._replies = Connection(replies_out, writable=False)
        self._stopped = False
        self._ready = False
        with contextlib.suppress(BrokenPipeError, ConnectionError):  # gone: ready() says so
            self._items.send((drfctl.__file__, start, init))

    def ready(self, timeout_s: float = 0.0) -> bool:
        """Whether the child has built its context (waiting up to ``timeout_s`` [s] for
        it); raises :class:`WriterRefusedError` if it could not (the child has then ended)."""
        if self._ready:
            return True
        if self._stopped:
            raise WriterRefusedError("it was ended")
        try:
            if timeout_s > 0:
                self._items.flush()  # the first message whole: the child waits for it
            else:
                self._items.pump()
            if not self._replies.poll(timeout_s):
                return False
            kind, value = self._replies.recv()
        except (EOFError, ConnectionError, BrokenPipeError):
            code = self._join_child()
            self._end(kill=True)
            raise WriterRefusedError(f"it ended (exit code {code}) before it was ready") from None
        if kind != _READY:
            self._end(kill=True)
            raise WriterRefusedError(str(value))
        self._ready = True
        return True

    def _kill_child(self) -> None:
        with contextlib.suppress(OSError):
            self._child.kill()

    def _join_child(self) -> int | None:
        return self._child.wait()


def child_main(items_fd: int, replies_fd: int) -> None:
    """The child: its context built from the first message, then the items and calls."""
    lower_priority()  # below the control loop, as a forked writer is
    replies = Connection(replies_fd, readable=False)
    items = ItemReader(items_fd)
    with contextlib.suppress(BrokenPipeError, EOFError, ConnectionError):
        try:
            origin, start, init = items.recv()
            if origin != drfctl.__file__:
                raise WriterRefusedError(f"it imported {drfctl.__file__}, not {origin}")
            context, work = start(init)
        except (EOFError, BrokenPipeError, ConnectionError):
            raise
        except BaseException as exc:
            refused = isinstance(exc, WriterRefusedError)
            replies.send((_REFUSED, exc.reason if refused else f"{type(exc).__name__}: {exc}"))
            return
        replies.send((_READY, None))
        parent = os.getppid()

        def work_for_parent(context: Any, item: Any) -> None:
            if os.getppid() != parent:  # the caller is gone (killed): end at an item's end
                os._exit(0)
            work(context, item)

        serve_items(context, work_for_parent, (), items, replies)
