"""drfctl sweep: specs (checked, keys named), cases (self-contained), results, report."""

import io
import shutil
import time
from pathlib import Path

import pytest

from drfctl.cli import main
from drfctl.errors import ProfileError
from drfctl.paper import T_BASE, cases
from drfctl.sweep.cases import expand
from drfctl.sweep.report import summary_markdown, write_report
from drfctl.sweep.results import Results, read_rows
from drfctl.sweep.spec import MAX_CASES, load_spec, load_spec_text
from drfctl.sweep.worker import run_case

REPO = Path(__file__).resolve().parent.parent


def spec_of(text: str, folder: Path | None = None):
    return load_spec_text(text, "s.toml", folder)


def test_a_grid_is_the_product_and_a_sample_is_seeded():
    spec = spec_of(
        """
name = "x"
[fixed]
task = "circle"
[[grid]]
method = ["drf", "fb"]
K = [0.1, 1, 10]
[[sample]]
n = 5
seed = 3
Kf = { min = 1, max = 1000, log = true }
Ff = { min = 10, max = 500 }
method = ["drf", "envelope"]
"""
    )
    assert spec.size == 2 * 3 + 5
    todo = expand(spec)
    assert [dict(c.params)["K"] for c in todo[:6]] == [0.1, 1.0, 10.0] * 2
    assert [c.method for c in todo[:6]] == ["drf"] * 3 + ["fb"] * 3
    drawn = [dict(c.params) for c in todo[6:]]
    assert all(1 <= d["Kf"] <= 1000 and isinstance(d["Ff"], int) for d in drawn)
    assert drawn == [dict(c.params) for c in expand(spec)[6:]]  # same seed, same cases
    other = spec_of(spec.text.replace("seed = 3", "seed = 4"))
    assert drawn != [dict(c.params) for c in expand(other)[6:]]
    assert len({c.name for c in todo}) == len({c.key for c in todo}) == 11
    assert [c.name for c in expand(spec, limit=2)] == [todo[0].name, todo[1].name]


def test_a_case_carries_its_files_and_its_key_follows_their_contents(tmp_path):
    rec = tmp_path / "rec"
    rec.mkdir()
    for name in ("circle_1.45.mcap", "pentagon_2.20.mcap"):
        shutil.copy(REPO / "recordings" / name, rec / name)
    text = 'name = "s"\n[[grid]]\nstream = "rec/*.mcap"\nmethod = ["fb"]\n'
    todo = expand(spec_of(text, tmp_path))
    assert [dict(c.params)["stream"] for c in todo] == [
        "rec/circle_1.45.mcap",
        "rec/pentagon_2.20.mcap",
    ]
    assert todo[0].stream.data == (rec / "circle_1.45.mcap").read_bytes()
    assert todo[0].task is None and todo[0].robot is None  # the stream embeds its robot
    drawn = expand(spec_of(text.replace("[[grid]]", "[[sample]]\nn = 6\nseed = 1"), tmp_path))
    assert len(drawn) == 6  # a sample draws one of the glob's files per case
    assert {dict(c.params)["stream"] for c in drawn} <= {
        "rec/circle_1.45.mcap",
        "rec/pentagon_2.20.mcap",
    }
    task = spec_of('name = "s"\n[[grid]]\nmethod = "fb"\n', tmp_path)
    (case,) = expand(task)
    assert b"<robot" in case.urdf.data and "[limits]" in case.robot.text
    assert "moves" in case.task.text and case.scaling.text
    key = todo[1].key
    (rec / "pentagon_2.20.mcap").write_bytes(b"changed")
    assert expand(spec_of(text, tmp_path))[1].key != key


def test_a_recorded_stream_case_runs_as_replay_does():
    from drfctl.replay import replay_stream

    text = 'name = "s"\n[[grid]]\nstream = "recordings/circle_1.45.mcap"\nmethod = "fb"\n'
    (case,) = expand(spec_of(text, REPO))
    row = run_case(case).row
    result, _ = replay_stream(
        REPO / "recordings/circle_1.45.mcap", "fb", None, "paper", [], None, False, []
    )
    m = result.metrics.as_dict()
    assert row["status"] == "ok"
    for k in ("t_real", "e_max_m", "e_mean_rad", "cycles", "peak_acc_ratio", "traversed"):
        assert row[k] == m[k], k
    assert row["t_real_over_t_opt"] == pytest.approx(row["t_real"] / row["t_opt"])
    assert 1.0 <= row["t_real_over_t_opt"] < 2.0


