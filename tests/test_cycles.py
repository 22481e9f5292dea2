"""The cycle message's one field table: schema, writing, parsing back, fields added later."""

import dataclasses
import io
import math

import numpy as np
import pytest

import drfctl.runner as runner
from drfctl.errors import McapFileError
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
            return dataclasses.replace(cmd, step=dataclasses.replace(cmd.step, envelope_cap=cap))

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
    with pytest.raises(McapFileError, match="/drf/cycle message 0: no 'gamma' \\(a required field\\)"):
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
