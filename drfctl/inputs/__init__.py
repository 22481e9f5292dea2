"""Stream inputs from elsewhere: CSV files and ROS 2 bags, one reader per file kind.

A reader (:class:`InputReader`) says whether it takes a file (from its name and first bytes)
and reads it into checked joint or pose samples; :func:`load_input` turns those into a drfctl
stream recording in memory (see :mod:`drfctl.inputs.samples`) and loads it like any
recording, so ``replay`` scales a bag exactly as a recorded RP-1 stream. A file no reader
takes is loaded as a drfctl recording. Adding a kind = a new module with a reader class,
listed in :data:`READERS`. The ROS 2 readers import their libraries (the ``ros`` extra) only
when a bag is read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from drfctl.inputs.csv_file import CsvReader
from drfctl.inputs.ros2_mcap import Ros2McapReader
from drfctl.inputs.rosbag_sqlite import RosbagSqliteReader
from drfctl.inputs.samples import (
    InputError,
    JointSamples,
    PoseSamples,
    recording_bytes,
    to_robot_joints,
)
from drfctl.mcapio.recording import LoadedStream, load_stream
from drfctl.override import SpeedOverride
from drfctl.robot import Robot

__all__ = [
    "READERS",
    "InputError",
    "InputReader",
    "import_input",
    "is_stream_input",
    "load_input",
    "reader_for",
]

HEAD_BYTES = 4096  # [bytes] read to tell a file's kind
MAX_FILE_BYTES = 1 << 30  # [bytes]: a larger CSV or bag is refused (work bound)


class InputReader(Protocol):
    """Reads one kind of file into samples; ``name`` says which kind (for messages)."""

    name: str

    def accepts(self, path: Path, head: bytes) -> bool:
        """Whether this reader takes ``path`` (whose first bytes are ``head``)."""
        ...

    def read(self, path: Path, data: bytes, topic: str | None = None) -> JointSamples | PoseSamples:
        """The samples of the file ``data`` (named ``path``), checked (:class:`InputError`
        naming the field at fault); ``topic``: the bag topic to read (None: the one
        candidate; a kind without topics refuses one)."""
        ...


READERS: tuple[InputReader, ...] = (CsvReader(), Ros2McapReader(), RosbagSqliteReader())


def reader_for(name: Path, head: bytes) -> InputReader | None:
    """The reader that takes a file named ``name`` whose first bytes are ``head``, or None
    (a drfctl recording, or not a stream at all)."""
    return next((r for r in READERS if r.accepts(name, head)), None)


def stream_recording(
    path: Path,
    stream_name: str,
    data: bytes,
    robot: Robot,
    reader: InputReader,
    topic: str | None = None,
) -> bytes:
    """The file ``data`` (named ``path`` in errors) read by ``reader`` (the bag's ``topic``
    if given), as the bytes of a drfctl stream recording on ``robot`` named ``stream_name``."""
    samples = reader.read(path, data, topic)
    if isinstance(samples, JointSamples):
        samples = to_robot_joints(path, "", samples, robot)
    return recording_bytes(samples, robot, stream_name, reader.name)


def is_stream_input(path: Path) -> bool:
    """Whether a reader of :data:`READERS` takes the file ``path`` (a CSV, a ROS 2 bag)."""
    return reader_for(path, _head(path)) is not None


def import_input(path: Path, robot: Robot | None, topic: str | None = None) -> bytes:
    """The CSV file or ROS 2 bag ``path`` (its ``topic``, if given) as the bytes of a drfctl
    stream recording on ``robot`` (what ``drfctl import`` writes; required: the input names
    none); anything else is refused with its name."""
    reader = reader_for(path, _head(path))
    if reader is None:
        if not path.is_file():
            raise InputError(path, "", "no such file")
        raise InputError(
            path, "", "not a CSV file (.csv) or a ROS 2 bag (.mcap of profile ros2, .db3)"
        )
    if robot is None:
        raise InputError(path, "", f"a {reader.name} names no robot: give --robot NAME|FILE.toml")
    return stream_recording(path, path.stem, _read(path), robot, reader, topic)


def _read(path: Path) -> bytes:
    """The bytes of an input file, within the work bound."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(path, "", f"{size} bytes; at most {MAX_FILE_BYTES} are read")
        return path.read_bytes()
    except OSError as exc:
        raise InputError(path, "", f"cannot read: {exc.strerror or exc}") from None


def _head(path: Path) -> bytes:
    try:
        with path.open("rb") as f:
            return f.read(HEAD_BYTES)
    except OSError:  # the recording loader says what is wrong with it
        return b""


def load_input(
    source: str | Path | bytes,
    robot: Robot | None = None,
    speed_override: SpeedOverride | None = None,
    name: str | Path | None = None,
    file_name: str | None = None,
) -> LoadedStream:
    """Load a stream from a file (or its bytes, named ``name`` in errors): a drfctl
    recording, a CSV file or a ROS 2 bag; the latter carry no robot, so ``robot`` is
    required for them. ``file_name``: the input's own file name, where ``name`` is something
    else (a run log's attachment): it tells the kind (by its suffix) and names the stream.

    The stream's ``contents.path`` is the file itself, so a run log of it embeds the file
    as given (and :func:`~drfctl.mcapio.runlog.open_run_log` reads it back the same way)."""
    if isinstance(source, bytes):
        data, path = source, Path(name or "(in memory)")
    else:
        path = Path(name or source)
        if reader_for(path, _head(Path(source))) is None:
            return load_stream(source, robot, speed_override=speed_override, name=name)
        data = _read(Path(source))
    own = Path(file_name) if file_name else path
    reader = reader_for(own, data[:HEAD_BYTES])
    if reader is None:
        return load_stream(data, robot, speed_override=speed_override, name=path)
    if robot is None:
        raise InputError(path, "", f"a {reader.name} names no robot: give --robot NAME|FILE.toml")
    recording = stream_recording(path, own.stem, data, robot, reader)
    return load_stream(recording, robot, speed_override=speed_override, name=path)
