"""Logging overhead: the control loop with and without the run log, in the same process.

Each case runs REPEAT times, alternating (the order turned by one each repeat): no log; the
log kept and written after the loop (a sweep case's way); a run log file's way (the cycles
of the loop's first DEFER_S of wall time kept, then a writer process started afresh: a new
interpreter, which builds its inputs from the log's header and takes the log once ready,
~0.5 s later; a killed run keeps its cycles); the log streamed from the first batch by the
writer process started afresh ("spawn"), by a forked one ("fork", the way where no
interpreter can be started) and by the writer thread (which shares the loop's GIL: the way
where no process may be had); and the log encoded and written inline on the loop every 100
cycles (how drfctl did it first). The long case (100 s of motion, 50001 cycles: a loop of
3.4-4.4 s, of which a writer process started afresh streams all but the first ~8000 cycles,
~0.5 s) shows the writers at work, and the kept case (40 s of motion, 20001 cycles, all kept
for after the loop: a long sweep case's way) what keeping them costs, with the garbage
collector disabled during the run ("no gc") and without; the "from" column says from which
cycle the loop ran with a writer process at work (the median over the runs; the cycles
before were kept for it). A timing hook around the logger measures, per run, the loop time
(from the first cycle's hook call to the last one's) and the stall of every cycle on the
loop thread (the time spent inside the logger's hook); the table prints the medians over the
runs of the loop time, of its ratio to the unlogged loop of the same repeat, the ratio of
the shortest loop to the shortest unlogged one ("min/min": other load only lengthens a loop,
so the shortest of the repeats is the least disturbed), the garbage collector's time within
the loop ("gc", from ``gc.callbacks``), the median cycle (hook call to hook call: less
disturbed by other load than the total), the median and the largest per-cycle stall, and
the stalls' sum (the loop's time inside the logger: what the rest of a slowdown is not).
What the log does after the loop (writing what is still buffered or queued, waiting for its
writer, the summary, closing the file) is shown apart ("after loop"): loop + after loop is
the logged run's whole cost.
Then the unlogged loop (circle drf PARTS_T_END) alone and beside another busy process (no
log at all): one running pure Python (an interpreter loop, as the writer's work is) and one
running numpy (a sort): what a writer on the other core costs the loop without sharing
anything with it. Then the log streamed by the forked writer at the loop's priority and at
WRITER_NICE below it (drfctl's), alone and beside a busy pure-Python process: three
processes on two cores, and who waits. Last, the writer process's hook in parts, without a
log: the cycles kept in batches, each batch packed and pickled as if sent, a forked child
that only sleeps (the loop's pages then shared with it, so that each one the loop writes
first is copied), both, and a new interpreter that reads every packed batch from its pipe
and drops it. And the writer's own work, with no loop: the batches of one run (circle drf
PARTS_T_END, kept packed as a writer gets them) encoded and written to a file REPEAT times,
per cycle, all of it and the part in mcap's writer (its records, chunks and compression).
``--paced`` runs instead the loop paced at real time, as a controller's cycle is (each cycle
waits for its tick of T after its hook; PACED_T_END of motion, so as many seconds of wall
time a run): unlogged, kept for after the loop, a run log file's way and streamed by a forked
writer, alternating; it prints each cycle's busy time (from waking to the end of its hook:
the step, the loop's own work and the logger's hook), its ratios to the unlogged loop's run
by run, and the cycles that ended past their tick.
Usage: python benchmarks/logging_overhead.py [--repeat 5] [--paced]
"""

from __future__ import annotations

import argparse
import gc
import os
import pickle
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drfctl.mcapio import logprocess
from drfctl.mcapio.batchwriter import JOINT_STATES_TOPIC, TF_TOPIC, TOOL_POSE_TOPIC
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC
from drfctl.mcapio.foxglove import (
    FOXGLOVE_POSE_SCHEMA,
    FOXGLOVE_TRANSFORMS_SCHEMA,
    JOINT_STATE_SCHEMA,
)
from drfctl.mcapio.framing import McapWriter
from drfctl.mcapio.logprocess import ItemWriter
from drfctl.mcapio.packing import pack
from drfctl.mcapio.runlog import BATCH, DEFER_CYCLES, DEFER_S, STATUS_COMPLETED, RunLogger
from drfctl.mcapio.source import RunSource
from drfctl.profiles import load_robot, load_scaling, load_task
from drfctl.record import ToolPoses
from drfctl.runner import run_stream
from drfctl.scaling.base import Command, CycleState
from drfctl.stream import SimulatedStream

