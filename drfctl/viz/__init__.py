"""Rerun recordings of run logs and stream recordings (``drfctl view``).

Everything is logged with Rerun's columnar API (``send_columns``) on two timelines, the run
time ``t`` and the ``cycle`` index, under a blueprint that lays out a 3D view (the first
run's robot from its URDF through rerun's loader, moved by its joint transforms; every run's
skeleton and tool axes; nominal and performed paths), the path in its working plane, the
speed ratio, per-joint position/velocity/acceleration with nominal trajectory and limits,
and the path errors. Several runs share one recording under ``runs/<label>`` entity paths.
"""

from __future__ import annotations

from pathlib import Path

from drfctl.viz.draw import blueprint, skeleton, write_recording
from drfctl.viz.sources import PLANES, ViewSource, load_source, run_view, stream_view

__all__ = [
    "PLANES",
    "ViewSource",
    "blueprint",
    "load_source",
    "run_view",
    "skeleton",
    "stream_view",
    "view",
    "write_recording",
]


def view(
    paths: list[Path], save: Path | None, spawn: bool = False, connect: str | None = None
) -> list[ViewSource]:
    """``drfctl view``: read the files and write one recording of all of them (``connect``:
    also send it to the viewer at that gRPC URL)."""
    sources = [load_source(Path(p)) for p in paths]
    write_recording(sources, save, spawn, connect)
    return sources
