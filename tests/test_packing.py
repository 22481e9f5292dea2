"""Packed batches of cycles: the compiled buffer and the field-by-field packing give back the
very cycles (values and types), and a batch the buffer cannot hold exactly is packed field by
field."""

import pickle
import struct

import numpy as np
import pytest

from drfctl.mcapio import packing
from drfctl.mcapio.packing import SCALARS, PackedCycles, PackedRows, pack
from drfctl.profiles import load_scaling
from drfctl.runner import run_stream
from drfctl.scaling.base import Command, CycleState, ScalerStep
from drfctl.stream import SimulatedStream


@pytest.fixture(scope="module")
def rows(robot, circle):
    params = load_scaling("paper", ["T=0.008"])
    stream = SimulatedStream(robot, circle, params, 0.85)
    out = []
    run_stream(robot, stream, params, "drf", circle.name, lambda s, c: out.append((s, c, None)))
    return out


def _values(row):
    """Every value of a row with its type, the arrays as (dtype, shape, bytes)."""
    state, cmd, pose = row

    def v(x):
        if isinstance(x, np.ndarray):
            return ("array", x.dtype.str, x.shape, x.tobytes())
        return (type(x).__name__, struct.pack("d", x) if isinstance(x, float) else x)

    fields = ("k", "t", "q", "qdot_prev", "gamma", "gamma_dot_prev", "qddot_prev", "override")
    step = cmd.step._replace(tool_position=None, tool_rotation=None)  # not sent
    return (
        [v(getattr(state, f)) for f in fields],
        [v(x) for x in cmd[1:]],
        [v(x) if x is not None else None for x in step],
        pose,
    )


def test_both_packings_give_back_the_same_cycles(rows):
    assert len(rows) > 100
    packed = pack(rows, 6)
    assert isinstance(packed, PackedCycles), "drfctl/_kernels.c was not compiled"
    assert len(packed.data) == len(rows) * (SCALARS + 4 * 6) * 8
    by_fields = PackedRows.of(rows)
    for p in (packed, by_fields):
        back = pickle.loads(pickle.dumps(p)).rows()  # as a writer process gets it
        assert [_values(r) for r in back] == [_values(r) for r in rows]


def _with(row, state=None, step=None):
    s, c, _ = row
    s = s if state is None else CycleState(**{**s.__dict__, **state})
    st = c.step if step is None else c.step._replace(**step)
    return (s, c._replace(step=st), None)


@pytest.mark.parametrize(
    "state, step",
    [
        ({"override": 1}, None),  # an int: the buffer would give it back as 1.0
        ({"gamma": np.float64(0.5)}, None),  # a numpy scalar, not a float
        ({"k": 2**53}, None),  # beyond a double's exact integers
        ({"q": np.zeros(12)[::2]}, None),  # not contiguous (field by field: a copy)
        (None, {"sigma_min": None}),
        (None, {"status": b"solved"}),
    ],
)
def test_a_value_the_buffer_cannot_give_back_exactly_is_packed_field_by_field(rows, state, step):
    batch = [rows[0], _with(rows[1], state, step), rows[2]]
    packed = pack(batch, 6)
    assert isinstance(packed, PackedRows)
    assert [_values(r) for r in packed.rows()] == [_values(r) for r in batch]


@pytest.mark.parametrize(
    "state, step",
    [
        ({"q": np.zeros(6, dtype=np.float32)}, None),
        ({"qdot_prev": np.zeros(5)}, None),
        (None, {"qdot": [0.0] * 6}),
    ],
)
def test_a_vector_not_of_the_robot_s_float64_shape_is_not_put_in_the_buffer(rows, state, step):
    assert isinstance(pack([rows[0], _with(rows[1], state, step)], 6), PackedRows)


def test_pack_cycles_takes_only_a_vector_of_n_values():
    from drfctl._kernels import pack_cycles

    s = CycleState(0, 0.0, np.zeros((6, 1)), np.zeros(6), 0.0, 0.0)
    step = ScalerStep(np.zeros(6), 1.0, "solved", 1.0)
    assert pack_cycles([(s, Command(step, 1.0, 0.0, 0.0, 0.0, 1.0), None)], 6) is None
    s = CycleState(0, 0.0, np.zeros(6), np.zeros(6), 0.0, 0.0)
    assert pack_cycles([(s, Command(step, 1.0, 0.0, 0.0, 0.0, 1.0), None)], 6) is not None


def test_a_row_with_its_desired_pose_is_not_packed_in_the_buffer(rows, robot, circle):
    s, c, _ = rows[3]
    assert isinstance(pack([(s, c, ("pose", "kept"))], 6), PackedRows)
    assert isinstance(pack([(s, c, None)], 6), PackedCycles)


def test_the_buffer_layout_is_the_kernel_s():
    # pack_cycles reads Command and ScalerStep by index: the names it assumes
    assert Command._fields == packing._COMMAND and ScalerStep._fields == packing._STEP
    assert packing._pack_cycles is not None


def test_pack_cycles_refuses_what_is_not_a_list_of_a_robot_s_rows():
    from drfctl._kernels import pack_cycles

    with pytest.raises(TypeError):
        pack_cycles((), 6)
    with pytest.raises(ValueError, match="n: expected 1 to 15 joints"):
        pack_cycles([], 0)
    assert pack_cycles([("not", "a", None)], 6) is None
    assert pack_cycles([None], 6) is None
