"""The fuzz harness: seeded hostile cases against drfctl's readers, loaders and CLI.

Each case is built from a seed (``random.Random(seed)``) and run once; its outcome is
``accepted`` (worked), ``refused`` (a :class:`~drfctl.errors.DrfctlError` of one line, or
exit code 2 with one ``drfctl: error:`` line on stderr) or ``internal`` (anything else: an
exception that is not drfctl's, a traceback, ``internal error``, a multi-line error, a
file written outside the named output). ``tests/fuzz/test_fuzz.py`` runs a fast subset;
``benchmarks/fuzz_long.py`` the long profile.

Kinds of case (see :data:`KINDS`): byte mutations of a run log and of a stream recording
(read, then loaded as replay/inspect load them), crafted JSON values in cycle and setpoint
messages and in metadata records, mutated task profiles, mutated command-line values, and
the CLI itself on mutated files (in-process through :func:`drfctl.cli.main`, or in a
subprocess).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import random
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mutate

from drfctl.errors import DrfctlError
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC, FIELDS, parse_cycles
from drfctl.mcapio.framing import McapWriter, read_mcap
from drfctl.mcapio.recording import (
    OVERRIDE_SCHEMA,
    OVERRIDE_TOPIC,
    SETPOINT_SCHEMA,
    SETPOINT_TOPIC,
    load_stream,
)
from drfctl.mcapio.runlog import open_run_log

ACCEPTED, REFUSED, INTERNAL = "accepted", "refused", "internal"
REPO = Path(__file__).resolve().parents[2]


class InternalError(AssertionError):
    """A case that ended in neither a result nor a one-line refusal."""


@dataclass
class Seeds:
    """The files the cases mutate: a run log and a stream recording (bytes), a task
    profile's text; ``folder``: where they are (and the CLI cases run)."""

    folder: Path
    log: bytes
    stream: bytes
    task_toml: str
    _read: dict = field(default_factory=dict)

    def contents(self, data: bytes) -> Any:
        """The seed file ``data`` read (once), its messages also encoded (``encoded``)."""
        if id(data) not in self._read:
            c = read_mcap(data)
            c.encoded = {k: [json.dumps(m).encode() for _, m in v] for k, v in c.messages.items()}
            self._read[id(data)] = c
        return self._read[id(data)]

    @classmethod
    def make(cls, folder: Path) -> Seeds:
        """A short pentagon run log and stream (T = 8 ms), written by this drfctl."""
        folder.mkdir(parents=True, exist_ok=True)
        log, stream = folder / "seed_log.mcap", folder / "seed_stream.mcap"
        common = ["--task", "pentagon", "--set", "T=0.008", "--force"]
        for argv in (["run", *common, "-o", str(log)], ["record", *common, "-o", str(stream)]):
            code, _, err = cli(argv, folder)
            if code != 0:
                raise RuntimeError(f"seed {argv}: {err}")
        task = (REPO / "profiles" / "tasks" / "pentagon.toml").read_text()
        return cls(folder, log.read_bytes(), stream.read_bytes(), task)


def cli(argv: list[str], cwd: Path) -> tuple[int, str, str]:
    """``drfctl ARGV`` in-process in ``cwd``: exit code, stdout, stderr."""
    from drfctl.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = Path.cwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        os.chdir(old)
    return code, out.getvalue(), err.getvalue()


