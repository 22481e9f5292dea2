"""The journal of an MCAP file's first records: a writer resumed from it in another process
(here, in this one) goes on with the very file, and refuses a file that is not its own."""

import pytest
from mcap.writer import Writer

from drfctl.mcapio import framing
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.journal import JOURNAL_MESSAGES, Journal, JournalMismatchError

SCHEMA = {"title": "A", "type": "object"}


@pytest.fixture(autouse=True)
def _fixed_time(monkeypatch):
    """Attachments carry the time they were written: fixed, so two files compare."""
    monkeypatch.setattr(framing.time, "time_ns", lambda: 1_700_000_000_000_000_000)


def _header(w: McapWriter) -> None:
    w.channel("/a", SCHEMA)
    w.channel("/b", {"title": "B", "type": "object"})
    w.metadata("m", {"x": "1", "y": [1, 2]})
    w.attachment("u.urdf", "application/xml", b"<robot/>" * 1000)
    w.write("/a", 10, {"v": 0})
    w.flush()


def _rest(w: McapWriter) -> None:
    for i in range(350):  # past FLUSH_EVERY: the flushes of the message count carry over
        w.write("/a" if i % 3 else "/b", 20 + i, {"v": i}, sequence=i)
    w.metadata("summary", {"status": "completed"})


class _Elsewhere:
    """The first writer's stand-in for the process that took the file."""

    def finish(self) -> None:
        return None

    def abort(self) -> None:
        return None


def test_a_resumed_writer_writes_the_same_file_as_one_writer(tmp_path):
    with McapWriter(tmp_path / "one.mcap") as w:
        _header(w)
        _rest(w)
    first = McapWriter(tmp_path / "two.mcap")
    _header(first)
    first.flush_file()
    assert first.resumable
    resumed = McapWriter.resume(first.path, first.partial_path, first.journal)
    _rest(resumed)
    resumed.close()
    first.hand_over(_Elsewhere())
    assert not first.resumable and first.journal is None
    first.commit()
    assert (tmp_path / "two.mcap").read_bytes() == (tmp_path / "one.mcap").read_bytes()
    c = read_mcap(tmp_path / "two.mcap")
    assert not c.truncated and c.damage is None and len(c.messages["/a"]) == 1 + 233


def test_a_file_that_is_not_the_journal_s_is_refused_untouched(tmp_path):
    w = McapWriter(tmp_path / "x.mcap")
    _header(w)
    w.flush_file()
    partial = w.partial_path
    data = bytearray(partial.read_bytes())
    for changed in (
        data[:100] + bytes([data[100] ^ 1]) + data[101:],  # one bit
        data + b"\0",  # one byte more than the journal wrote
        data[:-1],  # one less
    ):
        partial.write_bytes(changed)
        with pytest.raises(JournalMismatchError, match=r"first \d+ bytes differ"):
            McapWriter.resume(w.path, partial, w.journal)
        assert partial.read_bytes() == changed
    w.discard()


def test_the_journal_keeps_what_a_reader_finds(tmp_path):
    w = McapWriter(tmp_path / "x.mcap")
    _header(w)
    metadata, attachments = w.journal.embedded()
    w.close()
    w.commit()
    c = read_mcap(tmp_path / "x.mcap")
    assert metadata == c.metadata and attachments == c.attachments


def test_a_journal_past_its_limits_is_dropped(tmp_path):
    w = McapWriter(tmp_path / "x.mcap")
    w.channel("/a", SCHEMA)
    for i in range(JOURNAL_MESSAGES):
        w.write("/a", i, {"v": i})
    assert w.resumable
    w.write("/a", 99, {"v": 99})  # a file that writes its messages here keeps no copy
    assert w.journal is None and not w.resumable
    w.discard()
    small = Journal(limit_bytes=1000)
    assert small.keep(Writer.add_metadata, "m", {"a": "b"})
    assert not small.keep(Writer.add_attachment, 0, 0, "big", "x", bytes(2000))
    assert not small.complete and small.calls == []
    assert not small.keep(Writer.add_metadata, "m", {})


def test_only_a_file_target_has_a_journal(tmp_path):
    import io

    assert McapWriter(io.BytesIO()).journal is None
    w = McapWriter(tmp_path / "x.mcap")
    assert w.resumable
    w.end_journal()
    assert not w.resumable
    w.discard()