LONG_T_END = 100.0  # [s] the long case's t_end: 50001 cycles
KEPT_T_END = 40.0  # [s] the kept case's t_end: 20001 cycles, all kept (a sweep case's way)
#: the kept case's modes: those of the garbage collector's share in its cost among them
KEPT_MODES = ("none", "after", "none, no gc", "after, no gc")
PARTS_T_END = 25.5  # [s] the contention and parts cases' t_end: 12751 cycles
MODES = {  # logged, off the loop, cycles and wall time [s] kept, the writer, gc off
    "none": (False, False, 0, 0.0, "thread", False),
    # past DEFER_CYCLES (the 100 s case) a sweep case's log goes to a forked writer
    "after": (True, True, DEFER_CYCLES, 0.0, "fork", False),
    "file": (True, True, 0, DEFER_S, "spawn", False),
    "spawn": (True, True, 0, 0.0, "spawn", False),
    "fork": (True, True, 0, 0.0, "fork", False),
    "thread": (True, True, 0, 0.0, "thread", False),
    "inline": (True, False, 0, 0.0, "thread", False),
    "none, no gc": (False, False, 0, 0.0, "thread", True),
    "after, no gc": (True, True, DEFER_CYCLES, 0.0, "fork", True),
}
#: [s] the paced case's t_end: 10001 cycles, 20 s of wall time a run at T = 2 ms
PACED_T_END = 20.0
PACED_MODES = ("none", "after", "file", "fork")
#: the channels a batch's messages go to
CHANNELS = (
    (CYCLE_TOPIC, CYCLE_SCHEMA),
    (TOOL_POSE_TOPIC, FOXGLOVE_POSE_SCHEMA),
    (TF_TOPIC, FOXGLOVE_TRANSFORMS_SCHEMA),
    (JOINT_STATES_TOPIC, JOINT_STATE_SCHEMA),
)


