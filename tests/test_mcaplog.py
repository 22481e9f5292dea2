import json

import numpy as np
import pytest
from conftest import run_rerun_mcap_check

from drfctl.errors import McapFileError, OutputExistsError
from drfctl.mcapio.cycles import CYCLE_SCHEMA
from drfctl.mcapio.framing import McapWriter, read_mcap, resolve_output


def small_file(path, n=500):
    with McapWriter(path) as w:
        w.channel("/drf/cycle", CYCLE_SCHEMA)
        w.metadata("drfctl", {"kind": "run_log", "t_end": 1.5})
        w.attachment("a.txt", "text/plain", b"hello")
        for k in range(n):
            w.write("/drf/cycle", k * 2_000_000, {"cycle": k, "t": k * 0.002, "q": [0.1] * 6})
    return path


def test_round_trip_of_channel_schema_metadata_attachment(tmp_path):
    c = read_mcap(small_file(tmp_path / "a.mcap"))
    assert not c.truncated
    assert c.profile == "drfctl"
    (channel,) = c.channels.values()
    assert channel.message_encoding == "json"
    schema = c.schemas[channel.schema_id]
    assert schema.encoding == "jsonschema"
    assert json.loads(schema.data)["title"] == "drfctl.Cycle"
    msgs = c.messages["/drf/cycle"]
    assert [m["cycle"] for _, m in msgs] == list(range(500))
    assert [t for t, _ in msgs] == [k * 2_000_000 for k in range(500)]  # ns
    assert c.metadata["drfctl"] == {"kind": "run_log", "t_end": "1.5"}
    assert c.meta_json("drfctl", "t_end") == 1.5
    assert c.attachments["a.txt"] == b"hello"


def test_truncated_file_is_read_up_to_its_last_complete_chunk(tmp_path):
    full = small_file(tmp_path / "a.mcap", n=3000)
    data = full.read_bytes()
    counts = []
    for frac in (0.3, 0.6, 0.9, *np.linspace(0.05, 0.95, 37)):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        c = read_mcap(cut)
        assert c.truncated and c.error
        n = len(c.messages["/drf/cycle"])
        # what is recovered is a prefix of what was written, in order
        assert [m["cycle"] for _, m in c.messages["/drf/cycle"]] == list(range(n))
        counts.append(n)
    assert 0 < counts[0] < counts[1] < counts[2] < 3000
    assert counts[3:] == sorted(counts[3:])  # a longer prefix never recovers less


def test_not_mcap_and_empty_files(tmp_path):
    text = tmp_path / "x.mcap"
    text.write_text("this is not an mcap file at all\n" * 10)
    with pytest.raises(McapFileError, match="not an MCAP file"):
        read_mcap(text)
    empty = tmp_path / "e.mcap"
    empty.write_bytes(b"")
    with pytest.raises(McapFileError, match="empty file"):
        read_mcap(empty)
    with pytest.raises(McapFileError, match="no such file"):
        read_mcap(tmp_path / "missing.mcap")


def test_writer_never_clobbers_without_force(tmp_path):
    path = small_file(tmp_path / "a.mcap")
    with pytest.raises(OutputExistsError, match="use --force"):
        McapWriter(path)
    McapWriter(path, force=True).close()


def test_output_folder_gets_the_default_name(tmp_path):
    assert resolve_output(tmp_path, "n.mcap") == tmp_path / "n.mcap"
    assert resolve_output(str(tmp_path / "new") + "/", "n.mcap") == tmp_path / "new" / "n.mcap"
    assert resolve_output(tmp_path / "f.mcap", "n.mcap") == tmp_path / "f.mcap"


def test_rerun_mcap_check_accepts_our_files(tmp_path):
    out = run_rerun_mcap_check(small_file(tmp_path / "a.mcap"))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "ok" in out.stdout


def test_rerun_mcap_check_rejects_a_truncated_file(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert run_rerun_mcap_check(cut).returncode != 0


# ------------------------------------------------------------------ integrity

import random  # noqa: E402
import struct  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent / "fuzz"))
import mutate  # noqa: E402

from drfctl.errors import McapCorruptError, McapEncodingError, McapMessageError  # noqa: E402


