"""The cycle message's one field table: schema, writing, parsing back, fields added later."""

import dataclasses
import io
import math

import numpy as np
import pytest

import drfctl.runner as runner
from drfctl.errors import McapFileError, McapMessageError
from drfctl.mcapio.cycles import CYCLE_SCHEMA, CYCLE_TOPIC, FIELDS, CycleColumns, parse_cycles
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.runlog import open_run_log
from drfctl.mcapio.source import RunSource
from drfctl.stream import SimulatedStream


def test_the_schema_and_the_columns_are_the_field_table():
    keys = [f.key for f in FIELDS]
    assert list(CYCLE_SCHEMA["properties"]) == keys
    assert [f.name for f in dataclasses.fields(CycleColumns)] == keys
    # one JSON type per new field (Foxglove's loader needs it)
    assert CYCLE_SCHEMA["properties"]["envelope_cap"]["type"] == "number"


@pytest.fixture(scope="module")
def enveloped(robot, pentagon, params):
    """A logged run whose scaler reports an envelope bound on even cycles only."""
    real = runner.make_controller

    class Enveloped:
        setup_s = 0.0  # [s] the Controller protocol's setup time

        def __init__(self, inner):
            self.inner = inner

        def step(self, state):
            cmd = self.inner.step(state)
            cap = 0.5 + 1e-3 * state.k if state.k % 2 == 0 else math.nan
            return cmd._replace(step=cmd.step._replace(envelope_cap=cap))

    def make(*args):
        return Enveloped(real(*args))

    stream = SimulatedStream(robot, pentagon, params, 2.2)
    buffer = io.BytesIO()
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "make_controller", make)
    try:
        source = RunSource.of(robot, pentagon)
        result = runner.run_logged(robot, stream, params, "fb", "pentagon", buffer, source, [])
    finally:
        mp.undo()
    return result, buffer.getvalue()


def test_envelope_cap_is_written_only_where_finite_and_reads_back_as_nan(enveloped):
    result, data = enveloped
    messages = [m for _, m in read_mcap(data).messages[CYCLE_TOPIC]]
    assert all(("envelope_cap" in m) == (m["cycle"] % 2 == 0) for m in messages)
    assert messages[4]["envelope_cap"] == 0.504
    run = open_run_log(data)
    logged = run.record.trace.envelope_cap
    assert np.isnan(logged[1::2]).all()
    np.testing.assert_array_equal(logged, result.trace.envelope_cap)


def test_a_required_field_missing_is_refused():
    with pytest.raises(
        McapFileError, match="/drf/cycle message 0: no 'gamma' \\(a required field\\)"
    ):
        parse_cycles("x.mcap", [{"cycle": 0, "t": 0.0}])


def _types(schema, where="$"):
    """Every (path, type) of a JSON Schema, recursively through properties and items."""
    if "type" in schema:
        yield where, schema["type"]
    for key, sub in schema.get("properties", {}).items():
        yield from _types(sub, f"{where}.{key}")
    if isinstance(schema.get("items"), dict):
        yield from _types(schema["items"], f"{where}[]")


def test_every_schema_drfctl_writes_has_one_type_per_field(tmp_path):
    """Foxglove's JSON-schema loader (parseJsonSchema) rejects a channel whose schema gives
    a field a list of types (e.g. ["number", "null"]): every field has one."""
    import json

    from drfctl.cli import main

    log, rec = tmp_path / "run.mcap", tmp_path / "rec.mcap"
    base = ["--task", "pentagon", "--t-end", "3", "--set", "T=0.008"]
    assert (
        main(["run", *base, "--method", "none", "--override", "step-0.3", "--out", str(log)]) == 0
    )
    assert main(["record", *base, "--override", "step-0.3", "-o", str(rec)]) == 0
    seen = set()
    for path in (log, rec):
        contents = read_mcap(path)
        assert contents.schemas
        for schema in contents.schemas.values():
            seen.add(schema.name)
            types = list(_types(json.loads(schema.data)))
            assert types, schema.name
            bad = [(w, t) for w, t in types if not isinstance(t, str)]
            assert not bad, (schema.name, bad)
    assert {"drfctl.Cycle", "drfctl.RP1Setpoint", "drfctl.SpeedOverride"} <= seen
    # method none has no sigma_min and no cap: the keys are left out, read back as NaN
    messages = [m for _, m in read_mcap(log).messages[CYCLE_TOPIC]]
    assert all("sigma_min" not in m for m in messages)
    assert np.isnan(open_run_log(log).record.trace.sigma_min).all()


