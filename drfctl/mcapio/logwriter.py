"""A writer thread: work items done in order off the caller's thread, through a bounded queue.

The run logger hands each batch of cycles to one of these, so that encoding and writing the
log never stalls the control loop for more than a queue put: where the queue is full (the
writer behind), the item is held by the caller and queued at a later submit, and the caller
waits only past ``hold`` held items (or at :meth:`wait` and :meth:`close`). An error in
the thread is kept and raised in the caller's thread at its next :meth:`submit`,
:meth:`wait` or :meth:`close` (once), so a full disk is the same one-line error as when
writing inline; items after the error are dropped.
"""

from __future__ import annotations

import queue
import threading
from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

Item = TypeVar("Item")
_STOP = object()


class WriterThread(Generic[Item]):
    """Runs ``work(item)`` for each submitted item on one daemon thread, in order.

    ``depth``: the queue bound in items; ``hold``: the items the caller holds beyond it
    while the queue is full (queued at its next submits); a producer that gets this far
    ahead waits.
    """

    def __init__(
        self,
        work: Callable[[Item], None],
        depth: int = 16,
        name: str = "drfctl-writer",
        hold: int = 0,
    ) -> None:
        self._work = work
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._held: deque = deque()
        self.hold = hold
        self._error: BaseException | None = None
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is _STOP:
                    return
                if self._error is None:
                    self._work(item)
            except BaseException as exc:  # kept for the caller's thread
                self._error = exc
            finally:
                self._queue.task_done()

    def _raise(self) -> None:
        if self._error is not None:
            exc, self._error = self._error, None
            self._held.clear()  # dropped, as the queued ones after the error
            self._stop()
            raise exc

    def _stop(self) -> None:
        if not self._stopped:
            self._stopped = True
            self._queue.put(_STOP)
            self._thread.join()

    @property
    def held(self) -> int:
        """Items submitted but not yet queued (the queue was full)."""
        return len(self._held)

    def _queue_held(self, wait: bool) -> None:
        """Queue the held items in order: as many as fit, or (``wait``) all."""
        while self._held:
            try:
                self._queue.put(self._held[0], block=wait)
            except queue.Full:
                return
            self._held.popleft()

    def submit(self, item: Item) -> None:
        """Queue ``item``, held here while the queue is full (waits past ``hold`` held
        items); raises a pending error."""
        self._raise()
        if self._stopped:
            return
        self._held.append(item)
        self._queue_held(wait=False)
        while len(self._held) > self.hold:
            self._queue.put(self._held.popleft())

    def wait(self) -> None:
        """Wait until every submitted item is done; raises a pending error."""
        if not self._stopped:
            self._queue_held(wait=True)
            self._queue.join()
        self._raise()

    def close(self) -> None:
        """Finish every submitted item and end the thread; raises a pending error."""
        if not self._stopped and self._error is None:
            self._queue_held(wait=True)
        self._stop()
        self._raise()
