"""MCAP framing: the writer, the tolerant reader, and a file's kind without a full decode.

Every channel is JSON with a JSON Schema (schema encoding ``jsonschema``); log times are
nanoseconds of run time (0 at the first cycle or sample); chunks are zstd-compressed and
small, and the writer flushes every ``FLUSH_EVERY`` messages, so a writer killed mid-run
loses at most the last fraction of a second. Reading tolerates truncation: every complete
chunk before the damage is recovered and the file is reported as truncated.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import orjson
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from drfctl import __version__, outputs
from drfctl.errors import McapFileError

PROFILE = "drfctl"
CHUNK_SIZE = 32 * 1024  # [bytes]: ~20 cycles of 2 ms per chunk
FLUSH_EVERY = 100  # messages between forced flushes: 0.2 s of a 2 ms run

KIND_RUN = "run_log"
KIND_STREAM = "rp1_stream"
KIND_UNKNOWN = "unknown"
# the topic that makes a file without drfctl metadata a run log or a stream
KIND_TOPICS = {"/drf/cycle": KIND_RUN, "/rp1/setpoint": KIND_STREAM}

Source = str | Path | bytes | IO[bytes]  # a file path, a whole file in memory, or an open file


def check_output(path: Path, force: bool) -> None:
    """Refuse to overwrite ``path`` unless ``force``, and claim it: the one check of every
    output (see :func:`drfctl.outputs.claim`)."""
    outputs.claim(path, force)


class McapWriter:
    """An MCAP file being written: JSON channels with JSON Schemas, metadata, attachments.

    Use as a context manager; :meth:`close` finishes the file (summary, footer) whatever
    happened, so an interrupted or failed run still leaves a readable file.
    """

    def __init__(self, target: Path | IO[bytes], force: bool = False) -> None:
        """``target``: a file path (refused if it exists, unless ``force``; written to
        its partial name and renamed into place by :meth:`commit`, see
        :mod:`drfctl.outputs`) or an open binary file (e.g. ``io.BytesIO``, left open on
        :meth:`close`)."""
        self._owned = isinstance(target, str | os.PathLike)
        self.force = force
        if self._owned:
            path = Path(target)
            outputs.claim(path, force)
            self._file: IO[bytes] = outputs.GuardedFile(outputs.open_partial(path), path)
        else:
            path, self._file = Path(getattr(target, "name", "(in memory)")), target
        self.path = path
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        self._channels: dict[str, int] = {}
        self._count = 0
        self._closed = False
        self._settled = not self._owned  # renamed into place, kept or discarded
        try:
            self._writer.start(profile=PROFILE, library=f"drfctl {__version__}")
        except BaseException:
            self.discard()
            raise

    def channel(self, topic: str, schema: dict[str, Any]) -> int:
        schema_id = self._writer.register_schema(
            name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
        )
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="json", schema_id=schema_id
        )
        self._channels[topic] = channel_id
        return channel_id

    def write(self, topic: str, t_ns: int, message: dict[str, Any], sequence: int = 0) -> None:
        """Write one JSON message (numpy arrays allowed) at log time ``t_ns`` [ns]."""
        data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
        self.write_encoded(topic, t_ns, data, sequence)

    def write_encoded(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        """Write one message already encoded for its channel."""
        self._writer.add_message(
            self._channels[topic], log_time=t_ns, publish_time=t_ns, data=data, sequence=sequence
        )
        self._count += 1
        if self._count % FLUSH_EVERY == 0:
            self._writer.flush()

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """Metadata record; values that are not strings are stored as JSON."""
        self._writer.add_metadata(
            name, {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        )

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self._writer.add_attachment(now, now, name, media_type, data)

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        """Finish the file (summary, footer); a path target stays under its partial name
        until :meth:`commit` or :meth:`keep`."""
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                if self._owned:
                    self._file.close()

    def _settle(self) -> bool:
        """Finish the file; True the first time (it is then to be put in place), False if
        it was settled before. A file that cannot be finished is discarded."""
        if self._settled:
            self.close()
            return False
        try:
            self.close()
        except BaseException:
            self.discard()
            raise
        self._settled = True
        return True

    def commit(self) -> Path:
        """Finish the file and rename it into place; returns its path."""
        if self._settle():
            outputs.commit(self.path)
        return self.path

    def keep(self, status: str) -> Path:
        """Finish the file of a run that did not complete (``status``: interrupted or
        failed) and put it in place, unless ``--force`` would rename it over an existing
        file: it is then kept beside it as ``NAME.STATUS.mcap``. Returns where it is."""
        if not self._settle():
            return self.path
        dest = self.path
        if not outputs.claimed(self.path) and self.path.exists():
            dest = outputs.kept_path(self.path, status)
        return outputs.commit(self.path, dest)

    def discard(self) -> None:
        """Give up a path target: close the file unfinished, remove the partial file and
        the placeholder."""
        if self._settled:
            return
        self._settled = self._closed = True
        with contextlib.suppress(Exception):
            self._file.close()
        outputs.discard(self.path)

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.commit()
        elif self._owned:
            self.discard()
        else:
            self.close()


@dataclass
class McapContents:
    """Everything read from an MCAP file.

    messages: per topic, the list of (log_time [ns], decoded JSON message).
    truncated: the file ended before its footer (the writer was killed); ``error`` says how.
    """

    path: Path
    profile: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    truncated: bool = False
    error: str | None = None

    @property
    def kind(self) -> str:
        return _kind(self.metadata, self.messages)

    def topic_schema(self, topic: str) -> str:
        for ch in self.channels.values():
            if ch.topic == topic:
                schema = self.schemas.get(ch.schema_id)
                return schema.name if schema else ""
        return ""

    def meta_json(self, name: str, key: str, default: Any = None) -> Any:
        value = self.metadata.get(name, {}).get(key)
        return default if value is None else json.loads(value)

    @property
    def message_count(self) -> int:
        return sum(len(v) for v in self.messages.values())


def _kind(metadata: dict[str, dict[str, str]], topics: dict[str, Any]) -> str:
    meta = metadata.get(PROFILE, {})
    if "kind" in meta:
        return meta["kind"]
    return next((k for topic, k in KIND_TOPICS.items() if topic in topics), KIND_UNKNOWN)


def _open(source: Source, name: Path) -> tuple[IO[bytes], bool]:
    """An open binary stream of ``source`` and whether it was opened here (to close)."""
    if isinstance(source, bytes | bytearray | memoryview):
        if len(source) == 0:
            raise McapFileError(name, "empty file")
        return io.BytesIO(bytes(source)), True
    if isinstance(source, str | os.PathLike):
        if not name.is_file():
            raise McapFileError(name, "no such file")
        if name.stat().st_size == 0:
            raise McapFileError(name, "empty file")
        return name.open("rb"), True
    return source, False


def _read(source: Source, out: McapContents, until_kind: bool) -> McapContents:
    f, owned = _open(source, out.path)
    decoded_topics: dict[int, str] = {}
    try:
        for rec in StreamReader(f, record_size_limit=1 << 30).records:
            if isinstance(rec, Header):
                out.profile = rec.profile
            elif isinstance(rec, Schema):
                out.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                out.channels[rec.id] = rec
                out.messages.setdefault(rec.topic, [])
                if rec.message_encoding == "json":
                    decoded_topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                if until_kind:  # the messages are not needed, only the channels
                    continue
                topic = decoded_topics.get(rec.channel_id)
                if topic is not None:
                    out.messages[topic].append((rec.log_time, json.loads(rec.data)))
                elif (ch := out.channels.get(rec.channel_id)) is not None:
                    out.messages[ch.topic].append((rec.log_time, rec.data))
            elif isinstance(rec, Metadata):
                out.metadata[rec.name] = dict(rec.metadata)
                if until_kind and "kind" in out.metadata.get(PROFILE, {}):
                    break
            elif isinstance(rec, Attachment):
                out.attachments[rec.name] = bytes(rec.data)
            elif isinstance(rec, Footer):
                break
    except McapError as exc:
        if not out.schemas and not out.channels and not out.profile:
            raise McapFileError(out.path, f"not an MCAP file ({exc})") from None
        out.truncated, out.error = True, f"{type(exc).__name__}: {exc}"
    except (ValueError, EOFError, OSError, struct.error) as exc:  # a record cut short
        if not out.profile and not out.channels:
            raise McapFileError(out.path, f"not an MCAP file ({exc})") from None
        out.truncated, out.error = True, f"{type(exc).__name__}: {exc}"
    finally:
        if owned:
            f.close()
    return out


def _name(source: Source, name: str | Path | None) -> Path:
    if name is not None:
        return Path(name)
    if isinstance(source, str | os.PathLike):
        return Path(source)
    return Path(getattr(source, "name", "(in memory)"))


def read_mcap(source: Source, name: str | Path | None = None) -> McapContents:
    """Read an MCAP file (a path, its bytes or an open binary file; ``name`` names it in
    errors) written by drfctl or another tool, as far as it is intact."""
    return _read(source, McapContents(_name(source, name)), until_kind=False)


def file_kind(source: Source) -> str:
    """``run_log``, ``rp1_stream`` or ``unknown``, without decoding the messages: the
    records are read only until the ``drfctl`` metadata (written before any message)."""
    return _read(source, McapContents(_name(source, None)), until_kind=True).kind


def default_log_name(task: str, method: str, t_end: float) -> str:
    return f"{task}_{method}_{t_end:.2f}.mcap"


def resolve_output(out: str | Path, default_name: str) -> Path:
    """``--out`` as a file path; a folder (existing, or given with a trailing /) gets
    ``default_name`` inside it."""
    path = Path(out)
    try:
        is_dir = path.is_dir()
    except OSError:  # a name too long, ...: not a folder; the output's claim says why
        is_dir = False
    if is_dir or str(out).endswith(os.sep):
        return path / default_name
    return path
