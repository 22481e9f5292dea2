"""Fast subset of the fuzz harness (tests/fuzz/harness.py): a few hundred seeded hostile
cases; every one must be accepted or refused in one line, never an internal error, and no
CLI case may leave a file outside its named outputs. The long profile is
``python benchmarks/fuzz_long.py`` (README, Safety)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import harness

SEED = 13


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return harness.Seeds.make(tmp_path_factory.mktemp("fuzz"))


def _check(tally):
    assert not tally.internal, "\n".join(f"{j} {k}: {m}" for j, k, m in tally.internal[:5])


def test_mutated_files_are_read_or_refused_in_one_line(seeds):
    plan = {"log_bytes": 90, "stream_bytes": 90}
    tally = harness.run(seeds, plan, SEED)
    _check(tally)
    assert sum(tally.cases.values()) == 180
    # most byte mutations damage the file; cuts are recovered (accepted)
    assert tally.refused["log_bytes"] > 30 and tally.refused["stream_bytes"] > 30
    assert tally.accepted["log_bytes"] > 0 and tally.accepted["stream_bytes"] > 0


def test_crafted_messages_and_metadata_are_refused_naming_the_field(seeds):
    plan = {"cycle_field": 60, "setpoint_field": 40, "metadata": 50, "task_profile": 40}
    plan |= {"attachment": 20, "override": 20}
    tally = harness.run(seeds, plan, SEED)
    _check(tally)
    assert tally.refused["cycle_field"] > 30 and tally.refused["setpoint_field"] > 20
    assert tally.refused["metadata"] > 10 and tally.refused["task_profile"] > 10
    assert tally.refused["attachment"] > 10 and tally.refused["override"] > 10


def test_cli_in_process_on_mutated_files_and_options(seeds):
    plan = {"cli_file": 14, "options": 12, "cli_cycle": 3, "override_csv": 6}
    tally = harness.run(seeds, plan, SEED)
    _check(tally)
    assert tally.refused["cli_file"] > 0 and tally.refused["options"] > 0


def test_cli_in_a_subprocess_on_mutated_files(seeds):
    for j in range(2):
        rng = harness.random.Random(f"{SEED}/sub/{j}")
        harness.case_cli_file(seeds, rng, False, sub=True)  # raises on an internal error