class GcClock:
    """The time [s] the garbage collector has spent in its passes since it was installed
    (``gc.callbacks``), and their count."""

    def __init__(self) -> None:
        self.spent_s = 0.0
        self.passes = 0
        self._start = 0.0
        gc.callbacks.append(self)

    def __call__(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.spent_s += time.perf_counter() - self._start
            self.passes += 1


GC = GcClock()


class TimedHook:
    """A cycle hook timing the loop around an inner hook (or none), and the garbage
    collector's time within the loop."""

    def __init__(self, inner: RunLogger | None) -> None:
        self.inner = inner
        self.entries: list[float] = []
        self.stalls: list[float] = []
        self.drain_s = 0.0
        self.gc_first_s = self.gc_last_s = 0.0

    def __call__(self, state: CycleState, cmd: Command) -> None:
        t0 = time.perf_counter()
        if not self.entries:
            self.gc_first_s = GC.spent_s
        self.gc_last_s = GC.spent_s
        self.entries.append(t0)
        if self.inner is not None:
            self.inner(state, cmd)
        self.stalls.append(time.perf_counter() - t0)

    def tool_poses(self) -> ToolPoses | None:
        """After the loop: the logger writes what it buffered (and waits for its thread)."""
        t0 = time.perf_counter()
        poses = self.inner.tool_poses() if self.inner is not None else None
        self.drain_s = time.perf_counter() - t0
        return poses

    @property
    def loop_s(self) -> float:
        return self.entries[-1] - self.entries[0]

    @property
    def gc_s(self) -> float:
        """The collector's time [s] within the loop (first to last hook call)."""
        return self.gc_last_s - self.gc_first_s


class PacedHook(TimedHook):
    """A timing hook that paces the loop at real time, as a controller's cycle is: after each
    cycle's hook it sleeps until the next tick (the first cycle's hook call + k T). ``busy``:
    each cycle's time [s] from waking to the end of its hook (the step, the loop's own work
    and the logger's hook; the first cycle's left out); ``overruns``: the cycles that ended
    past their tick."""

    def __init__(self, inner: RunLogger | None, period_s: float) -> None:
        super().__init__(inner)
        self.period_s = period_s
        self.busy: list[float] = []
        self.overruns = 0
        self._woke = 0.0

    def __call__(self, state: CycleState, cmd: Command) -> None:
        super().__call__(state, cmd)
        now = time.perf_counter()
        if len(self.entries) > 1:
            self.busy.append(now - self._woke)
        tick = self.entries[0] + len(self.entries) * self.period_s
        if now < tick:
            time.sleep(tick - now)
        else:
            self.overruns += 1
        self._woke = time.perf_counter()


def one_run(
    robot, task, params, method, t_end, log: Path | None, threaded, defer, defer_s, kind,
    timed=TimedHook,
):  # fmt: skip
    """One run, logged (its writer ``kind``: "spawn", "fork" or "thread") or not (``log``
    None), timed by the hook ``timed`` makes of the logger (or of None, unlogged)."""
    stream = SimulatedStream(robot, task, params, t_end)
    if log is None:
        hook = timed(None)
        run_stream(robot, stream, params, method, task.name, hook)
        return hook, 0.0
    writer = McapWriter(log, force=True)
    source = RunSource.of(robot, task)
    logger = RunLogger(
        writer,
        robot,
        stream,
        params,
        method,
        source,
        [],
        threaded=threaded,
        defer_cycles=defer,
        defer_s=defer_s,
        process=kind != "thread",
        spawn=kind == "spawn",
    )
    hook = timed(logger)
    result = run_stream(robot, stream, params, method, task.name, hook)
    t0 = time.perf_counter()
    logger.finish(STATUS_COMPLETED, result.metrics, q_final=result.trace.q_final)
    writer.commit()
    return hook, hook.drain_s + time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--paced",
        action="store_true",
        help="only the loop paced at real time (4 runs of PACED_T_END [s] of wall time a repeat)",
    )
    args = ap.parse_args()
    robot, params = load_robot("er3a-c60"), load_scaling("paper")
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    if args.paced:
        paced(args.repeat)
        return
    print(
        f"{'case':<20} {'log':<12} {'cycles':>6} {'loop [s]':>9} {'loop/plain':>10} "
        f"{'min/min':>7} {'gc [ms]':>8} "
        f"{'cycle median [us]':>18} "
        f"{'stall median [us]':>18} {'stall max [ms]':>15} {'stalls [ms]':>12} "
        f"{'after loop [ms]':>16} {'from':>6}"
    )
    every = ("none", "after", "file", "spawn", "fork", "thread", "inline")
    cases = [
        ("circle", "drf", 0.85, every),
        ("pentagon", "drf", 1.0, every),
        ("circle", "drf", KEPT_T_END, KEPT_MODES),
        ("circle", "drf", LONG_T_END, every),
    ]
    for task_name, method, t_end, case_modes in cases:
        task = load_task(task_name)
        modes = {m: MODES[m] for m in case_modes}
        loops: dict[str, list[float]] = {m: [] for m in modes}
        medians: dict[str, list[float]] = {m: [] for m in modes}
        maxima: dict[str, list[float]] = {m: [] for m in modes}
        sums: dict[str, list[float]] = {m: [] for m in modes}
        cycle_medians: dict[str, list[float]] = {m: [] for m in modes}
        gcs: dict[str, list[float]] = {m: [] for m in modes}
        finishes: dict[str, list[float]] = {m: [] for m in modes}
        froms: dict[str, list[int]] = {m: [] for m in modes}
        cycles = 0
        with tempfile.TemporaryDirectory() as tmp:
            names = list(modes)
            for i in range(args.repeat):
                # the order turned by one each repeat, so that each mode runs in each place
                # (a run after a logged one was measured slower: its garbage, its writes);
                # and a collection before each run
                for mode in names[i % len(names) :] + names[: i % len(names)]:
                    logged, threaded, defer, defer_s, kind, gc_off = modes[mode]
                    gc.collect()
                    log = Path(tmp) / f"{names.index(mode)}-{i}.mcap" if logged else None
                    if gc_off:
                        gc.disable()
                    try:
                        hook, finish = one_run(
                            robot, task, params, method, t_end, log, threaded, defer, defer_s, kind
                        )
                    finally:
                        gc.enable()
                    if hook.inner is not None and hook.inner.streaming_from is not None:
                        froms[mode].append(hook.inner.streaming_from)
                    cycles = len(hook.entries)
                    loops[mode].append(hook.loop_s)
                    medians[mode].append(statistics.median(hook.stalls))
                    maxima[mode].append(max(hook.stalls))
                    sums[mode].append(sum(hook.stalls))
                    cycle_medians[mode].append(statistics.median(np.diff(hook.entries)))
                    gcs[mode].append(hook.gc_s)
                    finishes[mode].append(finish)
        plain = loops["none"]  # the ratio taken run by run (same repeat), then its median
        for mode in modes:
            loop = statistics.median(loops[mode])
            ratio = statistics.median(a / b for a, b in zip(loops[mode], plain, strict=True))
            print(
                f"{task_name + ' ' + method + ' ' + str(t_end):<20} {mode:<12} {cycles:>6} "
                f"{loop:9.3f} "
                f"{ratio:10.3f} "
                f"{min(loops[mode]) / min(plain):7.3f} {statistics.median(gcs[mode]) * 1e3:8.1f} "
                f"{statistics.median(cycle_medians[mode]) * 1e6:18.1f} "
                f"{statistics.median(medians[mode]) * 1e6:18.1f} "
                f"{max(maxima[mode]) * 1e3:15.2f} {statistics.median(sums[mode]) * 1e3:12.1f} "
                f"{statistics.median(finishes[mode]) * 1e3:16.1f} "
                f"{statistics.median(froms[mode]) if froms[mode] else '-':>6}"
            )
    contention(args.repeat)
    priority(args.repeat)
    decomposition(args.repeat)
    writer_work(args.repeat)


