"""MCAP framing: the writer, the tolerant reader, and a file's kind without a full decode.

Every channel is JSON with a JSON Schema (schema encoding ``jsonschema``); log times are
nanoseconds of run time (0 at the first cycle or sample); chunks are zstd-compressed and
small, and the writer flushes every ``FLUSH_EVERY`` messages, so a writer killed mid-run
loses at most the last fraction of a second; the data section and the summary carry CRCs.

Reading (:func:`read_mcap`, one pass over the file in memory) tolerates truncation: every
complete chunk before the cut is recovered and the file is reported as truncated (a
warning). Damage is an error (:class:`~drfctl.errors.McapCorruptError`, naming the chunk
and byte offset; :class:`~drfctl.errors.McapMessageError` for one message): CRCs (chunks,
attachments, data section, summary), decompression bounded by the sizes claimed, the
summary's statistics and chunk index against what was read, drfctl's channels JSON, in
time order and nested at most :data:`MAX_MESSAGE_DEPTH` deep, drfctl's metadata records
(:mod:`drfctl.mcapio.metadata`).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import orjson
import zstandard
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from drfctl import __version__, outputs
from drfctl.errors import McapCorruptError, McapEncodingError, McapFileError, McapMessageError
from drfctl.mcapio.channels import READ_CHECKS
from drfctl.mcapio.journal import Journal, resume_writer
from drfctl.mcapio.metadata import check_metadata
from drfctl.mcapio.schema_check import decode_json, within_depth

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
        self._writer = self._mcap_writer(self._file)
        self._channels: dict[str, int] = {}
        self._remote: Any = None  # the records' writer in another process, once handed over
        self._count = 0
        self._closed = False
        self._settled = not self._owned  # renamed into place, kept or discarded
        #: the calls made on the mcap writer, for another process to go on writing the file
        #: (a path target's, until :meth:`end_journal`)
        self.journal: Journal | None = Journal() if self._owned else None
        try:
            self._writer.start(PROFILE, f"drfctl {__version__}")
            self._record(Writer.start, PROFILE, f"drfctl {__version__}")
        except BaseException:
            self.discard()
            raise

    @staticmethod
    def _mcap_writer(stream: Any) -> Writer:
        return Writer(
            stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD, enable_data_crcs=True
        )

    @classmethod
    def resume(cls, path: Path, partial: Path, journal: Journal) -> McapWriter:
        """In another process: the writer of ``path`` whose partial file ``partial`` (the
        first writer's :attr:`partial_path`: it names that process) a writer made the
        ``journal``'s calls on (and nothing since): its mcap writer rebuilt from them,
        checked to give the file's bytes (:class:`~drfctl.mcapio.journal.JournalMismatchError`
        if not), writing on at the file's end. Finished by :meth:`close`; never renamed
        here (the first writer's process does it)."""
        try:
            f = open(partial, "r+b")  # noqa: SIM115 - kept open: the file
        except OSError as exc:
            raise outputs.OutputWriteError(path, exc) from None
        try:
            writer, stream, results = resume_writer(f, path, journal, cls._mcap_writer)
        except BaseException:
            f.close()
            raise
        self = cls.__new__(cls)
        self._owned, self.force, self.path = True, False, path
        self._file, self._writer = stream, writer
        self._channels = journal.channels(results)
        self._remote, self._count = None, journal.messages
        self._closed, self._settled, self.journal = False, True, None
        return self

    def _record(self, method: Any, *args: Any) -> None:
        if self.journal is not None and not self.journal.keep(method, *args):
            self.journal = None  # past its limits

    def end_journal(self) -> None:
        """No other process is to go on writing the file: keep no more calls."""
        self.journal = None

    def channel(self, topic: str, schema: dict[str, Any]) -> int:
        schema_args = (schema["title"], "jsonschema", json.dumps(schema).encode())
        schema_id = self._writer.register_schema(*schema_args)
        self._record(Writer.register_schema, *schema_args)
        channel_id = self._writer.register_channel(topic, "json", schema_id)
        self._record(Writer.register_channel, topic, "json", schema_id)
        self._channels[topic] = channel_id
        return channel_id

    def write(self, topic: str, t_ns: int, message: dict[str, Any], sequence: int = 0) -> None:
        """Write one JSON message (numpy arrays allowed) at log time ``t_ns`` [ns]."""
        data = orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY)
        self.write_encoded(topic, t_ns, data, sequence)

    def write_encoded(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        """Write one message already encoded for its channel."""
        channel = self._channels[topic]
        self._writer.add_message(channel, t_ns, data, t_ns, sequence)
        if self.journal is not None:
            self._record(Writer.add_message, channel, t_ns, data, t_ns, sequence)
        self._count += 1
        if self._count % FLUSH_EVERY == 0:
            self.flush()

    def metadata(self, name: str, values: dict[str, Any]) -> None:
        """Metadata record; values that are not strings are stored as JSON."""
        data = {k: v if isinstance(v, str) else json.dumps(v) for k, v in values.items()}
        self._writer.add_metadata(name, data)
        self._record(Writer.add_metadata, name, data)

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self._writer.add_attachment(now, now, name, media_type, data)
        self._record(Writer.add_attachment, now, now, name, media_type, data)

    def flush(self) -> None:
        self._writer.flush()
        self._record(Writer.flush)

    @property
    def records(self) -> Any:
        """The mcap writer the records go to (this process's, or one forwarding to
        another's after :meth:`hand_over`)."""
        return self._writer

    @property
    def forkable(self) -> bool:
        """Whether a forked process may write this file for it: a path target (its
        descriptor is inherited), or an ``io.BytesIO`` (the child fills its copy of the
        buffer, and hands back the whole at :meth:`close`: :meth:`buffer_content`)."""
        return (self._owned or type(self._file) is io.BytesIO) and not self._closed

    def buffer_content(self) -> memoryview | None:
        """An ``io.BytesIO`` target's bytes, a view without a copy (a forked writer's, for
        its caller's copy of the buffer; the buffer cannot grow while it is held); None for
        any other target."""
        return self._file.getbuffer() if type(self._file) is io.BytesIO else None

    @property
    def partial_path(self) -> Path:
        """The file written until it is renamed into place (a path target's)."""
        return outputs.partial_path(self.path)

    @property
    def resumable(self) -> bool:
        """Whether another process may go on writing this file (:meth:`resume`): a path
        target, not handed over, whose every call is in its journal."""
        return self.forkable and self._remote is None and self.journal is not None

    def flush_file(self) -> None:
        """Write the file object's buffer out (before a fork: the child then holds the only
        bytes not yet written)."""
        self._file.flush()

    def hand_over(self, remote: Any) -> None:
        """From here on another process (a forked child, which holds this writer as it was
        at the fork, or one that resumed it) writes the records: ``remote`` has the mcap
        writer's methods, forwarded to it, and ``abort`` (see
        :class:`~drfctl.mcapio.logprocess.ForwardedWriter`). The file is then closed here
        without writing (its buffer was flushed before the other process took it)."""
        self._writer = self._remote = remote
        self.journal = None

    def close(self) -> None:
        """Finish the file (summary, footer); a path target stays under its partial name
        until :meth:`commit` or :meth:`keep`."""
        if not self._closed:
            self._closed = True
            try:
                # a writer handed over to a forked process returns the bytes it wrote into
                # its copy of an in-memory buffer (None for a file: it wrote the file)
                written = self._writer.finish()
                if written is not None:
                    self._file.seek(0)
                    self._file.write(written)
                    self._file.truncate()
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
        return outputs.commit(self.path, dest, complete=False)

    def discard(self) -> None:
        """Give up a path target: close the file unfinished, remove the partial file and
        the placeholder."""
        if self._settled:
            return
        self._settled = self._closed = True
        if self._remote is not None:
            self._remote.abort()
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
    damage: the first integrity fault found (corrupt chunk or record, summary that disagrees
    with the data, a message of one of drfctl's channels that does not decode or is out of
    time order, another encoding on one of them); reading stopped at a corrupt chunk.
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
    damage: McapFileError | None = None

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
        try:
            size = name.stat().st_size
            if size == 0:
                raise McapFileError(name, "empty file")
            if size > MAX_FILE:
                raise McapFileError(name, f"{size} bytes; drfctl reads MCAP files up to 2 GiB")
            return name.open("rb"), True
        except OSError as exc:  # permission denied, ...
            raise McapFileError(name, f"cannot read: {exc.strerror or exc}") from None
    return source, False


# ------------------------------------------------------------------ reading

MAGIC = b"\x89MCAP0\r\n"
MAX_RECORD = 1 << 30  # [bytes]: a larger record is corrupt, whatever its length field says
MAX_CHUNK = 1 << 28  # [bytes] uncompressed: a chunk claiming more is corrupt
# all chunks together unpack to at most this many times the file's size, plus 16 MiB
# (drfctl's logs: about 4 times): a zstd bomb is refused before it is unpacked
MAX_RATIO = 50
MAX_FILE = 1 << 31  # [bytes] a larger file is refused (it is read into memory)
# channels drfctl writes and reads: their messages must be JSON, decode and be in time order
OURS = ("/drf/", "/rp1/")
MAX_MESSAGE_DEPTH = 8  # JSON nesting of a message on them (drfctl's nest 3 deep)


def is_ours(topic: str) -> bool:
    """A channel drfctl writes (``/drf/...``, ``/rp1/...``): held to its schema."""
    return topic.startswith(OURS)


class _CutError(Exception):
    """The bytes end inside a record: the file was cut (truncated), or corrupt."""


class _Bytes:
    """A cursor over a record body; reading past its end is :class:`_CutError`."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, buf: memoryview, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > self.end:
            raise _CutError(f"{n} bytes wanted at byte {self.pos}, {self.end - self.pos} left")
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def u8(self) -> int:
        return self.take(1)[0]

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def text(self) -> str:
        return str(self.take(self.u32()), "utf-8")

    def blob32(self) -> bytes:
        return bytes(self.take(self.u32()))

    def blob64(self) -> bytes:
        return bytes(self.take(self.u64()))

    def text_map(self) -> dict[str, str]:
        end = self.pos + self.u32()
        out = {}
        while self.pos < end:
            key = self.text()
            out[key] = self.text()
        return out

    def id_map(self) -> dict[int, int]:
        end = self.pos + self.u32()
        out = {}
        while self.pos < end:
            key = self.u16()
            out[key] = self.u64()
        return out


@dataclass(frozen=True)
class ChunkRead:
    """A chunk as read: byte offset and record length [bytes], log time range [ns]."""

    offset: int
    length: int
    start_ns: int
    end_ns: int


class _Reader:
    """One pass over an MCAP file in memory: records by offset, CRCs and summary checked.

    What it finds wrong is kept in ``out.damage`` (the first fault; reading stops at a
    corrupt chunk or record) or, for a file cut short, ``out.truncated``/``out.error``.
    """

    def __init__(self, buf: bytes, out: McapContents, until_kind: bool) -> None:
        self.buf = memoryview(buf)
        self.out = out
        self.until_kind = until_kind
        self.chunks: list[ChunkRead] = []
        self.unpacked = 0  # [bytes] uncompressed size of the chunks so far
        self.chunk_index: list[Any] = []
        self.statistics: dict[str, Any] | None = None
        self.counts: dict[int, int] = {}
        self.last_time: dict[int, int] = {}
        self.data_end: int | None = None  # offset of the DataEnd record
        self.data_crc = 0
        self.footer: tuple[int, int, int, int] | None = None  # offset, start, offset start, crc
        # a file that ends with a footer and the magic was written to the end: a record that
        # runs past its end is corruption, not truncation
        self.complete = len(buf) >= 45 and bytes(self.buf[-8:]) == MAGIC and buf[-37] == 0x02

    # ---- faults
    @property
    def stopped(self) -> bool:
        """A corrupt record was found: nothing after it is read (a bad message or an
        encoding is noted and the reading goes on)."""
        return isinstance(self.out.damage, McapCorruptError)

    def corrupt(self, reason: str, offset: int | None, chunk: int | None = None) -> None:
        if self.out.damage is None:
            self.out.damage = McapCorruptError(self.out.path, reason, offset, chunk)

    def message_fault(self, err: McapFileError) -> None:
        if self.out.damage is None:
            self.out.damage = err

    # ---- top level
    def run(self) -> None:
        out, buf = self.out, self.buf
        if bytes(buf[:8]) != MAGIC:
            raise McapFileError(out.path, "not an MCAP file (no MCAP magic at its start)")
        pos, n = 8, len(buf)
        while pos < n:
            if n - pos < 9:
                self.cut(pos, "a record header cut short")
                return
            opcode = buf[pos]
            (length,) = struct.unpack("<Q", buf[pos + 1 : pos + 9])
            if length > MAX_RECORD or pos + 9 + length > n:
                self.cut(pos, f"record (opcode {opcode:#04x}) of {length} bytes runs past the end")
                return
            body = _Bytes(buf, pos + 9, pos + 9 + length)
            try:
                done = self.record(opcode, body, pos)
            except (_CutError, ValueError, struct.error, OverflowError, UnicodeDecodeError) as exc:
                self.corrupt(f"record (opcode {opcode:#04x}) does not parse: {exc}", pos)
                return
            if done or self.stopped:
                return
            pos += 9 + length
        self.cut(pos, "the file ends before its footer")

    def cut(self, pos: int, reason: str) -> None:
        if self.complete:  # ends with footer and magic: the damage is inside
            self.corrupt(reason, pos)
            return
        if not self.out.profile and not self.out.channels:
            raise McapFileError(self.out.path, f"not an MCAP file (at byte {pos}: {reason})")
        self.out.truncated = True
        self.out.error = f"cut at byte {pos}: {reason}"

    def record(self, opcode: int, b: _Bytes, pos: int) -> bool:
        """Handle one record; True at the end (footer, or the kind known in until_kind)."""
        out = self.out
        if opcode == 0x01:  # header
            out.profile = b.text()
            b.text()
        elif opcode in (0x03, 0x04, 0x05):  # schema, channel, message outside a chunk
            self.inner(opcode, b, pos, None)
        elif opcode == 0x06:  # chunk
            self.chunk(b, pos)
        elif opcode == 0x08:  # chunk index
            self.chunk_index.append(
                (b.u64(), b.u64(), b.u64(), b.u64())  # start, end time, offset, length
            )
        elif opcode == 0x09:  # attachment
            start = b.pos
            b.u64(), b.u64()
            name, _media = b.text(), b.text()
            data = b.blob64()
            crc = b.u32()
            if crc and zlib.crc32(self.buf[start : b.pos - 4]) != crc:
                self.corrupt(f"attachment {name!r}: CRC mismatch", pos)
                return False
            out.attachments[name] = data
        elif opcode == 0x0C:  # metadata
            name = b.text()
            out.metadata[name] = b.text_map()
            if self.until_kind and "kind" in out.metadata.get(PROFILE, {}):
                return True
        elif opcode == 0x0F:  # data end
            self.data_end = pos
            self.data_crc = b.u32()
        elif opcode == 0x0B:  # statistics
            self.statistics = {
                "message_count": b.u64(),
                "schema_count": b.u16(),
                "channel_count": b.u32(),
                "attachment_count": b.u32(),
                "metadata_count": b.u32(),
                "chunk_count": b.u32(),
                "start": b.u64(),
                "end": b.u64(),
                "channel_message_counts": b.id_map(),
            }
        elif opcode == 0x02:  # footer
            self.footer = (pos, b.u64(), b.u64(), b.u32())
            if not self.until_kind:
                self.check_summary()
            return True
        return False  # message index, attachment/metadata index, summary offset: not needed

    def chunk(self, b: _Bytes, pos: int) -> None:
        index = len(self.chunks)
        start_ns, end_ns, size, crc = b.u64(), b.u64(), b.u64(), b.u32()
        compression = b.text()
        data = b.take(b.u64())
        self.chunks.append(ChunkRead(pos, b.end - pos, start_ns, end_ns))
        if size > MAX_CHUNK:
            self.corrupt(f"claims {size} bytes uncompressed (at most {MAX_CHUNK})", pos, index)
            return
        self.unpacked += size
        if self.unpacked > MAX_RATIO * len(self.buf) + (16 << 20):
            reason = (
                f"the chunks claim {self.unpacked} bytes uncompressed up to here, more than "
                f"{MAX_RATIO} times the file's {len(self.buf)} bytes"
            )
            self.corrupt(reason, pos, index)
            return
        try:
            raw = _decompress(compression, data, size)
        except ValueError as exc:
            self.corrupt(str(exc), pos, index)
            return
        if crc and zlib.crc32(raw) != crc:
            self.corrupt("CRC mismatch (the chunk's data is corrupt)", pos, index)
            return
        inner = _Bytes(memoryview(raw), 0, len(raw))
        try:
            while inner.pos < inner.end:
                opcode, length = inner.u8(), inner.u64()
                body = _Bytes(inner.buf, inner.pos, inner.pos + length)
                if body.end > inner.end:
                    raise _CutError(f"record of {length} bytes runs past the chunk's end")
                if opcode == 0x00:
                    raise _CutError("a record of opcode 0x00 (invalid)")
                self.inner(opcode, body, pos, index)
                inner.pos = body.end
                if self.stopped:
                    return
        except (_CutError, ValueError, struct.error, UnicodeDecodeError) as exc:
            self.corrupt(f"a record inside does not parse: {exc}", pos, index)

    def inner(self, opcode: int, b: _Bytes, pos: int, chunk: int | None) -> None:
        """A schema, channel or message record (inside a chunk or not)."""
        out = self.out
        if opcode == 0x03:
            sid = b.u16()
            name, encoding, data = b.text(), b.text(), b.blob32()
            out.schemas.setdefault(sid, Schema(id=sid, name=name, encoding=encoding, data=data))
        elif opcode == 0x04:
            cid = b.u16()
            sid, topic, encoding = b.u16(), b.text(), b.text()
            metadata = b.text_map()
            if cid in out.channels:
                return
            out.channels[cid] = Channel(
                id=cid, topic=topic, message_encoding=encoding, schema_id=sid, metadata=metadata
            )
            out.messages.setdefault(topic, [])
            if is_ours(topic) and encoding != "json" and not self.until_kind:
                self.message_fault(McapEncodingError(out.path, topic, encoding))
        elif opcode == 0x05:
            cid, seq, log_time, _pub = b.u16(), b.u32(), b.u64(), b.u64()
            data = bytes(b.take(b.end - b.pos))
            self.counts[cid] = self.counts.get(cid, 0) + 1
            if self.until_kind:
                return
            ch = out.channels.get(cid)
            if ch is None:
                self.corrupt(f"a message on channel id {cid}, which is not defined", pos, chunk)
                return
            msgs = out.messages[ch.topic]
            if not is_ours(ch.topic):
                msgs.append((log_time, _loads(data) if ch.message_encoding == "json" else data))
                return
            if log_time < self.last_time.get(cid, 0):
                reason = (
                    f"log time goes back from {self.last_time[cid] * 1e-9:.6f} s "
                    "(messages out of order: chunks moved?)"
                )
                self.message_fault(
                    McapMessageError(out.path, ch.topic, len(msgs), reason, None, seq, log_time)
                )
                return
            self.last_time[cid] = log_time
            try:
                value = decode_json(data)
            except ValueError as exc:
                value, reason = None, f"not JSON ({exc})"
            else:
                reason = self.check_message(ch.topic, data, value)
            if reason is None:
                msgs.append((log_time, value))
            else:
                self.message_fault(
                    McapMessageError(out.path, ch.topic, len(msgs), reason, None, seq, log_time)
                )

    @staticmethod
    def check_message(topic: str, data: bytes, value: Any) -> str | None:
        """Why a decoded message of one of drfctl's channels is refused on read, or None:
        nested too deep (bounded work for everything after), or not the shape its channel
        promises (:data:`drfctl.mcapio.channels.READ_CHECKS`)."""
        brackets = data.count(b"[") + data.count(b"{")
        if brackets > 4 * MAX_MESSAGE_DEPTH and not within_depth(value, MAX_MESSAGE_DEPTH):
            return f"JSON nested more than {MAX_MESSAGE_DEPTH} deep"
        check = READ_CHECKS.get(topic)
        return check(value) if check is not None else None

    # ---- summary
    def check_summary(self) -> None:
        """The summary's CRC, its statistics and chunk index against what was read, the
        data section's CRC, and where the footer says the summary starts."""
        buf = self.buf
        f_pos, s_start, _, s_crc = self.footer or (0, 0, 0, 0)
        start = self.data_end + 13 if self.data_end is not None else f_pos  # after DataEnd
        if s_crc and zlib.crc32(buf[start if s_start else f_pos : f_pos + 25]) != s_crc:
            self.corrupt("the summary's CRC does not match (the summary is corrupt)", start)
            return
        if not self.check_index():
            return
        data_crc = zlib.crc32(buf[: self.data_end]) if self.data_end and self.data_crc else 0
        if data_crc != self.data_crc:
            self.corrupt(
                "the data section's CRC does not match (records changed, deleted or moved)",
                self.data_end,
            )
        elif s_start and s_start != start:
            self.corrupt(
                f"the footer puts the summary at byte {s_start}, it starts at byte {start} "
                "(bytes deleted or inserted before it)",
                f_pos,
            )

    def check_index(self) -> bool:
        """The summary's statistics and chunk index agree with what was read."""
        stats = self.statistics
        if stats is not None:
            for cid, n in stats["channel_message_counts"].items():
                got = self.counts.get(cid, 0)
                if got != n:
                    ch = self.out.channels.get(cid)
                    topic = ch.topic if ch else f"channel id {cid}"
                    self.corrupt(
                        f"the summary counts {n} messages on {topic}, {got} were read "
                        "(chunks deleted or inserted)",
                        None,
                    )
                    return False
            if stats["chunk_count"] != len(self.chunks):
                self.corrupt(
                    f"the summary counts {stats['chunk_count']} chunks, {len(self.chunks)} "
                    "were read (chunks deleted or inserted)",
                    None,
                )
                return False
        indexed = set(self.chunk_index)
        if not indexed:
            return True
        for i, c in enumerate(self.chunks):
            if (c.start_ns, c.end_ns, c.offset, c.length) not in indexed:
                self.corrupt(
                    "not where the summary's chunk index puts it (chunks deleted, moved or "
                    "swapped)",
                    c.offset,
                    i,
                )
                return False
        if len(indexed) != len(self.chunks):
            self.corrupt(
                f"the summary indexes {len(indexed)} chunks, {len(self.chunks)} were read",
                None,
            )
            return False
        return True


def _decompress(compression: str, data: memoryview, size: int) -> bytes:
    """A chunk's records, at most ``size`` bytes; ValueError says what is wrong."""
    if compression == "":
        raw = bytes(data)
    elif compression == "zstd":
        try:
            with zstandard.ZstdDecompressor().stream_reader(bytes(data)) as r:
                raw = r.read(size + 1)
                while len(raw) <= size and (more := r.read(size + 1 - len(raw))):
                    raw += more
        except zstandard.ZstdError as exc:
            raise ValueError(f"zstd data does not decompress ({exc})") from None
    elif compression == "lz4":
        import lz4.frame

        try:
            raw = lz4.frame.LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
        except RuntimeError as exc:
            raise ValueError(f"lz4 data does not decompress ({exc})") from None
    else:
        raise ValueError(f"unknown compression {compression[:40]!r} (zstd, lz4 or none)")
    if len(raw) != size:
        raise ValueError(
            f"decompresses to {len(raw)}{'+' if len(raw) > size else ''} bytes, "
            f"not the {size} it claims"
        )
    return raw


def _loads(data: bytes) -> Any:
    """A foreign JSON message: decoded if it is JSON, else its bytes (not ours: unused)."""
    try:
        return decode_json(data)
    except ValueError:
        return data


def _read(source: Source, out: McapContents, until_kind: bool) -> McapContents:
    f, owned = _open(source, out.path)
    try:
        buf = f.read()
    except OSError as exc:
        raise McapFileError(out.path, f"cannot read: {exc.strerror or exc}") from None
    finally:
        if owned:
            f.close()
    if not buf:
        raise McapFileError(out.path, "empty file")
    _Reader(buf, out, until_kind).run()
    if out.damage is None and not until_kind:
        out.damage = check_metadata(out.path, out.metadata)
    return out


def _name(source: Source, name: str | Path | None) -> Path:
    if name is not None:
        return Path(name)
    if isinstance(source, str | os.PathLike):
        return Path(source)
    return Path(getattr(source, "name", "(in memory)"))


def read_mcap(
    source: Source, name: str | Path | None = None, tolerate_damage: bool = False
) -> McapContents:
    """Read an MCAP file (a path, its bytes or an open binary file; ``name`` names it in
    errors) written by drfctl or another tool, as far as it is intact.

    A file cut short is read up to its last complete chunk (``truncated``). A damaged
    file (see :attr:`McapContents.damage`) is refused with that error, unless
    ``tolerate_damage``: what was read before the damage is then returned."""
    out = _read(source, McapContents(_name(source, name)), until_kind=False)
    if out.damage is not None and not tolerate_damage:
        raise out.damage
    return out


def file_kind(source: Source) -> str:
    """``run_log``, ``rp1_stream`` or ``unknown``, without decoding the messages: the
    records are read only until the ``drfctl`` metadata (written before any message)."""
    return _read(source, McapContents(_name(source, None)), until_kind=True).kind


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
