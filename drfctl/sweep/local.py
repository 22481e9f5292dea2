"""``--engine local``: a pool of worker processes on this machine (the default).

Workers are forked from a fork server that has imported drfctl's run path once (the
model, the QP, TOPP-RA), so each starts without paying the imports; they ignore Ctrl-C
(the parent handles it and terminates them: :meth:`LocalEngine.close`).
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator, Sequence

from drfctl.sweep.cases import Case
from drfctl.sweep.engine import CaseFunction
from drfctl.sweep.worker import Outcome

#: modules the fork server imports once for every worker
PRELOAD = ["drfctl.sweep.worker", "drfctl.runner", "drfctl.spec", "drfctl.topp", "toppra"]


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalEngine:
    """``workers`` processes of a :class:`multiprocessing.pool.Pool` (fork server)."""

    name = "local"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        self.pool = ctx.Pool(workers, initializer=_ignore_sigint)

    def map(self, fn: CaseFunction, cases: Sequence[Case]) -> Iterator[Outcome]:
        yield from self.pool.imap_unordered(fn, cases, chunksize=1)

    def close(self, interrupted: bool = False) -> None:
        if interrupted:
            self.pool.terminate()
        else:
            self.pool.close()
        self.pool.join()