@pytest.mark.parametrize(
    ("body", "where"),
    [
        ("[[grid]]\nKx = [1]", "grid[0].Kx: unknown axis (did you mean 'K'?)"),
        ("[[grid]]\nKf = [1, -1]", "grid[0].Kf: values must be >= 0, got -1"),
        ("[[grid]]\nFf = [1.5]", "grid[0].Ff: values must be whole numbers"),
        ("[[grid]]\nFf = [1000000]", "grid[0].Ff: 1000000 samples is a fly-wheel ring buffer"),
        ('[[grid]]\nmethod = ["dfr"]', "grid[0].method: unknown method 'dfr'"),
        ("[[grid]]\nt_end = [1]\nlambda = [0.5]", "grid[0].lambda: give t_end or lambda"),
        ('[[grid]]\nstream = "../*.mcap"', "grid[0].stream: ../*.mcap: a glob relative"),
        ('[[grid]]\nstream = "none/*.mcap"', "grid[0].stream: none/*.mcap: no file matches"),
        ('[[grid]]\ntask = "../circle.toml"', "grid[0].task: ../circle.toml: outside"),
        ('[[grid]]\nrobot = ["ur7"]', "grid[0].robot: unknown robot 'ur7'"),
        ("[[sample]]\nK = [1]", "sample[0].n: missing"),
        ("[[sample]]\nn = 2\nK = { min = 2, max = 1 }", "sample[0].K.max: must be >= min"),
        ("[[grid]]\nK = [1]\n[report]\nheatmaps = [['K', 'T']]", "report.heatmaps: 'T' is not"),
        ("[fixed]\nK = [1]", "fixed.K: a fixed axis has one value"),
        ("[[grid]]\nT = [1e-6]", "grid[0].T: 1e-06 s is"),
        ("[[grid]]\ngamma_dot_max = [0.5]", "s.toml: grid[0]: gamma_dot_max: must be >= 1"),
        ("", "s.toml: no cases"),
        ("[[grid]\n", "s.toml: malformed TOML"),
    ],
)
def test_a_bad_spec_is_one_line_naming_the_file_and_key(tmp_path, body, where, capsys):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "bad"\n{body}\n')
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"drfctl: error: {path}"), err
    assert where.replace("s.toml", str(path)) in err, err
    assert not (tmp_path / "out").exists()


def test_a_grid_too_large_is_refused_before_anything_runs():
    axis = ", ".join(str(i) for i in range(1, 400))
    with pytest.raises(ProfileError, match=f"grid\\[0\\]: 159201 cases; at most {MAX_CASES}"):
        spec_of(f'name = "big"\n[[grid]]\nK = [{axis}]\nKf = [{axis}]\n')


def test_the_paper_spec_holds_the_paper_cases():
    spec = load_spec("paper")
    todo = expand(spec)
    plans = {"circle": 2.351043434453341, "pentagon": 1.965871741135068}
    ours = {(c.task, c.sweep, c.paper_t_end, c.method) for c in cases(plans)}
    theirs = set()
    for c in todo:
        p = dict(c.params)
        assert p.get("t_base", T_BASE[p["task"]]) == T_BASE[p["task"]]
        assert ("t_base" in p) == (p["sweep"] == "relative")
        theirs.add((p["task"], p["sweep"], p["t_end"], c.method))
    assert ours == theirs and len(todo) == 48


def test_bundled_specs_are_listed_and_shown(capsys):
    assert main(["profiles"]) == 0
    out = capsys.readouterr().out
    assert "sweeps:" in out and "drf-sensitivity" in out
    assert main(["profiles", "show", "drf-sensitivity", "--json"]) == 0
    shown = capsys.readouterr().out
    assert '"kind":"sweep"' in shown.replace(" ", "") and "T-Ff" in shown


def _row(case, status="ok", **figures):
    return {"case": case, "group": "g", "key": case, "status": status, "method": "fb"} | figures