def test_a_bit_flip_in_a_chunk_is_named_by_chunk_and_offset(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    rec = mutate.chunks(data)[3]
    start, end = mutate.chunk_data_span(data, rec)
    located = 0
    for i in range(start, end, 37):
        bad = bytearray(data)
        bad[i] ^= 0x10
        with pytest.raises(McapCorruptError) as info:
            read_mcap(bytes(bad), name="flip.mcap")
        if info.value.chunk is None:  # a bit zstd ignores: the data section's CRC sees it
            assert "the data section's CRC does not match" in str(info.value)
            continue
        located += 1
        assert info.value.chunk == 3 and info.value.offset == rec.offset
        assert str(info.value).startswith(f"flip.mcap: chunk 3 at byte {rec.offset}: ")
        assert "CRC mismatch" in str(info.value) or "does not decompress" in str(info.value)
    assert located >= 0.9 * len(range(start, end, 37))
    # the same bytes read leniently: the chunks before the damage are recovered
    c = read_mcap(bytes(bad), name="flip.mcap", tolerate_damage=True)
    assert isinstance(c.damage, McapCorruptError) and not c.truncated
    n = len(c.messages["/drf/cycle"])
    assert 0 < n < 3000 and [m["cycle"] for _, m in c.messages["/drf/cycle"]] == list(range(n))


def test_a_changed_compression_field_or_size_is_corruption_not_a_crash(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    rec = mutate.chunks(data)[2]
    start, _ = mutate.compression_span(data, rec)
    bad = bytearray(data)
    bad[start] = ord("q")
    with pytest.raises(McapCorruptError, match=r"chunk 2 at byte \d+: unknown compression 'qstd'"):
        read_mcap(bytes(bad))
    # uncompressed size: 2**60 (a huge allocation) and one byte off
    for size in (1 << 60, None):
        bad = bytearray(data)
        pos = rec.offset + 9 + 16
        old = struct.unpack("<Q", bad[pos : pos + 8])[0]
        bad[pos : pos + 8] = struct.pack("<Q", size or old + 1)
        with pytest.raises(McapCorruptError, match="chunk 2 at byte"):
            read_mcap(bytes(bad))


@pytest.mark.parametrize("mutation", ["delete_chunk", "swap_chunks"])
def test_deleted_or_swapped_chunks_are_detected(tmp_path, mutation):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    for seed in range(5):
        bad = mutate.MCAP_MUTATIONS[mutation](data, random.Random(seed))
        with pytest.raises((McapCorruptError, McapMessageError)) as info:
            read_mcap(bad, name="m.mcap")
        assert str(info.value).startswith("m.mcap: ")
        if mutation == "delete_chunk":  # the summary's counts against what was read
            assert "the summary counts" in str(info.value)
        else:  # log times step back
            assert "log time goes back" in str(info.value)


def test_a_swapped_chunk_without_summary_is_caught_by_the_log_times(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    cs = mutate.chunks(data)
    cut = data[: cs[-1].offset + 5]  # truncated: no summary to compare with
    bad = mutate.swap_chunks(cut, random.Random(1))
    with pytest.raises(McapMessageError, match=r"/drf/cycle message .*log time goes back"):
        read_mcap(bad)


def test_the_data_section_crc_catches_a_record_changed_outside_chunks(tmp_path):
    data = small_file(tmp_path / "a.mcap").read_bytes()
    i = data.index(b"hello")  # the attachment's data: its own CRC and the data section's
    bad = data[:i] + b"jello" + data[i + 5 :]
    with pytest.raises(McapCorruptError, match=r"attachment 'a\.txt': CRC mismatch"):
        read_mcap(bad)


def test_one_malformed_message_is_named_not_taken_for_truncation(tmp_path):
    path = tmp_path / "m.mcap"
    with McapWriter(path) as w:
        w.channel("/drf/cycle", CYCLE_SCHEMA)
        for k in range(300):
            data = b'{"cycle": 1' if k == 120 else json.dumps({"cycle": k}).encode()
            w.write_encoded("/drf/cycle", k * 2_000_000, data, sequence=k)
    with pytest.raises(McapMessageError) as info:
        read_mcap(path)
    err = info.value
    assert (err.topic, err.index, err.sequence, err.log_time_ns) == ("/drf/cycle", 120, 120, 240e6)
    assert "/drf/cycle message 120 (sequence 120, log time 0.240000 s): not JSON" in str(err)
    c = read_mcap(path, tolerate_damage=True)  # the rest is read, not dropped
    assert not c.truncated and len(c.messages["/drf/cycle"]) == 299


def test_deep_json_and_other_encodings_on_drfctl_channels_are_refused(tmp_path):
    deep = tmp_path / "deep.mcap"
    with McapWriter(deep) as w:
        w.channel("/rp1/setpoint", {"title": "x"})
        w.write_encoded("/rp1/setpoint", 0, b"[" * 100_000 + b"]" * 100_000)
    with pytest.raises(McapMessageError, match=r"/rp1/setpoint message 0 .*not JSON"):
        read_mcap(deep)
    cdr = tmp_path / "cdr.mcap"
    from mcap.writer import Writer

    with open(cdr, "wb") as buf:
        w = Writer(buf)
        w.start()
        sid = w.register_schema("x", "ros2msg", b"float64 a")
        cid = w.register_channel("/drf/cycle", "cdr", sid)
        foreign = w.register_channel("/camera", "protobuf", sid)
        w.add_message(cid, 0, b"\x00\x01", 0)
        w.add_message(foreign, 0, b"\x00\x01", 0)
        w.finish()
    with pytest.raises(McapEncodingError) as info:
        read_mcap(cdr)
    assert (info.value.topic, info.value.encoding) == ("/drf/cycle", "cdr")
    assert "channel /drf/cycle: message encoding 'cdr'; drfctl reads it as 'json'" in str(
        info.value
    )
    c = read_mcap(cdr, tolerate_damage=True)  # a foreign channel is kept as bytes, unused
    assert c.messages["/camera"] == [(0, b"\x00\x01")]


def test_a_record_length_past_the_end_of_a_complete_file_is_corruption(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    rec = mutate.chunks(data)[1]
    bad = bytearray(data)
    bad[rec.offset + 1 : rec.offset + 9] = struct.pack("<Q", 1 << 40)
    # the file still ends with its footer and magic: not a cut, a corrupt length
    with pytest.raises(McapCorruptError, match=f"at byte {rec.offset}: record .* runs past"):
        read_mcap(bytes(bad))


def test_inspect_reports_the_damage_and_what_was_read(tmp_path, capsys):
    from drfctl.cli import main
    from drfctl.inspection import format_report, inspect_file

    data = small_file(tmp_path / "a.mcap", n=3000).read_bytes()
    rec = mutate.chunks(data)[4]
    start, _ = mutate.compression_span(data, rec)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data[:start] + b"q" + data[start + 1 :])
    report = inspect_file(bad)
    assert report["damage"].startswith(f"{bad}: chunk 4 at byte {rec.offset}: unknown comp")
    assert 0 < report["messages_recovered"] < 3000
    assert "  DAMAGED: " in format_report(report)
    # metadata that fails its check is not shown (nor parsed) in the report
    crafted = tmp_path / "meta.mcap"
    with McapWriter(crafted) as w:
        w.metadata("drfctl", {"kind": "run_log", "command_line": "[" * 5000})
    assert main(["inspect", str(crafted)]) == 0
    assert "drfctl metadata 'command_line': not JSON" in capsys.readouterr().out
    assert main(["inspect", "--json", str(crafted)]) == 0
    assert json.loads(capsys.readouterr().out)["metadata"] == {"drfctl": {}}


def _chunk_record(raw: bytes, compression: str = "zstd") -> bytes:
    import zlib

    import zstandard

    data = zstandard.compress(raw) if compression == "zstd" else raw
    c = compression.encode()
    body = struct.pack("<QQQI", 0, 0, len(raw), zlib.crc32(raw))
    body += struct.pack("<I", len(c)) + c + struct.pack("<Q", len(data)) + data
    return b"\x06" + struct.pack("<Q", len(body)) + body


def test_a_zstd_bomb_and_invalid_records_in_a_chunk_are_refused_before_the_work(tmp_path):
    data = small_file(tmp_path / "a.mcap", n=100).read_bytes()
    first = mutate.chunks(data)[0]
    at = first.offset + first.length  # a chunk inserted after the first
    bomb = data[:at] + _chunk_record(bytes(40 << 20)) + data[at:]
    assert len(bomb) < 100_000
    with pytest.raises(McapCorruptError, match="more than 50 times the file's"):
        read_mcap(bomb)
    zeros = data[:at] + _chunk_record(bytes(1000)) + data[at:]
    with pytest.raises(McapCorruptError, match=r"opcode 0x00 \(invalid\)"):
        read_mcap(zeros)


def test_an_unreadable_file_is_one_line(tmp_path, monkeypatch):
    path = small_file(tmp_path / "a.mcap")

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "open", denied)  # as root, chmod 000 does not deny
    with pytest.raises(McapFileError, match=r"a\.mcap: cannot read: Permission denied$"):
        read_mcap(path)
