"""``--engine ray``: cases as Ray tasks, on a local Ray or an existing cluster (``--address``).

Each task carries its case (profile and URDF texts, stream bytes: nothing that names a
file of this machine) and returns its outcome (row, and the run log's bytes with
``--logs``); the driver writes everything into the results folder as tasks finish
(``ray.wait``), so nodes need drfctl installed but no shared file system. At most
twice the CPUs' tasks are in flight (one running and one queued per CPU), so a large sweep
does not fill the object store with queued cases. Ray is an optional extra: ``pip install
'drfctl[ray]'``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from typing import Any

from drfctl.errors import DrfctlError
from drfctl.sweep.cases import Case
from drfctl.sweep.engine import CaseFunction
from drfctl.sweep.worker import STATUS_FAILED, Outcome


def _call(fn: CaseFunction, case: Case) -> Outcome:
    return fn(case)


class RayEngine:
    """Ray tasks of one CPU each; a local Ray of ``workers`` CPUs unless ``address``
    names a running cluster (or Ray is already initialised in this process)."""

    name = "ray"

    def __init__(self, workers: int, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise DrfctlError(
                "--engine ray: Ray is not installed (pip install 'drfctl[ray]')"
            ) from None
        self.ray = ray
        self.owned = not ray.is_initialized()
        if self.owned:
            options: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
            }
            try:
                if address is None:
                    ray.init(num_cpus=workers, **options)
                else:
                    ray.init(address=address, **options)
            except Exception as exc:  # Ray's own errors: connection refused, bad address
                raise DrfctlError(f"--engine ray: cannot start Ray: {exc}") from None
        cpus = int(ray.cluster_resources().get("CPU", workers))
        self.workers = workers if address is None else cpus
        self.in_flight = 2 * self.workers  # a queued task per CPU: no gap between tasks
        self.pending: dict[Any, Case] = {}
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_call)

    def map(self, fn: CaseFunction, cases: Sequence[Case]) -> Iterator[Outcome]:
        ray = self.ray
        todo = iter(cases)
        fn_ref = ray.put(fn)
        while True:
            for case in todo:
                self.pending[self._remote.remote(fn_ref, case)] = case
                if len(self.pending) >= self.in_flight:
                    break
            if not self.pending:
                return
            done, _ = ray.wait(list(self.pending), num_returns=1)
            for ref in done:
                case = self.pending.pop(ref)
                try:
                    yield ray.get(ref)
                except ray.exceptions.RayError as exc:  # a worker died: the case's row
                    error = f"ray: {type(exc).__name__}: {str(exc).splitlines()[0]}"
                    yield Outcome(case.row_params() | {"status": STATUS_FAILED, "error": error})

    def close(self, interrupted: bool = False) -> None:
        if interrupted:
            for ref in self.pending:
                self.ray.cancel(ref, force=True)
        self.pending.clear()
        if self.owned:
            self.ray.shutdown()
