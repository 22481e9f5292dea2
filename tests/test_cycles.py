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
    with pytest.raises(McapFileError, match="a message has no 'gamma'"):
        parse_cycles("x.mcap", [{"cycle": 0, "t": 0.0}])
