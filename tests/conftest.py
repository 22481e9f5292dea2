"""Shared fixtures: the bundled robot and tasks, loaded once per test session."""

from __future__ import annotations

import atexit
import io
import os
import shutil
import tempfile

import numpy as np
import pytest

# the disk cache (drfctl.cache) of the session in a folder of its own, shared with the
# commands its tests start, never the user's; tests/test_cache.py sets its own per test
os.environ["DRFCTL_CACHE_DIR"] = _SESSION_CACHE = tempfile.mkdtemp(prefix="drfctl-test-cache-")
atexit.register(shutil.rmtree, _SESSION_CACHE, ignore_errors=True)

from drfctl.path import CartesianPath  # noqa: E402  (after the cache's folder is set)
from drfctl.profiles import load_robot, load_scaling, load_task  # noqa: E402


@pytest.fixture(scope="session")
def robot():
    return load_robot("er3a-c60")


@pytest.fixture(scope="session")
def panda():
    """The second bundled robot: 7 joints, URDF from the example-robot-data wheel, jerk limits."""
    return load_robot("panda")


@pytest.fixture(scope="session")
def panda_circle():
    return load_task("panda-circle")


@pytest.fixture(scope="session")
def params():
    return load_scaling("paper")


@pytest.fixture(scope="session")
def circle():
    return load_task("circle")


@pytest.fixture(scope="session")
def pentagon():
    return load_task("pentagon")


@pytest.fixture(scope="session")
def circle_path(circle):
    return CartesianPath.from_task(circle)


@pytest.fixture
def another_thread():
    """A thread waiting for the test's whole length (as numpy's BLAS threads do: a signal
    sent to the process may be handed to it), joined at the end (a thread left running
    makes the next test's fork unavailable)."""
    import threading

    done = threading.Event()
    waiting = threading.Thread(target=done.wait, daemon=True)
    waiting.start()
    yield waiting
    done.set()
    waiting.join()


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def rerun_cli() -> str | None:
    """The `rerun` CLI of this environment (installed with rerun-sdk), else from PATH."""
    import shutil
    import sys
    from pathlib import Path

    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else shutil.which("rerun")


def run_rerun_mcap_check(path) -> subprocess.CompletedProcess[str]:  # noqa: F821
    import os
    import subprocess

    cli = rerun_cli()
    if cli is None:
        pytest.skip("rerun CLI not installed (pip install rerun-sdk)")
    env = {"RERUN_ANALYTICS": "0", "PATH": os.environ.get("PATH", ""), "HOME": str(path.parent)}
    return subprocess.run(
        [cli, "mcap", "check", str(path)], capture_output=True, text=True, env=env, timeout=120
    )


def rewrite_cycles(contents, out, change):
    """A copy at ``out`` of a read run log (``read_mcap`` contents): the same metadata and
    attachments, each cycle message m of index i written as ``change(i, m)``."""
    from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC
    from drfctl.mcapio.framing import McapWriter

    with McapWriter(out) as w:
        w.channel(CYCLE_TOPIC, CYCLE_SCHEMA)
        for name, values in contents.metadata.items():
            w.metadata(name, values)
        for name, data in contents.attachments.items():
            w.attachment(name, "application/octet-stream", data)
        for i, (t, m) in enumerate(contents.messages[CYCLE_TOPIC]):
            w.write(CYCLE_TOPIC, t, change(i, m))
    return out


def random_box_qp(rng, n=7):
    """A random strictly convex box QP like the cycle's: some bounds active, some not."""
    from drfctl.scaling.qp import QPProblem

    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    c = rng.normal(size=n) * 3.0
    x_l = -rng.uniform(0.1, 1.0, n)
    x_u = rng.uniform(0.1, 1.0, n)
    return QPProblem(P, c, x_l, x_u, np.zeros((6, n)), np.zeros(6), {}, {}, 1.0, x_u[-1])


def log_records(data: bytes) -> list:
    """An MCAP file's messages (channel, log time, sequence, data) and metadata records in
    file order, the wall-clock QP times left out (they differ run to run): two ways of
    writing one run's log compare equal on these."""
    import json

    from mcap.records import Message, Metadata
    from mcap.stream_reader import StreamReader

    out = []
    for rec in StreamReader(io.BytesIO(data)).records:
        if isinstance(rec, Message):
            payload = rec.data
            if b'"solve_time_us"' in payload:
                payload = json.loads(payload)
                payload.pop("solve_time_us")
            out.append((rec.channel_id, rec.log_time, rec.sequence, payload))
        elif isinstance(rec, Metadata):
            values = {k: v for k, v in rec.metadata.items() if k != "qp_solve_us_median"}
            out.append((rec.name, values))
    return out


def log_a_run(robot, task, params, writer, **options):
    """Run ``task`` with DRF at t_end 0.85 s logged into ``writer`` by a RunLogger given
    ``options`` (its origin fixed, so two logs of one run compare), and finish the log;
    the run's result and the logger (the writer is left to close)."""
    from drfctl.mcapio.runlog import STATUS_COMPLETED, RunLogger
    from drfctl.mcapio.source import RunSource
    from drfctl.runner import run_stream
    from drfctl.stream import SimulatedStream

    stream = SimulatedStream(robot, task, params, 0.85)
    source = RunSource.of(robot, task)
    logger = RunLogger(
        writer, robot, stream, params, "drf", source, ["x"], origin_ns=1_700_000_000_000_000_000,
        **options,
    )  # fmt: skip
    result = run_stream(robot, stream, params, "drf", task.name, logger)
    logger.finish(STATUS_COMPLETED, result.metrics, q_final=result.trace.q_final)
    return result, logger


@pytest.fixture
def sent_packed(monkeypatch):
    """What each streamed batch handed to a writer process in one compiled call gave:
    (taken, rows left in the loop's list)."""
    from drfctl.mcapio import logprocess

    sent: list[tuple[bool, int]] = []
    real = logprocess.ChildWriter.submit_rows

    def spy(self, rows, n):
        taken = real(self, rows, n)
        sent.append((taken, len(rows)))
        return taken

    monkeypatch.setattr(logprocess.ChildWriter, "submit_rows", spy)
    return sent
