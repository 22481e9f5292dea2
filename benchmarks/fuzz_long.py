"""Long profile of the fuzz harness (tests/fuzz/harness.py): >= 1000 seeded hostile cases.

Every case must be accepted or refused in one line (never an internal error, a traceback,
or a file outside the named outputs). Unlike the suite's fast subset, logs are opened in
full (robot, stream and record rebuilt, as replay/inspect/view do), crafted cycles are put
anywhere in the whole log, option cases include ``run``, and the CLI cases include
``view --save``. Prints cases, accepted, refused and internal errors per kind, the slowest
case, and the first internal errors with their seeds (rerun one: the same --seed).
Usage: python benchmarks/fuzz_long.py [--cases 1200] [--seed 1] [--subprocess 10]
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fuzz"))

import harness

SHARES = {  # of the cases, per kind
    "log_bytes": 0.20,
    "stream_bytes": 0.18,
    "cycle_field": 0.15,
    "setpoint_field": 0.07,
    "override": 0.03,
    "metadata": 0.11,
    "task_profile": 0.06,
    "attachment": 0.04,
    "options": 0.04,
    "override_csv": 0.02,
    "cli_file": 0.07,
    "cli_cycle": 0.03,
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=1200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--subprocess", type=int, default=10, help="CLI cases in a subprocess")
    args = ap.parse_args()
    plan = {k: max(1, round(args.cases * s)) for k, s in SHARES.items()}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        seeds = harness.Seeds.make(Path(tmp))
        tally = harness.run(seeds, plan, args.seed, full=True)
        sub_internal = []
        for j in range(args.subprocess):
            rng = random.Random(f"{args.seed}/sub/{j}")
            try:
                _, outcome = harness.case_cli_file(seeds, rng, True, sub=True)
                tally.add("cli_subprocess", outcome)
            except harness.InternalError as exc:
                sub_internal.append((j, "cli_subprocess", str(exc)))
                tally.cases["cli_subprocess"] += 1
        tally.internal += sub_internal
    elapsed = time.perf_counter() - t0
    print(
        f"fuzz long profile: seed {args.seed}, {sum(tally.cases.values())} cases, {elapsed:.0f} s"
    )
    print(f"| {'kind':<16} | cases | accepted | refused | internal |")
    print(f"|{'-' * 18}|-------|----------|---------|----------|")
    internal_per = {k: sum(1 for _, kk, _ in tally.internal if kk == k) for k in tally.cases}
    for kind in tally.cases:
        print(
            f"| {kind:<16} | {tally.cases[kind]:5d} | {tally.accepted[kind]:8d} | "
            f"{tally.refused[kind]:7d} | {internal_per[kind]:8d} |"
        )
    total = sum(tally.cases.values())
    acc, ref = sum(tally.accepted.values()), sum(tally.refused.values())
    print(f"| {'all':<16} | {total:5d} | {acc:8d} | {ref:7d} | {len(tally.internal):8d} |")
    print(f"slowest case {tally.slowest_s:.2f} s")
    for j, kind, msg in tally.internal[:10]:
        print(f"INTERNAL {kind} #{j}: {msg}")
    sys.exit(1 if tally.internal else 0)


if __name__ == "__main__":
    main()