def paced(repeat: int) -> None:
    """The loop paced at real time (a controller's way: each cycle waits for its tick of T),
    unlogged and with the log kept, a run log file's way and streamed by a forked writer,
    alternating (the order turned by one each repeat): the cycles' busy time (waking to the
    end of the hook) and its ratios to the unlogged loop's, run by run."""
    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    period_s = params.T
    busy: dict[str, list[list[float]]] = {m: [] for m in PACED_MODES}
    overruns: dict[str, list[int]] = {m: [] for m in PACED_MODES}
    with tempfile.TemporaryDirectory() as tmp:
        names = list(PACED_MODES)
        for i in range(repeat):
            for mode in names[i % len(names) :] + names[: i % len(names)]:
                logged, threaded, defer, defer_s, kind, _ = MODES[mode]
                gc.collect()
                log = Path(tmp) / f"{mode}-{i}.mcap" if logged else None
                hook, _ = one_run(
                    robot, task, params, "drf", PACED_T_END, log, threaded, defer, defer_s, kind,
                    lambda inner: PacedHook(inner, period_s),
                )  # fmt: skip
                busy[mode].append(hook.busy)
                overruns[mode].append(hook.overruns)
    cycles = len(busy["none"][0]) + 1
    print(
        f"the loop paced at real time (circle drf {PACED_T_END}: {cycles} cycles of "
        f"{period_s * 1e3:g} ms), each cycle's busy time (waking to the end of its hook):"
    )
    print(
        f"{'log':<8} {'median [us]':>11} {'mean [us]':>9} {'p99 [us]':>9} {'max [ms]':>8} "
        f"{'mean/none':>9} {'median/none':>11} {'overruns':>8}"
    )
    plain_means = [statistics.fmean(b) for b in busy["none"]]
    plain_medians = [statistics.median(b) for b in busy["none"]]
    for mode in PACED_MODES:
        runs = busy[mode]
        means = [statistics.fmean(b) for b in runs]
        medians = [statistics.median(b) for b in runs]
        mean_ratio = statistics.median(a / b for a, b in zip(means, plain_means, strict=True))
        median_ratio = statistics.median(a / b for a, b in zip(medians, plain_medians, strict=True))
        p99 = statistics.median(float(np.percentile(b, 99)) for b in runs)
        print(
            f"{mode:<8} {statistics.median(medians) * 1e6:11.1f} "
            f"{statistics.median(means) * 1e6:9.1f} {p99 * 1e6:9.1f} "
            f"{max(max(b) for b in runs) * 1e3:8.2f} {mean_ratio:9.3f} {median_ratio:11.3f} "
            f"{statistics.median(overruns[mode]):8.0f}"
        )


BUSY = {  # a process beside the loop: its code
    "pure Python": "while True: pass",
    "numpy": "import numpy as np\na = np.random.rand(200_000)\nwhile True: a[::-1].sort()",
}


def contention(repeat: int) -> None:
    """The unlogged long loop alone and beside a busy process, alternating."""
    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    loops: dict[str, list[float]] = {"alone": [], **{name: [] for name in BUSY}}
    for _ in range(repeat):
        for name in loops:
            busy = None
            if name in BUSY:
                busy = subprocess.Popen([sys.executable, "-c", BUSY[name]])
                time.sleep(0.3)  # started and spinning
            try:
                gc.collect()
                hook, _ = one_run(
                    robot, task, params, "drf", PARTS_T_END, None, False, 0, 0.0, "thread"
                )
                loops[name].append(hook.loop_s)
            finally:
                if busy is not None:
                    busy.kill()
                    busy.wait()
    print(f"the unlogged loop (circle drf {PARTS_T_END}) beside another busy process:")
    print_loops(loops, "beside", "alone")


