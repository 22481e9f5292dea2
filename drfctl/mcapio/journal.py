"""A journal of an MCAP file's first records, to go on writing the file in another process.

A run log's writer process may be a fresh interpreter rather than a fork of the loop's
(:mod:`drfctl.mcapio.logspawn`: a fork's shared pages cost the loop that writes them). mcap's
``Writer`` keeps its state (schemas, channels, chunk indexes, statistics, the data's CRC)
in its own objects, which another process cannot be given; it can be given the calls that
made that state. A :class:`Journal` keeps every call an
:class:`~drfctl.mcapio.framing.McapWriter` makes on its mcap writer, up to ``limit_bytes``
of data (a run log's header: schemas, metadata, the embedded profiles and URDF, the nominal
path), and :func:`resume_writer` gives them to a new mcap writer in the other process over
the bytes already written: each byte it writes again is compared with the file's (the same
calls give the same bytes), and only once all are equal and the file has no more does it
write on, at the file's end.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from mcap.writer import Writer

from drfctl.outputs import GuardedFile

Call = tuple[Callable[..., Any], tuple[Any, ...]]  # one of mcap Writer's methods, its arguments

JOURNAL_BYTES = 64 << 20  # [bytes] of records' data a journal keeps; past it, none
#: messages a journal keeps (a run log's header has two); past them, none: a file that
#: goes on writing its messages in this process keeps no copy of them
JOURNAL_MESSAGES = 16


class Journal:
    """The calls made on an mcap writer, in order (picklable: mcap's methods by name)."""

    def __init__(
        self, limit_bytes: int = JOURNAL_BYTES, limit_messages: int = JOURNAL_MESSAGES
    ) -> None:
        self.calls: list[Call] = []
        self.size = 0  # [bytes] of data and text kept
        self.messages = 0
        self.limit_bytes = limit_bytes
        self.limit_messages = limit_messages
        self.complete = True  # False once a call was left out (past a limit)

    def keep(self, method: Callable[..., Any], *args: Any) -> bool:
        """Keep ``method(writer, *args)``; False (and nothing kept from then on: the
        journal can begin no file) past either limit."""
        if not self.complete:
            return False
        self.size += sum(len(a) for a in args if isinstance(a, bytes | str)) + 64
        self.messages += method is Writer.add_message
        if self.size > self.limit_bytes or self.messages > self.limit_messages:
            self.complete = False
            self.calls = []
            return False
        self.calls.append((method, args))
        return True

    def replay(self, writer: Writer) -> list[Any]:
        """Make the calls on ``writer``; their results (the ids registered)."""
        return [method(writer, *args) for method, args in self.calls]

    def embedded(self) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
        """The metadata records and attachments (by name) the calls wrote: what a reader
        of the file finds (a run log's inputs are rebuilt from them)."""
        metadata: dict[str, dict[str, str]] = {}
        attachments: dict[str, bytes] = {}
        for method, args in self.calls:
            if method is Writer.add_metadata:
                metadata[args[0]] = dict(args[1])
            elif method is Writer.add_attachment:
                attachments[args[2]] = args[4]
        return metadata, attachments

    def channels(self, results: list[Any]) -> dict[str, int]:
        """The channels' ids by topic, from the replayed calls' ``results``."""
        return {
            args[0]: result
            for (method, args), result in zip(self.calls, results, strict=True)
            if method is Writer.register_channel
        }


class JournalMismatchError(Exception):
    """The journal does not give the bytes of the file it is to go on writing."""


class _Resumed:
    """The stream a resumed mcap writer writes to: while ``checking``, each write is
    compared with the file's next bytes (and not written); then written at its end."""

    def __init__(self, f: IO[bytes], target: Path) -> None:
        self._f = f
        self.target = target
        self.checking = True
        self.offset = 0  # [bytes] compared
        self.equal = True
        self._out: GuardedFile | None = None

    def write(self, data: bytes) -> int:
        if self._out is not None:
            return self._out.write(data)
        if self._f.read(len(data)) != data:
            self.equal = False
        self.offset += len(data)
        return len(data)

    def tell(self) -> int:
        return self._out.tell() if self._out is not None else self.offset

    def flush(self) -> None:
        if self._out is not None:
            self._out.flush()

    def go_on(self) -> None:
        """Every byte compared: write from here on (the file's end)."""
        if not self.equal or self._f.read(1):
            raise JournalMismatchError(f"{self.target}: its first {self.offset} bytes differ")
        self._f.seek(self.offset)
        self._out = GuardedFile(self._f, self.target)

    def close(self) -> None:
        if self._out is not None:
            self._out.close()
        else:
            self._f.close()


def resume_writer(
    file: IO[bytes], target: Path, journal: Journal, make: Callable[[Any], Writer]
) -> tuple[Writer, _Resumed, list[Any]]:
    """A new mcap writer (``make(stream)``, started as the first was) on ``file`` (open for
    reading and writing at 0; ``target`` named in its write errors), given the journal's
    calls: (the writer, its stream, the calls' results). JournalMismatchError if the bytes they
    give are not the file's."""
    stream = _Resumed(file, target)
    writer = make(stream)
    results = journal.replay(writer)
    stream.go_on()
    return writer, stream, results
