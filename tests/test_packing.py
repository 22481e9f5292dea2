"""Packed batches of cycles: the compiled buffer and the field-by-field packing give the
very columns of the cycles (values and types), a batch the buffer cannot hold exactly is
packed field by field, and a kept batch keeps its desired poses exactly."""

import pickle
import struct

import numpy as np
import pytest

from drfctl.mcapio import packing
from drfctl.mcapio.packing import (
    SCALARS,
    BatchColumns,
    PackedCycles,
    PackedRows,
    columns,
    first,
    keep,
    last,
    pack,
)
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


def _v(x):
    """A value with its type, an array as (dtype, shape, bytes)."""
    if isinstance(x, np.ndarray):
        return ("array", x.dtype.str, x.shape, x.tobytes())
    return (type(x).__name__, struct.pack("d", x) if isinstance(x, float) else x)


def _values(cols: BatchColumns, reported=False):
    """Every value of a batch's columns with its type (the reported tool poses, which are
    not sent, left out unless ``reported``)."""
    out = {}
    for name, col in cols._asdict().items():
        if name == "reported" and not reported:
            continue
        if isinstance(col, list | tuple):
            out[name] = [_v(x) for x in col]
        else:
            out[name] = _v(col) if col is not None else None
    return out


def _by_hand(rows):
    """The columns of ``rows`` taken value by value from the objects."""
    states = [r[0] for r in rows]
    steps = [r[1].step for r in rows]
    return {
        "k": [_v(s.k) for s in states],
        "t": [_v(s.t) for s in states],
        "gamma": [_v(s.gamma) for s in states],
        "override": [_v(s.override) for s in states],
        **{f: [_v(getattr(r[1], f)) for r in rows] for f in packing._COMMAND[1:]},
        **{f: [_v(getattr(p, f)) for p in steps] for f in packing._STEP[1:7]},
        "q": _v(np.array([s.q for s in states])),
        "qdot_prev": _v(np.array([s.qdot_prev for s in states])),
        "qddot_prev": _v(np.array([s.qddot_prev for s in states])),
        "qdot": _v(np.array([p.qdot for p in steps])),
    }


def test_the_columns_of_rows_are_their_values(rows):
    cols = BatchColumns.of(rows)
    got = _values(cols)
    assert got.pop("desired") is None  # the rows have no desired pose
    assert got == _by_hand(rows)
    assert len(cols.k) == len(rows)
    positions, rotations = cols.reported  # the scaler's own kinematics, as it reported them
    assert positions.tobytes() == np.array([r[1].step.tool_position for r in rows]).tobytes()
    assert rotations.shape == (len(rows), 3, 3)


def test_both_packings_give_the_same_columns(rows):
    assert len(rows) > 100
    packed = pack(rows, 6)
    assert isinstance(packed, PackedCycles), "drfctl/_kernels.c was not compiled"
    assert len(packed.data) == len(rows) * (SCALARS + 4 * 6) * 8
    assert packed.poses is None and not packed.reported  # not sent
    by_fields = PackedRows.of(rows)
    want = _values(BatchColumns.of(rows))
    for p in (packed, by_fields):
        back = pickle.loads(pickle.dumps(p))  # as a writer process gets it
        cols = columns(back)
        assert cols.reported is None  # not sent: the writer's frame tree computes them
        assert _values(cols) == want
        assert first(back)[:2] == first(rows)[:2] and last(back) == last(rows)
        assert first(back)[2].tobytes() == rows[0][0].q.tobytes()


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
    assert _values(packed.columns()) == _values(BatchColumns.of(batch))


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


def _posed(rows, stream):
    return [(s, c, stream.pose(s.gamma)) for s, c, _ in rows]


@pytest.fixture(scope="module")
def stream(robot, circle):
    return SimulatedStream(robot, circle, load_scaling("paper", ["T=0.008"]), 0.85)


def test_a_kept_batch_is_packed_with_its_desired_poses_exactly(rows, stream):
    posed = _posed(rows, stream)
    kept = keep(posed, 6)
    assert isinstance(kept, PackedCycles), "drfctl/_kernels.c was not compiled"
    assert kept.data == pack(rows, 6).data and len(kept.poses) == len(rows) * 24 * 8
    assert kept.reported  # a QP scaler reports its tool pose every cycle
    cols = kept.columns()
    positions, rotations = cols.desired
    assert positions.tobytes() == np.array([p.position for _, _, p in posed]).tobytes()
    assert rotations.tobytes() == np.array([p.rotation for _, _, p in posed]).tobytes()
    want = _values(BatchColumns.of(posed), reported=True)
    assert _values(cols, reported=True) == want  # the desired and tool poses included
    assert want["desired"] is not None and want["reported"] is not None


def test_a_kept_batch_of_steps_that_did_not_all_report_their_tool_pose_has_none(rows, stream):
    posed = _posed(rows[:3], stream)
    s, c, p = posed[1]
    posed[1] = (s, c._replace(step=c.step._replace(tool_position=None)), p)
    kept = keep(posed, 6)
    assert isinstance(kept, PackedCycles) and not kept.reported
    assert kept.columns().reported is None and BatchColumns.of(posed).reported is None
    assert kept.columns().desired[0].tobytes() == BatchColumns.of(posed).desired[0].tobytes()


@pytest.mark.parametrize(
    "position, rotation",
    [(np.zeros(4), np.eye(3)), (np.zeros(3), np.eye(3)[:, :2].copy()), (np.zeros(3), "eye")],
)
def test_a_kept_batch_whose_reported_tool_pose_is_not_of_its_shape_is_kept_as_rows(
    rows, stream, position, rotation
):
    posed = _posed(rows[:3], stream)
    s, c, p = posed[1]
    step = c.step._replace(tool_position=position, tool_rotation=rotation)
    posed[1] = (s, c._replace(step=step), p)
    assert keep(posed, 6) is posed


@pytest.mark.parametrize(
    "pose",
    [
        None,  # a row without its pose: a batch kept so is kept as its rows
        (np.zeros(3), np.eye(3)[:, :2]),  # not 3 x 3
        (np.zeros(3), np.eye(3).T),  # not C-contiguous
        (np.zeros(4), np.eye(3)),
        (np.zeros(3, dtype=np.float32), np.eye(3)),
        ("position", "rotation"),
        (np.zeros(3),),
    ],
)
def test_a_kept_batch_whose_pose_the_buffer_cannot_hold_is_kept_as_its_rows(rows, stream, pose):
    posed = _posed(rows[:3], stream)
    posed[1] = (posed[1][0], posed[1][1], pose)
    assert keep(posed, 6) is posed


def test_a_batch_with_some_desired_poses_has_none_in_its_columns(rows, stream):
    posed = _posed(rows[:3], stream)
    assert BatchColumns.of(posed).desired is not None
    posed[1] = (posed[1][0], posed[1][1], None)
    assert BatchColumns.of(posed).desired is None  # the writer computes them all