def priority(repeat: int) -> None:
    """The loop with its log streamed by the forked writer, its writer at the caller's
    priority and WRITER_NICE below it, alternating, alone and beside a busy pure-Python
    process (three processes on the machine's cores: who waits?)."""
    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    cases = {"none": None, "nice 0": 0, f"nice {logprocess.WRITER_NICE}": logprocess.WRITER_NICE}
    default = logprocess.WRITER_NICE
    with tempfile.TemporaryDirectory() as tmp:
        for beside in ("alone", "pure Python"):
            loops: dict[str, list[float]] = {name: [] for name in cases}
            busy = None
            if beside != "alone":
                busy = subprocess.Popen([sys.executable, "-c", BUSY[beside]])
                time.sleep(0.3)
            try:
                for _ in range(repeat):
                    for name, nice in cases.items():
                        logprocess.WRITER_NICE = default if nice is None else nice
                        log = None if nice is None else Path(tmp) / "x.mcap"
                        gc.collect()
                        hook, _ = one_run(
                            robot, task, params, "drf", PARTS_T_END, log, True, 0, 0.0, "fork"
                        )
                        loops[name].append(hook.loop_s)
            finally:
                logprocess.WRITER_NICE = default
                if busy is not None:
                    busy.kill()
                    busy.wait()
            print(f"the forked writer's priority (circle drf {PARTS_T_END}), {beside}:")
            print_loops(loops, "writer", "none")


#: a new interpreter that reads its pipe and drops what it reads
READER = "import os, sys\nfd = int(sys.argv[1])\nwhile os.read(fd, 1 << 20):\n    pass\n"


class PartHook(TimedHook):
    """What a writer process's hook does, piece by piece, without a log: keep the cycles (a
    batch of BATCH, then dropped), pack and pickle each batch (as it is sent), and start a
    child at the first batch: one forked that only sleeps (so that the loop's pages are
    shared with it, copy on write), or a new interpreter that is sent each batch (packed,
    framed and written to its pipe in one compiled call, as the run logger sends a batch
    to its writer process) and drops it."""

    def __init__(self, pack: bool, child: str | None, dof: int) -> None:
        super().__init__(None)
        self.rows: list = []
        self.pack, self.child, self.dof = pack, child, dof
        self.pid: int | None = None
        self.spawned: subprocess.Popen | None = None
        self.pipe: ItemWriter | None = None

    def _start(self) -> None:
        if self.child == "fork":
            self.pid = os.fork()
            if self.pid == 0:  # pragma: no cover - the child
                time.sleep(600)
                os._exit(0)
        else:
            read, write = os.pipe()
            self.spawned = subprocess.Popen(
                [sys.executable, "-c", READER, str(read)], pass_fds=(read,)
            )
            os.close(read)
            self.pipe = ItemWriter(write, 64 << 20)

    def __call__(self, state: CycleState, cmd: Command) -> None:
        t0 = time.perf_counter()
        self.entries.append(t0)
        if self.child and self.pid is None and self.spawned is None and len(self.entries) == BATCH:
            self._start()
        self.rows.append((state, cmd, None))
        if len(self.rows) >= BATCH:
            if self.pipe is not None:  # as the logger sends a batch: in one compiled call
                if not self.pipe.send_cycles(self.rows, self.dof):
                    self.pipe.send(pack(self.rows, self.dof))
            elif self.pack:
                pickle.dumps(pack(self.rows, self.dof), protocol=pickle.HIGHEST_PROTOCOL)
            self.rows = []
        self.stalls.append(time.perf_counter() - t0)

    def end(self) -> None:
        if self.pid:
            os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
        if self.pipe is not None:
            self.pipe.flush()
            self.pipe.close()
        if self.spawned is not None:
            self.spawned.wait()


