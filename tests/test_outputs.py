"""Outputs are atomic and claimed: partial name, exclusive claim, rename when complete;
write errors are one line naming the path, and leave nothing behind."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

import drfctl.outputs as outputs
import drfctl.runner as runner
from drfctl.cli import main
from drfctl.errors import SolverError
from drfctl.mcapio.framing import read_mcap

RECORDING = Path(__file__).parents[1] / "recordings" / "circle_0.85.mcap"
# a short run: the circle at T = 8 ms (about 330 cycles)
FAST = ["--set", "T=0.008"]


def _err(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.strip()


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _status(path: Path) -> str:
    return read_mcap(path).metadata["summary"]["status"]


def test_a_run_log_is_renamed_into_place_and_no_partial_file_stays(tmp_path, capsys):
    out = tmp_path / "a.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 0
    assert _listing(tmp_path) == ["a.mcap"]
    assert _status(out) == "completed"
    assert not outputs._claims  # every claim settled


def test_a_claimed_name_is_refused_to_a_second_writer(tmp_path, capsys):
    out = tmp_path / "x.mcap"
    outputs.claim(out, force=False)
    try:
        assert out.exists() and out.stat().st_size == 0  # the placeholder
        # another process cannot claim it
        code = (
            "import sys; from pathlib import Path; from drfctl.outputs import claim\n"
            "from drfctl.errors import OutputExistsError\n"
            "try:\n    claim(Path(sys.argv[1]), False)\n"
            "except OutputExistsError as e:\n    print(e); sys.exit(3)\n"
        )
        proc = subprocess.run(
            [sys.executable, "-c", code, str(out)], capture_output=True, text=True
        )
        assert proc.returncode == 3, proc.stderr
        assert proc.stdout.strip() == f"{out}: exists; use --force to overwrite it"
        with pytest.raises(FileExistsError):  # nor an exclusive create of the name
            os.open(out, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    finally:
        outputs.release(out)
    assert not out.exists()  # the placeholder of an unwritten output is removed


def test_two_writers_of_one_name_cannot_both_succeed(tmp_path):
    out = tmp_path / "r.mcap"
    cmd = [sys.executable, "-m", "drfctl.cli", "record", *FAST, "-o", str(out)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)]
    procs.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = [(p.wait(timeout=120), p.communicate()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2]
    loser = next(err for code, (_, err) in results if code == 2)
    assert loser.strip() == f"drfctl: error: {out}: exists; use --force to overwrite it"
    assert _listing(tmp_path) == ["r.mcap"]
    assert read_mcap(out).kind == "rp1_stream"


def test_the_same_file_for_two_outputs_is_refused(tmp_path, capsys):
    a = tmp_path / "a.mcap"
    # refused in one line naming it: as the --out file again, or (a --rerun that does not
    # end in .rrd is a folder) as a folder that is the log
    other = tmp_path / "sub" / ".." / "a.mcap"  # the same file by another spelling
    for rerun in (a, other):
        assert main(["run", *FAST, "--out", str(a), "--rerun", str(rerun)]) == 2
        err = _err(capsys)
        assert err.startswith("drfctl: error: ") and "a.mcap" in err
    assert _listing(tmp_path) == []


def _inject(monkeypatch, cycle: int, exc: BaseException) -> None:
    """The next logged run raises ``exc`` at ``cycle`` (as Ctrl-C or a solver fault)."""
    real = runner.run_stream

    def run_stream(robot, stream, params, method, task_name, on_cycle=None, progress=None):
        def hook(state, cmd):
            on_cycle(state, cmd)
            if state.k == cycle:
                raise exc

        return real(robot, stream, params, method, task_name, hook, progress)

    monkeypatch.setattr(runner, "run_stream", run_stream)


def test_without_force_an_interrupted_log_takes_its_claimed_name(tmp_path, capsys, monkeypatch):
    out = tmp_path / "i.mcap"
    _inject(monkeypatch, 50, KeyboardInterrupt())
    assert main(["run", *FAST, "--out", str(out)]) == 2
    assert _err(capsys) == (
        f"drfctl: error: interrupted; the log {out} is complete and marked interrupted"
    )
    assert _listing(tmp_path) == ["i.mcap"]
    assert _status(out) == "interrupted"


def test_force_keeps_an_interrupted_log_beside_the_completed_one(tmp_path, capsys, monkeypatch):
    out = tmp_path / "c.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 0
    before = out.read_bytes()
    _inject(monkeypatch, 50, KeyboardInterrupt())
    assert main(["run", *FAST, "--out", str(out), "--force"]) == 2
    kept = tmp_path / "c.interrupted.mcap"
    assert _err(capsys) == (
        f"drfctl: error: interrupted; the log {kept} is complete and marked interrupted "
        f"({out} is unchanged)"
    )
    assert out.read_bytes() == before
    assert _listing(tmp_path) == ["c.interrupted.mcap", "c.mcap"]
    assert _status(kept) == "interrupted"
    assert len(read_mcap(kept).messages["/drf/cycle"]) == 51


def test_force_keeps_a_failed_log_beside_the_completed_one(tmp_path, capsys, monkeypatch):
    out = tmp_path / "f.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 0
    before = out.read_bytes()
    _inject(monkeypatch, 40, SolverError(40, "injected"))
    assert main(["run", *FAST, "--out", str(out), "--force"]) == 2
    kept = tmp_path / "f.failed.mcap"
    assert _err(capsys) == (
        f"drfctl: error: QP failed at cycle 40: injected; its log is kept as {kept}, marked "
        f"failed ({out} is unchanged)"
    )
    assert out.read_bytes() == before
    assert _status(kept) == "failed"


def test_force_replaces_a_completed_log_by_a_completed_one(tmp_path, capsys):
    out = tmp_path / "g.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 0
    assert main(["run", *FAST, "--set", "K=0.2", "--out", str(out), "--force"]) == 0
    assert _listing(tmp_path) == ["g.mcap"]
    assert read_mcap(out).metadata["scaling"]["K"] == "0.2"


def _full_disk_after(monkeypatch, n_bytes: int) -> None:
    written = [0]
    real = outputs._write

    def write(f, data):
        if written[0] + len(data) > n_bytes:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written[0] += len(data)
        return real(f, data)

    monkeypatch.setattr(outputs, "_write", write)


@pytest.mark.parametrize(
    "argv",
    [
        ["run", *FAST, "--out"],
        ["record", *FAST, "-o"],
        ["replay", str(RECORDING), "--out"],
    ],
    ids=["run", "record", "replay"],
)
def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch, argv):
    out = tmp_path / "full.mcap"
    _full_disk_after(monkeypatch, 20_000)
    assert main([*argv, str(out)]) == 2
    assert _err(capsys) == f"drfctl: error: {out}: cannot write: No space left on device"
    assert _listing(tmp_path) == []


def test_a_full_disk_with_force_leaves_the_old_file(tmp_path, capsys, monkeypatch):
    out = tmp_path / "old.mcap"
    assert main(["record", *FAST, "-o", str(out)]) == 0
    before = out.read_bytes()
    _full_disk_after(monkeypatch, 10_000)
    assert main(["record", *FAST, "-o", str(out), "--force"]) == 2
    assert _err(capsys) == f"drfctl: error: {out}: cannot write: No space left on device"
    assert out.read_bytes() == before
    assert _listing(tmp_path) == ["old.mcap"]


def test_a_read_only_folder_is_one_line(tmp_path, capsys, monkeypatch):
    # as root, permissions do not stop a write: refuse every open in the folder as a
    # read-only filesystem would
    folder = tmp_path / "ro"
    folder.mkdir()
    real = os.open

    def ro_open(path, flags, *args, **kwargs):
        if str(path).startswith(str(folder)) and flags & (os.O_WRONLY | os.O_RDWR):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", ro_open)
    out = folder / "x.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 2
    assert _err(capsys) == f"drfctl: error: {out}: cannot write: Read-only file system"
    assert main(["record", *FAST, "-o", str(out), "--force"]) == 2
    assert _err(capsys) == f"drfctl: error: {out}: cannot write: Read-only file system"
    assert _listing(folder) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_folder_without_write_permission_is_one_line(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        out = folder / "x.mcap"
        assert main(["record", *FAST, "-o", str(out)]) == 2
        assert _err(capsys) == f"drfctl: error: {out}: cannot write: Permission denied"
    finally:
        folder.chmod(0o755)


def test_a_parent_that_is_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "file.txt").write_text("not a folder")
    out = tmp_path / "file.txt" / "sub" / "x.mcap"
    assert main(["run", *FAST, "--out", str(out)]) == 2
    assert _err(capsys) == (
        f"drfctl: error: {out}: cannot write: {tmp_path / 'file.txt'} is not a folder"
    )
    assert _listing(tmp_path) == ["file.txt"]


def test_a_too_long_name_is_one_line(tmp_path, capsys):
    out = tmp_path / ("x" * 300 + ".mcap")
    assert main(["record", *FAST, "-o", str(out)]) == 2
    assert _err(capsys) == (
        f"drfctl: error: {out}: cannot write: file name too long "
        f"({len(out.name) + len(f'..partial-{os.getpid()}')} bytes with the "
        "partial-file prefix and suffix, the folder allows 255)"
    )
    # a name that fits but leaves no room for the partial file's prefix and suffix
    out = tmp_path / ("y" * 245 + ".mcap")
    assert main(["record", *FAST, "-o", str(out)]) == 2
    assert "file name too long" in _err(capsys)
    assert _listing(tmp_path) == []


def test_rerun_recordings_are_written_under_the_partial_name(tmp_path, capsys, monkeypatch):
    import rerun as rr

    seen = []
    real = rr.RecordingStream.save

    def save(self, path, **kwargs):
        seen.append(Path(path).name)
        return real(self, path, **kwargs)

    monkeypatch.setattr(rr.RecordingStream, "save", save)
    log, rrd = tmp_path / "a.mcap", tmp_path / "a.rrd"
    assert main(["run", *FAST, "--out", str(log), "--rerun", str(rrd)]) == 0
    assert seen == [f".a.rrd.partial-{os.getpid()}"]
    assert _listing(tmp_path) == ["a.mcap", "a.rrd"]
    assert rrd.stat().st_size > 10_000
    assert main(["view", str(log), "--save", str(tmp_path / "v.rrd")]) == 0
    assert _listing(tmp_path) == ["a.mcap", "a.rrd", "v.rrd"]


def test_a_rerun_writer_that_writes_nothing_is_caught(tmp_path, capsys, monkeypatch):
    import rerun as rr

    log = tmp_path / "a.mcap"
    assert main(["run", *FAST, "--out", str(log)]) == 0
    capsys.readouterr()
    monkeypatch.setattr(rr.RecordingStream, "save", lambda self, path, **kw: None)
    out = tmp_path / "v.rrd"
    assert main(["view", str(log), "--save", str(out)]) == 2
    assert _err(capsys) == f"drfctl: error: {out}: cannot write: the Rerun writer left no file"
    assert _listing(tmp_path) == ["a.mcap"]
