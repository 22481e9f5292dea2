"""The engine seam: what runs a sweep's cases, and the registry of engines by name.

An engine maps a case function (module-level, picklable: it travels to the workers) over
cases and yields the outcomes as they finish, in any order; :meth:`Engine.close` stops
its workers (at once when ``interrupted``). A new engine is a module with a class of this
shape and one entry in :data:`ENGINES`; its heavy imports stay inside it (``ray`` is
imported only when ``--engine ray`` is asked for).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Protocol

from drfctl.errors import DrfctlError
from drfctl.sweep.cases import Case
from drfctl.sweep.worker import Outcome

CaseFunction = Callable[[Case], Outcome]


class Engine(Protocol):
    """Runs cases on ``workers`` processes (``name``: ``local``, ``ray``)."""

    name: str
    workers: int

    def map(self, fn: CaseFunction, cases: Sequence[Case]) -> Iterator[Outcome]:
        """``fn(case)`` for every case, yielded as each finishes."""
        ...

    def close(self, interrupted: bool = False) -> None:
        """Stop the workers; ``interrupted``: at once, abandoning unfinished cases."""
        ...


def _local(workers: int, address: str | None) -> Engine:
    from drfctl.sweep.local import LocalEngine

    return LocalEngine(workers)


def _ray(workers: int, address: str | None) -> Engine:
    from drfctl.sweep.ray_engine import RayEngine

    return RayEngine(workers, address)


#: engine name -> factory (workers, address) -> Engine
ENGINES: dict[str, Callable[[int, str | None], Engine]] = {"local": _local, "ray": _ray}


def check_engine(name: str, address: str | None = None) -> None:
    """Refuse an unknown engine, or an address for an engine that takes none."""
    if name not in ENGINES:
        raise DrfctlError(f"--engine: unknown engine {name!r}; engines are {', '.join(ENGINES)}")
    if address is not None and name != "ray":
        raise DrfctlError("--address: only for --engine ray")


def make_engine(name: str, workers: int, address: str | None = None) -> Engine:
    """The engine ``name`` with ``workers`` worker processes."""
    check_engine(name, address)
    return ENGINES[name](workers, address)
