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