# ------------------------------------------------------------------ crafted cycles


def _cycle(k: int, n: int = 6) -> dict:
    """A valid cycle message of the current format (every required field)."""
    pose = {"position": [0.5, 0.0, 0.5], "quaternion": [0.0, 0.0, 0.0, 1.0]}
    msg = {f.key: 0.0 for f in FIELDS if f.missing is None}
    return msg | {
        "cycle": k,
        "t": k * 0.002,
        "q": [0.1] * n,
        "qdot": [0.0] * n,
        "qddot": [0.0] * n,
        "tool_pose": pose,
        "desired_pose": pose,
    }


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.pop("q"), "/drf/cycle message 3: no 'q' (a required field)"),
        (lambda m: m.__setitem__("q", [0.1] * 5), "message 3: q: has 5 values, the log's cycles"),
        (
            lambda m: m.__setitem__("q", [0.1, [0.2]] + [0.1] * 4),
            "message 3: q: [1]: must be a number",
        ),
        (lambda m: m.__setitem__("gamma", "1.0"), "message 3: gamma: must be a number, got '1.0'"),
        (
            lambda m: m.__setitem__("gamma", float("nan")),
            "message 3: gamma: must be finite, got nan",
        ),
        (lambda m: m.__setitem__("u", 10**400), "message 3: u: must be a number, got 1000"),
        (lambda m: m.__setitem__("cycle", 2**60), "message 3: cycle: must be below 2**53"),
        (lambda m: m.__setitem__("cycle", 3.0), "message 3: cycle: must be a whole number"),
        (
            lambda m: m.__setitem__("cycle", 9),
            "message 3: cycle: cycle 9 follows cycle 2 (cycles missing)",
        ),
        (lambda m: m.__setitem__("t", 0.0), "message 3: t: run time 0.0 s is not after"),
        (
            lambda m: m.__setitem__("tool_pose", {"position": [1, 2], "quaternion": [0, 0, 0, 1]}),
            "tool_pose: position: must have 3",
        ),
        (lambda m: m.__setitem__("qp_status", 7), "message 3: qp_status: must be a string, got 7"),
        (lambda m: m.__setitem__("active", {"speed": [True]}), "message 3: unknown limit 'speed'"),
        (
            lambda m: m.__setitem__("active", {"jerk": [1] * 6}),
            "active: jerk[0]: must be true or false, got 1",
        ),
        (lambda m: m.__setitem__("near_singular", "no"), "near_singular: must be true or false"),
    ],
)
def test_a_crafted_cycle_is_refused_naming_the_message_and_field(edit, message):
    messages = [_cycle(k) for k in range(6)]
    parse_cycles("x.mcap", messages)  # valid as written
    edit(messages[3])
    with pytest.raises(McapMessageError) as info:
        parse_cycles("x.mcap", messages)
    assert message in str(info.value)
    assert str(info.value).startswith("x.mcap: /drf/cycle message 3")
    assert info.value.index == 3 and "\n" not in str(info.value)