def subprocess_cli(argv: list[str], cwd: Path) -> tuple[int, str, str]:
    """``drfctl ARGV`` in a new Python process."""
    env = os.environ | {"RERUN_ANALYTICS": "0"}
    p = subprocess.run(
        [sys.executable, "-m", "drfctl.cli", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    return p.returncode, p.stdout, p.stderr


def judge_cli(code: int, err: str, what: str) -> str:
    """accepted / refused from an exit code and stderr; InternalError otherwise. ``replay``
    of a run log exits 1 when the log is not reproduced (said on stdout): accepted."""
    lines = [ln for ln in err.splitlines() if not ln.startswith("drfctl: warning:")]
    bad = "Traceback" in err or "internal error" in err
    if (code == 0 or (code == 1 and what.startswith("replay") and not lines)) and not bad:
        return ACCEPTED
    if code == 2 and len(lines) == 1 and lines[0].startswith("drfctl: error: ") and not bad:
        return REFUSED
    raise InternalError(f"{what}: exit {code}, stderr {err[-600:]!r}")


def judge_call(fn: Callable[[], Any], what: str, name: str | None = None) -> str:
    """accepted / refused from a library call; InternalError for any other exception, or
    a refusal that is not one line or does not name the file ``name``."""
    try:
        fn()
    except DrfctlError as exc:
        text = str(exc)
        if not text or "\n" in text or (name is not None and name not in text):
            raise InternalError(f"{what}: refusal not one line naming {name}: {text!r}") from exc
        return REFUSED
    except Exception as exc:
        raise InternalError(f"{what}: {type(exc).__name__}: {exc}") from exc
    return ACCEPTED


# ------------------------------------------------------------------ the cases


def _load_log(data: bytes, name: str, full: bool) -> None:
    """What replay/inspect/view do with a run log: read it, check and parse its cycles
    (``full``: rebuild the whole run, robot, stream and record, as open_run_log does)."""
    if full:
        open_run_log(data, read_mcap(data, name))
        return
    contents = read_mcap(data, name)
    parse_cycles(name, [m for _, m in contents.messages.get(CYCLE_TOPIC, [])])


def case_log_bytes(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    kind = rng.choice(list(mutate.MCAP_MUTATIONS))
    data = mutate.MCAP_MUTATIONS[kind](seeds.log, rng)
    return kind, judge_call(lambda: _load_log(data, "fuzz.mcap", full), kind, "fuzz.mcap")


def case_stream_bytes(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    kind = rng.choice(list(mutate.MCAP_MUTATIONS))
    data = mutate.MCAP_MUTATIONS[kind](seeds.stream, rng)
    return kind, judge_call(lambda: load_stream(data, name="fuzz.mcap"), kind, "fuzz.mcap")


def _rewrite(
    contents: Any, topic: str, schema: dict, edits: dict[int, Any], n: int | None = None
) -> bytes:
    """The file of ``contents`` written again with the first ``n`` messages of ``topic``
    (all if None), message i replaced by ``edits[i]`` (a JSON value, or raw bytes)."""
    buf = io.BytesIO()
    with McapWriter(buf) as w:
        w.channel(topic, schema)
        for name, values in contents.metadata.items():
            w.metadata(name, values)
        for name, data in contents.attachments.items():
            w.attachment(name, "application/octet-stream", data)
        encoded = contents.encoded[topic]
        for i, (t, _) in enumerate(contents.messages[topic][:n]):
            m = edits.get(i, encoded[i])
            w.write_encoded(topic, t, m if isinstance(m, bytes) else json.dumps(m).encode())
        w.close()
    return buf.getvalue()


DEEP = "__deep__"  # a crafted value written as raw JSON nested 1020 deep (orjson: 1024)


def _crafted(rng: random.Random) -> Any:
    r = rng.random()
    if r < 0.05:
        return json.loads(mutate.deep_json(rng.choice([50, 900])))  # json.dumps: < 1000 deep
    if r < 0.12:
        return DEEP
    return rng.choice(mutate.CRAFTED_VALUES)


def _encode(msg: Any) -> bytes:
    """A message as JSON, the :data:`DEEP` marker made a value nested 1020 deep."""
    text = json.dumps(msg)
    return text.replace(f'"{DEEP}"', mutate.deep_json(1020)).encode()


def case_cycle_field(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    contents = seeds.contents(seeds.log)
    n = 60 if not full else len(contents.messages[CYCLE_TOPIC])  # fast: a 60-cycle prefix
    i, f = rng.randrange(n), rng.choice(FIELDS)
    value = _crafted(rng)
    msg = dict(contents.messages[CYCLE_TOPIC][i][1])
    if rng.random() < 0.15:
        msg.pop(f.key, None)
    else:
        msg[f.key] = value
    data = _rewrite(contents, CYCLE_TOPIC, CYCLE_SCHEMA, {i: _encode(msg)}, n)
    what = f"cycle {i} {f.key}={value!r}"[:80]
    return f"cycle.{f.key}", judge_call(lambda: _load_log(data, "f.mcap", full), what, "f.mcap")


SETPOINT_KEYS = ("sample", "gamma", "position", "quaternion", "q")


def case_setpoint_field(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    contents = seeds.contents(seeds.stream)
    n = len(contents.messages[SETPOINT_TOPIC])
    i, key, value = rng.randrange(n), rng.choice(SETPOINT_KEYS), _crafted(rng)
    msg: Any = dict(contents.messages[SETPOINT_TOPIC][i][1])
    r = rng.random()
    if r < 0.1:
        msg = rng.choice([[], "x", 3, None, b"\xff{not json", b"[" * 5000])
    else:
        msg[key] = value
    msg = _encode(msg) if not isinstance(msg, bytes) else msg
    data = _rewrite(contents, SETPOINT_TOPIC, SETPOINT_SCHEMA, {i: msg})
    what = f"setpoint {i} {key}={value!r}"[:80]
    return f"setpoint.{key}", judge_call(lambda: load_stream(data, name="s.mcap"), what, "s.mcap")


def case_override(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    """A stream with an ``/rp1/override`` channel of crafted messages, loaded and inspected."""
    contents = seeds.contents(seeds.stream)
    rows: list[Any] = [{"t": 0.2, "value": 0.5}, {"t": 0.4, "value": 1.0}]
    i = rng.randrange(2)
    if rng.random() < 0.2:
        rows[i] = rng.choice([[], "x", None, 3])
    else:
        rows[i][rng.choice(["t", "value"])] = _crafted(rng)
    buf = io.BytesIO()
    with McapWriter(buf) as w:
        w.channel(SETPOINT_TOPIC, SETPOINT_SCHEMA)
        w.channel(OVERRIDE_TOPIC, OVERRIDE_SCHEMA)
        for name, values in contents.metadata.items():
            w.metadata(name, values)
        for name, blob in contents.attachments.items():
            w.attachment(name, "application/octet-stream", blob)
        for j, (t, _) in enumerate(contents.messages[SETPOINT_TOPIC]):
            w.write_encoded(SETPOINT_TOPIC, t, contents.encoded[SETPOINT_TOPIC][j])
        for k, row in enumerate(rows):
            w.write_encoded(OVERRIDE_TOPIC, k * 200_000_000, _encode(row))
        w.close()
    data = buf.getvalue()
    if full:  # inspect (text and --json) shows the override points too
        folder = seeds.folder / f"ov_{time.perf_counter_ns()}"
        folder.mkdir()
        (folder / "ov.mcap").write_bytes(data)
        for argv in (["inspect", "ov.mcap"], ["inspect", "--json", "ov.mcap"]):
            code, _, err = cli(argv, folder)
            judge_cli(code, err, " ".join(argv))
    return "override", judge_call(lambda: load_stream(data, name="o.mcap"), "override", "o.mcap")


METADATA_VALUES = [
    "",
    "nan",
    "inf",
    "-1",
    "1e309",
    "0",
    "abc",
    "[",
    "[" * 5000 + "]" * 5000,
    "{}",
    "[1, 2]",
    '["a", 1]',
    "null",
    "1" * 5000,
    "\x00",
    "bogus-method",
    "[[0, 1], [1, 0.5]]",
    "[[0, 2]]",
]


def case_metadata(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    source = seeds.log if rng.random() < 0.6 else seeds.stream
    contents = copy.copy(seeds.contents(source))  # the messages shared, metadata copied
    contents.metadata = dict(contents.metadata)
    record = rng.choice(sorted(contents.metadata))
    values = dict(contents.metadata[record])
    key = rng.choice([*sorted(values), "points", "sample_period", "toml"])
    if rng.random() < 0.15:
        values.pop(key, None)
    else:
        values[key] = rng.choice(METADATA_VALUES)
    if record == "drfctl" and rng.random() < 0.2:
        values = {"kind": values.get("kind", "run_log")}  # most keys missing
    contents.metadata[record] = values
    if record == "drfctl" and "speed_override" not in contents.metadata and rng.random() < 0.3:
        contents.metadata["speed_override"] = {"name": "x", "points": rng.choice(METADATA_VALUES)}
    topic = CYCLE_TOPIC if source is seeds.log else SETPOINT_TOPIC
    schema = CYCLE_SCHEMA if source is seeds.log else SETPOINT_SCHEMA
    data = _rewrite(contents, topic, schema, {}, None if full else 60)
    what = f"metadata {record}.{key}"

    def load() -> None:
        if source is seeds.log:
            _load_log(data, "m.mcap", full)
        else:
            load_stream(data, name="m.mcap")

    return f"metadata.{record}", judge_call(load, what, "m.mcap")


TASK_VALUES = [
    "1e-300",
    "0",
    "-1",
    "inf",
    "nan",
    "1e309",
    '"x"',
    "[]",
    "[0.5, 0.0]",
    "[1e9, 0, 0, 0, 0, 0]",
    "true",
    "{a = 1}",
    "[" * 600 + "]" * 600,
    '"../../../tmp/x"',
    "99999999999999999999999",
]


def case_task_profile(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    from drfctl.profiles import load_task_text

    text = mutate_toml(seeds.task_toml, rng)
    return "task", judge_call(lambda: load_task_text(text, "t.toml"), "task", "t.toml")


def mutate_toml(toml: str, rng: random.Random) -> str:
    """One assignment of a profile's TOML changed to a hostile value, deleted, or broken."""
    lines = toml.splitlines()
    assign = [i for i, ln in enumerate(lines) if "=" in ln and not ln.startswith("#")]
    i = rng.choice(assign)
    key = lines[i].split("=", 1)[0]
    r = rng.random()
    if r < 0.7:
        lines[i] = f"{key}= {rng.choice(TASK_VALUES)}"
    elif r < 0.8:
        del lines[i]
    elif r < 0.9:
        lines.insert(i, "[[moves]]\ntype = 'arc'\nto = 'X1'")
    else:
        lines[i] = lines[i].encode().decode("latin-1") + "\udcff"
    return "\n".join(lines)


URDF_BOMB = (
    b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
    b'<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">'
    b'<!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]><robot name="&d;"/>'
)


def _urdf_mutation(urdf: bytes, rng: random.Random) -> bytes:
    r = rng.randrange(7)
    if r == 0:
        return urdf[: rng.randrange(len(urdf))]
    if r == 1:
        return URDF_BOMB
    if r == 2:
        return b"<robot>" + b"<a>" * 50_000 + b"</a>" * 50_000 + b"</robot>"
    if r == 3:  # a limit or an origin made absurd
        key = rng.choice([b'velocity="', b'lower="', b'upper="', b'xyz="', b'effort="'])
        return urdf.replace(key, key + rng.choice([b"nan", b"1e999", b"-", b"x"]), 1)
    if r == 4:
        return urdf.replace(b"<joint", b"<jnt", rng.randint(1, 3))
    if r == 5:
        return b""
    i = rng.randrange(len(urdf))
    return urdf[:i] + bytes([urdf[i] ^ (1 << rng.randrange(8))]) + urdf[i + 1 :]


def case_attachment(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    """The embedded URDF (or the robot profile's TOML) of a stream mutated."""
    contents = copy.copy(seeds.contents(seeds.stream))
    name = contents.metadata["robot_profile"]["urdf"]
    contents.attachments = dict(contents.attachments)
    contents.metadata = dict(contents.metadata)
    if rng.random() < 0.7:
        contents.attachments[name] = _urdf_mutation(contents.attachments[name], rng)
        kind = "urdf"
    else:
        robot = dict(contents.metadata["robot_profile"])
        text = mutate_toml(robot["toml"], rng)  # MCAP metadata is UTF-8: no lone surrogates
        robot["toml"] = text.encode("utf-8", "replace").decode()
        contents.metadata["robot_profile"] = robot
        kind = "robot_toml"
    data = _rewrite(contents, SETPOINT_TOPIC, SETPOINT_SCHEMA, {}, None if full else 30)
    return kind, judge_call(lambda: load_stream(data, name="a.mcap"), kind, "a.mcap")


CSV_LINES = [
    b"",
    b"0,nan",
    b"inf,0.5",
    b"1" * 400 + b",0.5",
    b"0,0.5,1",
    b"0\x00,0.5",
    b"0," * 1000,
    b"-1,0.5",
    b"0.5,0.3",
    b"\xff\xfe",
    b'"0",0.5',
    b"0,2",
    b"1e308,1",
]


def case_override_csv(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    """``record --override FILE.csv`` with a hostile row, header or byte."""
    rows = [b"time,value", b"0.2,0.5", b"0.4,1"]
    r = rng.random()
    if r < 0.6:
        rows.insert(rng.randrange(1, 4), rng.choice(CSV_LINES))
    elif r < 0.8:
        rows[0] = rng.choice([b"", b"t,v", b"\xef\xbb\xbftime,value", b"time,value,x"])
    else:
        data = bytearray(b"\n".join(rows))
        data[rng.randrange(len(data))] = rng.randrange(256)
        rows = [bytes(data)]
    case = _WithInput(seeds, b"\n".join(rows) + b"\n", "in.csv")
    argv = ["record", "--task", "pentagon", "--set", "T=0.008", "--override", "in.csv"]
    outcome = run_cli_case(case, [*argv, "-o", "o.mcap"], ["in.csv", "o.mcap"])  # type: ignore[arg-type]
    return "override_csv", outcome


OPTION_VALUES = {
    "--t-end": ["inf", "1e309", "nan", "-1", "0", "abc", "1e6", "0.003", "1e-300", "2.0"],
    "--set": [
        "T=1e-7",
        "T=nan",
        "Ff=1e20",
        "Ff=1e9",
        "timeout_factor=1e308",
        "K=inf",
        "K=-1",
        "nosuchkey=1",
        "T",
        "=1",
        "T=0.008=1",
        "envelope_margin=0.6",
        "T=0.016",
    ],
    "--method": ["drf", "fb", "none", "bogus", "", "DRF"],
    "--task": ["pentagon", "../../etc/passwd", "nosuch", ""],
    "--override": ["step-0.3", "nosuch.csv", ""],
}


def case_options(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    """``record`` (or ``run``, if full) with mutated values; at most one of them valid."""
    argv = ["record" if not full or rng.random() < 0.7 else "run", "--task", "pentagon"]
    argv += ["--set", "T=0.008"]
    for opt in rng.sample(sorted(OPTION_VALUES), rng.randint(1, 3)):
        if opt == "--method" and argv[0] == "record":
            continue
        argv += [opt, rng.choice(OPTION_VALUES[opt])]
    if "--t-end" not in argv:
        argv += ["--t-end", rng.choice(OPTION_VALUES["--t-end"][:7])]  # one that is refused
    return f"options.{argv[0]}", run_cli_case(seeds, [*argv, "-o", "out.mcap"], ["out.mcap"])


def run_cli_case(seeds: Seeds, argv: list[str], outputs: list[str], sub: bool = False) -> str:
    """One CLI case in a fresh folder: judged, and no file left but the named outputs
    (and their ``.interrupted``/``.failed`` siblings)."""
    folder = seeds.folder / f"case_{time.perf_counter_ns()}"
    folder.mkdir()
    data = getattr(seeds, "_input", b"")
    if data:
        (folder / getattr(seeds, "_name", "in.mcap")).write_bytes(data)
    before = set(os.listdir(folder))
    code, _, err = (subprocess_cli if sub else cli)(argv, folder)
    after = set(os.listdir(folder))
    stray = [n for n in after - before if n not in outputs]
    if stray:
        raise InternalError(f"{argv}: files written outside the outputs: {stray}")
    for name in outputs:
        if code != 0 and (folder / name).exists() and (folder / name).stat().st_size == 0:
            raise InternalError(f"{argv}: an empty {name} left behind")
    for name in after:
        (folder / name).unlink()
    folder.rmdir()
    return judge_cli(code, err, " ".join(argv))


@dataclass
class _WithInput:
    """Seeds plus the input file of one CLI case."""

    seeds: Seeds
    _input: bytes
    _name: str = "in.mcap"

    def __getattr__(self, name: str) -> Any:
        return getattr(self.seeds, name)


def case_cli_file(
    seeds: Seeds, rng: random.Random, full: bool, sub: bool = False
) -> tuple[str, str]:
    """``inspect`` / ``replay`` / ``view --save`` on a mutated log or stream."""
    is_log = rng.random() < 0.5
    mutation = rng.choice(list(mutate.MCAP_MUTATIONS))
    data = mutate.MCAP_MUTATIONS[mutation](seeds.log if is_log else seeds.stream, rng)
    command = rng.choice(["inspect", "inspect-json", "replay"] + (["view"] if full else []))
    if command == "inspect":
        argv, outputs = ["inspect", "in.mcap"], []
    elif command == "inspect-json":
        argv, outputs = ["inspect", "--json", "in.mcap"], []
    elif command == "view":
        argv, outputs = ["view", "in.mcap", "--save", "v.rrd"], ["v.rrd"]
    else:
        argv, outputs = ["replay", "in.mcap", "--method", "fb", "-o", "r.mcap"], ["r.mcap"]
    case = _WithInput(seeds, data)
    outcome = run_cli_case(case, argv, ["in.mcap", *outputs], sub)  # type: ignore[arg-type]
    return f"cli.{command}.{mutation}", outcome


def case_cli_cycle(seeds: Seeds, rng: random.Random, full: bool) -> tuple[str, str]:
    """``inspect`` (and, ``full``, ``view --save`` / ``replay``) of a run log with one
    crafted cycle value (huge finite numbers pass the schema: the commands must still end
    in a result)."""
    contents = seeds.contents(seeds.log)
    n = len(contents.messages[CYCLE_TOPIC])
    i, f = rng.randrange(n), rng.choice(FIELDS)
    msg = dict(contents.messages[CYCLE_TOPIC][i][1])
    big = rng.choice([1e308, -1e308, 1e300, 0.0, -1.0, 10**15])
    value = msg.get(f.key)
    if isinstance(value, list):
        msg[f.key] = [big] * len(value)
    elif isinstance(value, dict):
        msg[f.key] = {k: [big] * len(v) if isinstance(v, list) else v for k, v in value.items()}
    elif isinstance(value, float | int) and not isinstance(value, bool):
        msg[f.key] = big if f.key != "cycle" else rng.choice([i, i + 1, 0])
    data = _rewrite(contents, CYCLE_TOPIC, CYCLE_SCHEMA, {i: _encode(msg)})
    command = rng.choice(["inspect", "inspect-json"] + (["view", "replay"] if full else []))
    argv, outputs = {
        "inspect": (["inspect", "in.mcap"], []),
        "inspect-json": (["inspect", "--json", "in.mcap"], []),
        "view": (["view", "in.mcap", "--save", "v.rrd"], ["v.rrd"]),
        "replay": (["replay", "in.mcap"], []),
    }[command]
    case = _WithInput(seeds, data)
    outcome = run_cli_case(case, argv, ["in.mcap", *outputs])  # type: ignore[arg-type]
    return f"cli_cycle.{command}", outcome


KINDS: dict[str, Callable[[Seeds, random.Random, bool], tuple[str, str]]] = {
    "log_bytes": case_log_bytes,
    "stream_bytes": case_stream_bytes,
    "cycle_field": case_cycle_field,
    "setpoint_field": case_setpoint_field,
    "metadata": case_metadata,
    "task_profile": case_task_profile,
    "attachment": case_attachment,
    "override": case_override,
    "options": case_options,
    "cli_file": case_cli_file,
    "cli_cycle": case_cli_cycle,
    "override_csv": case_override_csv,
}


@dataclass
class Tally:
    """Outcomes per kind; ``internal``: the failing cases (seed, kind, message)."""

    cases: Counter = field(default_factory=Counter)
    accepted: Counter = field(default_factory=Counter)
    refused: Counter = field(default_factory=Counter)
    internal: list[tuple[int, str, str]] = field(default_factory=list)
    slowest_s: float = 0.0

    def add(self, kind: str, outcome: str) -> None:
        self.cases[kind] += 1
        (self.accepted if outcome == ACCEPTED else self.refused)[kind] += 1


def run(seeds: Seeds, plan: dict[str, int], seed: int, full: bool = False) -> Tally:
    """Run ``plan[kind]`` cases of each kind, case j of a kind seeded by (seed, kind, j)."""
    tally = Tally()
    for kind, n in plan.items():
        for j in range(n):
            rng = random.Random(f"{seed}/{kind}/{j}")
            t0 = time.perf_counter()
            try:
                _, outcome = KINDS[kind](seeds, rng, full)
            except InternalError as exc:
                tally.internal.append((j, kind, str(exc)))
                tally.cases[kind] += 1
                continue
            tally.slowest_s = max(tally.slowest_s, time.perf_counter() - t0)
            tally.add(kind, outcome)
    return tally