def decomposition(repeat: int) -> None:
    """The loop with the parts of a writer process's hook, alternating: where its cost
    comes from (a run log file streams this way once its first DEFER_S are kept)."""
    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    parts = {  # pack, child
        "none": None,
        "keep": (False, None),
        "pack": (True, None),
        "fork": (False, "fork"),
        "pack+fork": (True, "fork"),
        "pack+spawn": (True, "spawn"),
    }
    loops: dict[str, list[float]] = {name: [] for name in parts}
    names = list(parts)
    for i in range(repeat):
        for name in names[i % len(names) :] + names[: i % len(names)]:
            gc.collect()
            if parts[name] is None:
                hook, _ = one_run(
                    robot, task, params, "drf", PARTS_T_END, None, False, 0, 0.0, "thread"
                )
            else:
                hook = PartHook(*parts[name], robot.dof)
                stream = SimulatedStream(robot, task, params, PARTS_T_END)
                try:
                    run_stream(robot, stream, params, "drf", task.name, hook)
                finally:
                    hook.end()
            loops[name].append(hook.loop_s)
    print(f"the writer process's hook in parts, no log (circle drf {PARTS_T_END}):")
    print_loops(loops, "hook", "none")


class KeptBatches(RunLogger):
    """A run logger that keeps every cycle for after the loop and hands its packed batches
    (a writer's items) to ``out`` instead of writing them."""

    def __init__(self, out: list, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.out = out

    def tool_poses(self) -> ToolPoses | None:
        self._hand_over()
        self.out.extend(self._deferred)
        self._deferred = []
        return None


class HeldMessages(McapWriter):
    """An McapWriter that holds each encoded message instead of writing it: the writer's
    own work (messages built and encoded) apart from mcap's (records, chunks, compression)."""

    def __init__(self, target: Path) -> None:
        super().__init__(target, force=True)
        self.held: list[tuple[str, int, bytes, int]] = []

    def write_encoded(self, topic: str, t_ns: int, data: bytes, sequence: int = 0) -> None:
        self.held.append((topic, t_ns, data, sequence))

    def flush(self) -> None:
        return None


def writer_work(repeat: int) -> None:
    """The writer's work per cycle [us]: a run's batches encoded and written, no loop; and
    its two parts, the messages built and encoded (held, not written) and the same messages
    written by mcap's writer."""
    from drfctl.mcapio.batchwriter import BatchWriter

    robot, params, task = load_robot("er3a-c60"), load_scaling("paper"), load_task("circle")
    batches: list = []
    totals: list[float] = []
    ours: list[float] = []
    theirs: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        stream = SimulatedStream(robot, task, params, PARTS_T_END)
        writer = McapWriter(Path(tmp) / "kept.mcap", force=True)
        source = RunSource.of(robot, task)
        logger = KeptBatches(
            batches, writer, robot, stream, params, "drf", source, [], defer_cycles=10**9
        )
        run_stream(robot, stream, params, "drf", task.name, logger)
        cycles = sum(len(b) for b in batches)
        for i in range(repeat):
            for held in (False, True):
                path = Path(tmp) / f"w{i}{held}.mcap"
                out = HeldMessages(path) if held else McapWriter(path, force=True)
                for topic, schema in CHANNELS:
                    out.channel(topic, schema)
                encoder = BatchWriter(out, robot, stream, params, 0)
                gc.collect()
                t0 = time.perf_counter()
                for batch in batches:
                    encoder.write_item(batch)
                (ours if held else totals).append(time.perf_counter() - t0)
                if held:
                    messages, out.held = out.held, []
                    t0 = time.perf_counter()
                    for message in messages:
                        McapWriter.write_encoded(out, *message)
                    McapWriter.flush(out)
                    theirs.append(time.perf_counter() - t0)
                out.close()
    print(
        f"the writer's work, no loop (circle drf {PARTS_T_END}: {cycles} cycles, "
        f"{len(batches)} batches), per cycle:"
    )
    print(f"{'all [us]':>9} {'messages [us]':>14} {'mcap [us]':>10}")
    print(
        f"{statistics.median(totals) / cycles * 1e6:9.1f} "
        f"{statistics.median(ours) / cycles * 1e6:14.1f} "
        f"{statistics.median(theirs) / cycles * 1e6:10.1f}"
    )


def print_loops(loops: dict[str, list[float]], label: str, base: str) -> None:
    """A table of the loops' median times [s] and their ratios to ``base``'s (run by run)."""
    print(f"{label:<12} {'loop [s]':>9} {'loop/' + base:>10}")
    for name, times in loops.items():
        ratio = statistics.median(a / b for a, b in zip(times, loops[base], strict=True))
        print(f"{name:<12} {statistics.median(times):9.3f} {ratio:10.3f}")


if __name__ == "__main__":
    main()
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