def test_old_logs_null_and_a_json_object_that_is_not_a_cycle():
    messages = [_cycle(k) | {"gamma_dot_cap": None, "qdddot": None} for k in range(3)]
    cols = parse_cycles("x.mcap", messages)  # null where older versions wrote it: NaN
    assert np.isnan(cols.gamma_dot_cap).all() and np.isnan(cols.qdddot).all()
    with pytest.raises(McapMessageError, match="message 1: must be a JSON object, got list"):
        parse_cycles("x.mcap", [messages[0], [1, 2]])
    with pytest.raises(McapMessageError, match="message 0: q: must have 1 to 64 values, got 0"):
        parse_cycles("x.mcap", [_cycle(0, n=0)])


def _reference_message(b, i: int) -> dict:
    """Cycle i of batch b's message, value by value (the field table's second formulation:
    the per-cycle way drfctl first wrote it)."""
    c = b.columns

    def finite(x):
        return {} if not math.isfinite(x) else {"v": float(x)}

    msg = {
        "cycle": c.k[i],
        "t": c.t[i],
        "gamma": c.gamma[i],
        "gamma_ref": c.gamma_ref[i],
        "gamma_dot": c.gamma_dot[i],
        "gamma_dot_ref": c.gamma_dot_ref[i],
        "u": c.u[i],
        "u_f": c.u_f[i],
        "e_gamma": c.e_gamma[i],
        "override": c.override[i],
    }
    for key in ("gamma_dot_cap", "envelope_cap"):
        if finite(getattr(c, key)[i]):
            msg[key] = float(getattr(c, key)[i])
    msg.update(
        q=c.q[i],
        qdot=c.qdot[i],
        qddot=b.qddot[i],
        qdddot=b.qdddot[i],
        tool_pose={"position": b.tool.positions[i], "quaternion": b.tool_quat[i]},
        desired_pose={"position": b.desired_positions[i], "quaternion": b.desired_quat[i]},
        e_translation_m=float(b.tool.errors.translation_m[i]),
        e_angle_rad=float(b.tool.errors.angle_rad[i]),
        active={name: mask[i] for name, mask in b.active.items()},
        qp_status=c.status[i],
        solve_time_us=c.solve_time_us[i],
    )
    if finite(c.sigma_min[i]):
        msg["sigma_min"] = float(c.sigma_min[i])
    msg["near_singular"] = bool(c.sigma_min[i] < b.singular_sigma)
    return msg


def test_a_batch_s_messages_are_each_cycle_s_values_to_the_byte(robot, circle, params, monkeypatch):
    """Built column by column, every message is the one built value by value: the same
    keys in the same order, the same JSON bytes; a cycle with a value not finite (here
    sigma_min and gamma_dot_cap on every third cycle) leaves its key out, only there."""
    import orjson

    import drfctl.mcapio.batchwriter as batchwriter

    batches = []

    def recorded(batch):
        c = batch.columns
        holes = [math.nan if i % 3 == 1 else x for i, x in enumerate(c.sigma_min)]
        caps = [math.inf if i % 3 == 2 else x for i, x in enumerate(c.gamma_dot_cap)]
        batch = batch._replace(columns=c._replace(sigma_min=holes, gamma_dot_cap=caps))
        batches.append(batch)
        return real(batch)

    real = batchwriter.cycle_messages
    monkeypatch.setattr(batchwriter, "cycle_messages", recorded)
    stream = SimulatedStream(robot, circle, params, 0.85)
    runner.run_logged(
        robot, stream, params, "drf", "circle", io.BytesIO(), RunSource.of(robot, circle), []
    )
    assert len(batches) > 1
    option = orjson.OPT_SERIALIZE_NUMPY
    for batch in batches:
        messages = real(batch)
        assert len(messages) == len(batch.columns.k)
        for i, msg in enumerate(messages):
            reference = _reference_message(batch, i)
            assert list(msg) == list(reference)
            assert orjson.dumps(msg, option=option) == orjson.dumps(reference, option=option)
        assert ["sigma_min" in m for m in messages[1::3]] == [False] * len(messages[1::3])
        assert all("sigma_min" in m and "gamma_dot_cap" in m for m in messages[::3])
        assert all("gamma_dot_cap" not in m for m in messages[2::3])
