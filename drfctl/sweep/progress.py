"""Progress bars on stderr (rich), one per stage: sweeps and ``paper``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any


class Bars:
    """Reporter ``(stage, done, total)``: one bar per stage; :meth:`describe` relabels one."""

    def __init__(self, progress: Any) -> None:
        self.progress = progress
        self.bars: dict[str, Any] = {}

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage not in self.bars:
            self.bars[stage] = self.progress.add_task(stage, total=total)
        self.progress.update(self.bars[stage], completed=done, total=total)

    def describe(self, stage: str, text: str) -> None:
        self.progress.update(self.bars[stage], description=text)


@contextmanager
def progress_bars() -> Iterator[Bars]:
    """Bars drawn on stderr while the block runs (removed at its end)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    console = Console(stderr=True)
    live = console.is_terminal  # no bar (nor its blank line) into a file or a pipe
    with Progress(*columns, console=console, transient=True, disable=not live) as progress:
        yield Bars(progress)


@contextmanager
def progress_bar(name: str) -> Iterator[Callable[[int, int, int], None]]:
    """A sweep's reporter (done, total, failed): one bar, the failures in its label."""
    with progress_bars() as bars:

        def report(done: int, total: int, failed: int) -> None:
            bars(name, done, total)
            if failed:
                bars.describe(name, f"{name} ({failed} failed)")

        yield report
