"""One reader of run logs: old logs replay exactly, nothing is written to disk to load an
embedded profile, URDF or stream, and inspect prints the figures run printed."""

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from drfctl.cli import main
from drfctl.inspection import inspect_file
from drfctl.mcapio.framing import KIND_RUN, KIND_STREAM, KIND_UNKNOWN, McapWriter, file_kind
from drfctl.mcapio.runlog import open_run_log
from drfctl.replay import rerun_log

OLD_LOG = Path(__file__).parent / "data" / "logs" / "pentagon_T8_old.mcap"
SMALL = ["--task", "pentagon", "--t-end", "3", "--set", "T=0.008"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A simulated run log and a log of a replayed recording (stream.mcap attached)."""
    folder = tmp_path_factory.mktemp("logs")
    rec, run_log, replay_log = folder / "rec.mcap", folder / "run.mcap", folder / "replay.mcap"
    assert main(["record", *SMALL, "-o", str(rec)]) == 0
    assert main(["run", *SMALL, "--method", "fb", "-o", str(run_log), "--json"]) == 0
    assert main(["replay", str(rec), "--method", "fb", "-o", str(replay_log), "--json"]) == 0
    return {"recording": rec, "run": run_log, "replay": replay_log}


def test_a_log_written_before_the_io_split_replays_exactly():
    """It predates exact_qp: its re-run keeps the interior point where it did (LEGACY_VALUES)
    and matches it to round-off (bit for bit on the libraries it was written with)."""
    rep = rerun_log(OLD_LOG)
    assert rep.reproduced, rep.message()
    assert rep.identical or rep.largest["relative"] <= 1e-9
    assert rep.cycles_logged == rep.cycles_rerun == 379


def test_an_old_log_opens_with_the_new_fields_absent():
    run = open_run_log(OLD_LOG)
    assert run.method == "drf" and run.t_end == 3.0 and run.header.task == "pentagon"
    assert run.status == "completed" and run.plane == "yz"
    assert np.all(np.isnan(run.cycles.envelope_cap))  # written by no method back then
    summary = run.contents.metadata["summary"]
    assert run.record.trace.q_final.tolist() == json.loads(summary["q_final"])


@pytest.fixture
def no_temp_files(tmp_path, monkeypatch):
    """TMPDIR at a read-only, empty folder and every tempfile creator raising."""
    tmp = tmp_path / "no-tmp"
    tmp.mkdir()
    tmp.chmod(0o555)
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))

    def refuse(*args, **kwargs):
        raise AssertionError("a temporary file was created")

    for name in (
        "mkstemp",
        "mkdtemp",
        "TemporaryDirectory",
        "NamedTemporaryFile",
        "TemporaryFile",
        "SpooledTemporaryFile",
    ):
        monkeypatch.setattr(tempfile, name, refuse)
    yield tmp
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("kind", ["run", "replay"])
def test_logs_replay_from_a_read_only_folder_without_temporary_files(
    logs, kind, tmp_path, no_temp_files
):
    folder = tmp_path / "read-only"
    folder.mkdir()
    log = folder / logs[kind].name
    shutil.copy(logs[kind], log)
    folder.chmod(0o555)
    before = sorted(os.listdir(folder))
    try:
        rep = rerun_log(log)
        assert rep.identical, rep.first_mismatch
        assert inspect_file(log)["metrics"]["cycles"] == rep.cycles_logged
        from drfctl.viz import load_source

        assert len(load_source(log).t) == rep.cycles_logged
        assert sorted(os.listdir(folder)) == before
    finally:
        folder.chmod(0o755)


def test_a_replay_log_carries_the_recording_it_replayed(logs):
    run = open_run_log(logs["replay"])
    assert run.loaded is not None and run.source.stream_mcap == logs["recording"].read_bytes()
    assert run.header.stream == "rec.mcap"


def test_inspect_prints_the_metrics_run_printed(tmp_path, capsys):
    log = tmp_path / "o.mcap"
    argv = ["run", "--override", "step-0.3", "--t-end", "2.6", "-o", str(log), "--json"]
    assert main(argv) == 0
    ran = json.loads(capsys.readouterr().out)
    assert main(["inspect", str(log), "--json"]) == 0
    inspected = json.loads(capsys.readouterr().out)["metrics"]
    shared = set(ran) & set(inspected)
    assert len(shared) >= 18
    assert {k: inspected[k] for k in shared} == {k: ran[k] for k in shared}


def test_file_kind_reads_only_up_to_the_drfctl_metadata(logs, tmp_path, monkeypatch):
    assert file_kind(logs["run"]) == KIND_RUN
    assert file_kind(logs["recording"]) == KIND_STREAM
    # the head of a log is enough: no message needs to be decoded, or even to be there
    head = tmp_path / "head.mcap"
    head.write_bytes(logs["run"].read_bytes()[:20_000])
    import drfctl.mcapio.framing as framing

    monkeypatch.setattr(framing.json, "loads", lambda *a: pytest.fail("a message was decoded"))
    assert file_kind(head) == KIND_RUN
    foreign = tmp_path / "foreign.mcap"
    with McapWriter(foreign) as w:
        w.channel("/camera", {"title": "x"})
    assert file_kind(foreign) == KIND_UNKNOWN


def test_run_rerun_renders_in_memory(tmp_path, monkeypatch, capsys):
    pytest.importorskip("rerun")
    import drfctl.mcapio.framing as framing

    monkeypatch.setattr(framing, "_read", lambda *a: pytest.fail("an MCAP file was read"))
    rrd = tmp_path / "r.rrd"
    assert main(["run", *SMALL, "--rerun", str(rrd)]) == 0
    assert rrd.stat().st_size > 10_000
