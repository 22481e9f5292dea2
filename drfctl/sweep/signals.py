"""Ctrl-C and SIGTERM during a sweep: the first one stops it, further ones wait for the stop.

:func:`stop_signals` turns SIGINT and SIGTERM into :class:`Stop` (a KeyboardInterrupt
carrying the signal), raised once in the main thread; the sweep then terminates its workers
and writes the rows it has. Exit codes follow the shell's: 128 + the signal (130, 143).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager


class Stop(KeyboardInterrupt):
    """The sweep was asked to stop by signal ``signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def exit_code(signum: int) -> int:
    """The shell's exit status of a command stopped by ``signum``: 128 + signum."""
    return 128 + signum


@contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block, the first SIGINT or SIGTERM raises :class:`Stop`; later ones are
    ignored until the block has cleaned up. Outside the main thread: signals untouched."""
    stopping = False

    def handler(signum: int, frame: object) -> None:
        nonlocal stopping
        if not stopping:
            stopping = True
            raise Stop(signum)

    try:
        previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