def test_results_are_written_whole_in_case_order_and_read_back(tmp_path):
    res = Results.open(tmp_path, {"a": 0, "b": 1, "c": 2}, resume=False, force=False)
    res.add(_row("c", e_max_m=1e-3, t_ratio=1.2, t_real_over_t_opt=1.5, K=1))
    res.add(_row("a", "failed", error="bad profile"))
    res.add(_row("b", e_max_m=2e-3, t_ratio=1.1, t_real_over_t_opt=1.4, K=0.5))
    res.flush()
    rows = read_rows(tmp_path / "results.parquet")
    assert [r["case"] for r in rows] == ["a", "b", "c"]
    assert rows[0]["error"] == "bad profile" and rows[0]["e_max_m"] is None
    assert rows[2]["K"] == 1.0 and rows[1]["K"] == 0.5
    csv_lines = (tmp_path / "results.csv").read_text().splitlines()
    assert csv_lines[0].startswith("case,group,key,status,error") and len(csv_lines) == 4
    assert not list(tmp_path.glob(".*partial*"))
    with pytest.raises(Exception, match=r"results\.parquet: exists; use --force"):
        Results.open(tmp_path, {}, resume=False, force=False)
    assert Results.open(tmp_path, {}, resume=True, force=False).keys == {"a", "b", "c"}
    (tmp_path / "results.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(Exception, match="not a readable results file"):
        Results.open(tmp_path, {}, resume=True, force=False)


def test_the_report_summarises_and_draws(tmp_path):
    spec = spec_of(
        'name = "r"\n[[grid]]\nmethod = ["fb"]\nK = [0.1, 1]\nKf = [1, 10]\n'
        '[report]\nheatmaps = [["K", "Kf"]]\n'
    )
    rows = [
        _row(
            f"k{k}_{kf}",
            e_max_m=1e-3 * k * kf,
            t_ratio=1 + k,
            t_real_over_t_opt=1.5,
            K=k,
            Kf=kf,
            group="grid0",
        )
        for k in (0.1, 1.0)
        for kf in (1.0, 10.0)
    ] + [_row("broken", "failed", error="no such task", group="grid0")]
    md = summary_markdown(spec, rows)
    assert "| grid0 | fb | 5 | 1 | 1.00e-03 | 1.00e-02 | 1.550 | 1.500 | 1.500 |" in md
    assert "broken: no such task" in md
    files = write_report(spec, rows, tmp_path)
    assert [f.name for f in files] == ["summary.md", "heatmap_K_Kf.png", "emax_vs_t_opt.png"]
    assert all(f.stat().st_size > 1000 for f in files[1:])


def test_engine_options_are_checked_before_the_results_folder_is_made(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('name = "s"\n[[grid]]\nmethod = "fb"\n')
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "-o", str(out), "--address", "auto"]) == 2
    assert capsys.readouterr().err == "drfctl: error: --address: only for --engine ray\n"
    assert main(["sweep", str(spec), "-o", str(out), "--engine", "dask"]) == 2
    assert "--engine: unknown engine 'dask'; engines are local, ray" in capsys.readouterr().err
    assert main(["sweep", str(spec), "-o", str(out), "--resume", "--force"]) == 2
    assert main(["sweep", str(spec), "-o", str(out), "--limit", "0"]) == 2
    assert not out.exists()


def test_a_sweep_cases_log_is_written_after_its_loop_without_a_writer_thread(monkeypatch):
    """A case's log is a memory buffer until the case ends: the worker keeps its cycles for
    after the loop (no writer thread sharing the loop's time), and the log is whole."""
    from drfctl.mcapio import logwriter
    from drfctl.mcapio.cycles import CYCLE_TOPIC
    from drfctl.mcapio.framing import read_mcap

    started = []
    real = logwriter.WriterThread.__init__

    def spy(self, *args, **kwargs):
        started.append(args)
        real(self, *args, **kwargs)

    monkeypatch.setattr(logwriter.WriterThread, "__init__", spy)
    text = 'name = "s"\n[[grid]]\ntask = "circle"\nt_end = 0.85\nmethod = "fb"\nT = 0.008\n'
    (case,) = expand(spec_of(text, REPO))
    outcome = run_case(case, log=True)
    assert outcome.row["status"] == "ok" and started == []
    contents = read_mcap(io.BytesIO(outcome.log))
    assert contents.metadata["summary"]["status"] == "completed"
    assert len(contents.messages[CYCLE_TOPIC]) == outcome.row["cycles"]


def test_a_long_sweep_case_s_log_goes_to_a_forked_writer_past_the_kept_cycles(monkeypatch):
    """Past the cycles a worker keeps, a case's log streams through a forked writer process
    (not the writer thread, which shares the loop's GIL): the child fills its copy of the
    memory buffer and sends it back; the log is whole, and the one written all after the
    loop, message for message."""
    from conftest import log_records

    from drfctl.mcapio import logprocess, logwriter, runlog
    from drfctl.mcapio.cycles import CYCLE_TOPIC
    from drfctl.mcapio.framing import read_mcap

    if not logprocess.available():
        pytest.skip("no writer process may be forked here now")
    threads, forks = [], []
    real_thread, real_fork = logwriter.WriterThread.__init__, logprocess.WriterProcess.__init__

    def thread_spy(self, *args, **kwargs):
        threads.append(args)
        real_thread(self, *args, **kwargs)

    def fork_spy(self, *args, **kwargs):
        forks.append(args)
        real_fork(self, *args, **kwargs)

    monkeypatch.setattr(logwriter.WriterThread, "__init__", thread_spy)
    monkeypatch.setattr(logprocess.WriterProcess, "__init__", fork_spy)
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_000_000_000)  # one log origin
    text = 'name = "s"\n[[grid]]\ntask = "circle"\nt_end = 0.85\nmethod = "fb"\nT = 0.008\n'
    (case,) = expand(spec_of(text, REPO))
    kept = run_case(case, log=True)
    assert forks == [] and threads == []
    monkeypatch.setattr(runlog, "DEFER_CYCLES", 100)  # past the first batch: a writer
    monkeypatch.setattr(runlog, "DEFER_S", 0.0)  # (the loop's first 0.25 s not kept either)
    streamed = run_case(case, log=True)
    assert len(forks) == 1 and threads == []
    contents = read_mcap(io.BytesIO(streamed.log))
    assert contents.metadata["summary"]["status"] == "completed"
    assert len(contents.messages[CYCLE_TOPIC]) == streamed.row["cycles"] == kept.row["cycles"]
    assert log_records(streamed.log) == log_records(kept.log)
