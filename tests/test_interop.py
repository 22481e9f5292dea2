"""Interop with Foxglove's TypeScript tools (@mcap/core, @foxglove/schemas + ajv): run when
node and the packages are installed in tests/interop (see check_foxglove.mjs); the README
keeps its last output."""

import calendar
import json
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from drfctl.cli import main

INTEROP = Path(__file__).parent / "interop"
NODE = shutil.which("node")
READY = NODE is not None and (INTEROP / "node_modules" / "@foxglove" / "schemas").is_dir()


@pytest.mark.skipif(not READY, reason="needs node and `npm install` in tests/interop")
def test_foxglove_schemas_validate_every_message_and_log_times_are_the_runs_date(tmp_path):
    log = tmp_path / "run.mcap"
    before = time.time()
    assert main(["run", "--set", "T=0.008", "--out", str(log)]) == 0
    out = subprocess.run(
        [NODE, "check_foxglove.mjs", str(log)],
        cwd=INTEROP,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    report = json.loads(out.stdout)
    assert report["invalid"] == {}
    assert {"/robot_description", "/tf", "/joint_states", "/drf/tool_pose"} <= set(report["counts"])
    first = calendar.timegm(time.strptime(report["first"][:19], "%Y-%m-%dT%H:%M:%S"))
    assert abs(first - before) < 60
