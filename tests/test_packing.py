"""Packed batches of cycles: the compiled buffer and the field-by-field packing give the
very columns of the cycles (values and types), a batch the buffer cannot hold exactly is
packed field by field, a kept batch keeps its desired poses exactly, and the compiled send
of a streamed batch writes its reference frame, bit for bit, in order behind what a full
pipe left held."""

import os
import pickle
import select
import struct
import threading

import numpy as np
import pytest

from drfctl.mcapio import packing
from drfctl.mcapio.logprocess import ItemReader, ItemWriter
from drfctl.mcapio.packing import (
    FRAME_CYCLES,
    SCALARS,
    BatchColumns,
    PackedCycles,
    PackedRows,
    columns,
    first,
    frame_cycles,
    keep,
    keep_into,
    last,
    pack,
    unframe_cycles,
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
    s = s if state is None else s._replace(**state)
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
    # pack_cycles reads CycleState, Command and ScalerStep by index: the names it assumes
    assert CycleState._fields == packing._STATE
    assert Command._fields == packing._COMMAND and ScalerStep._fields == packing._STEP
    assert packing._pack_cycles is not None


def test_a_state_that_is_not_a_tuple_is_read_by_its_fields_names(rows):
    """pack_cycles reads a CycleState by index; a state object of another kind (with the
    same attributes) by name: the same bytes, and a state without one of them an error."""
    from types import SimpleNamespace

    from drfctl._kernels import pack_cycles

    named = [(SimpleNamespace(**s._asdict()), c, p) for s, c, p in rows[:50]]
    assert pack_cycles(named, 6)[0] == pack_cycles(rows[:50], 6)[0]
    missing = SimpleNamespace(**{k: v for k, v in rows[0][0]._asdict().items() if k != "override"})
    with pytest.raises(AttributeError, match="override"):
        pack_cycles([(missing, rows[0][1], None)], 6)
    other = tuple(rows[0][0])[:7]  # a tuple of another size: read by name, has none
    with pytest.raises(AttributeError):
        pack_cycles([(other, rows[0][1], None)], 6)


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


@pytest.fixture
def pipe():
    """A pipe (its default 64 KiB) with an ItemWriter on its write end; the read end."""
    r, w = os.pipe()
    writer = ItemWriter(w, 1 << 30)
    yield r, writer
    os.close(r)
    writer.close()


def _readable(fd: int) -> bool:
    return bool(select.select([fd], [], [], 0)[0])


def _read(fd: int, size: int) -> bytes:
    out = b""
    while len(out) < size:
        out += os.read(fd, size - len(out))
    return out


def test_a_frame_of_cycles_gives_back_its_batch_exactly(rows):
    packed = pack(rows[:100], 6)
    frame = frame_cycles(packed)
    (size,) = struct.unpack("!Q", frame[:8])
    assert size & FRAME_CYCLES and size ^ FRAME_CYCLES == len(frame) - 8
    back = unframe_cycles(frame[8:])
    assert back == packed and back.poses is None and not back.reported
    assert _values(back.columns()) == _values(BatchColumns.of(rows[:100]))
    odd = PackedCycles(packed.data[: 2 * 8 * (SCALARS + 24)], ["é solved", ""])  # 2 cycles
    assert unframe_cycles(frame_cycles(odd)[8:]) == odd


@pytest.mark.parametrize("cut", [1, 9, 30])
def test_a_frame_of_cycles_not_of_its_layout_is_refused(rows, cut):
    payload = frame_cycles(pack(rows[:3], 6))[8:]
    with pytest.raises((ValueError, struct.error)):
        unframe_cycles(payload[:-cut])
    with pytest.raises(ValueError, match="not of its layout"):
        unframe_cycles(payload + b"x")


def test_send_cycles_writes_the_reference_frame_and_empties_the_rows(rows, pipe):
    r, writer = pipe
    batch = list(rows[:100])
    want = frame_cycles(pack(batch, 6))
    assert writer.send_cycles(batch, 6) is True
    assert batch == []  # handed over
    assert writer.held == 0 and not writer._backlog  # the pipe took it all
    assert _read(r, len(want)) == want and not _readable(r)


def test_a_batch_sent_packed_is_read_back_as_its_packed_batch(rows, pipe):
    r, writer = pipe
    assert writer.send_cycles(list(rows[5:40]), 6)
    writer.send((0, "a pickled item after it"))
    reader = ItemReader(r)
    assert reader.recv() == (0, pack(rows[5:40], 6))
    assert reader.recv() == (0, "a pickled item after it")


@pytest.mark.parametrize(
    "state, step",
    [
        ({"override": 1}, None),
        ({"q": np.zeros(6, dtype=np.float32)}, None),
        (None, {"status": b"solved"}),
        (None, {"status": "\udc80"}),  # a lone surrogate: no UTF-8 for it
    ],
)
def test_send_cycles_does_nothing_with_rows_not_of_the_packed_layout(rows, pipe, state, step):
    r, writer = pipe
    batch = [rows[0], _with(rows[1], state, step), rows[2]]
    before = list(batch)
    assert writer.send_cycles(batch, 6) is False
    assert batch == before and writer.held == 0 and not writer._backlog and not _readable(r)


def test_no_rows_are_neither_sent_nor_kept(pipe):
    kept: list = []
    assert pipe[1].send_cycles([], 6) is False and not _readable(pipe[0])
    assert keep_into(kept, [], 6) is False and kept == []


def test_a_row_with_its_desired_pose_is_not_sent_packed(rows, pipe):
    s, c, _ = rows[3]
    batch = [(s, c, ("pose", "kept"))]
    assert pipe[1].send_cycles(batch, 6) is False and len(batch) == 1


def test_what_a_full_pipe_does_not_take_is_held_and_written_in_order(rows, pipe):
    """64 KiB of pipe, ~32 kB a batch: the second batch is taken in part, the rest held; a
    pickled item sent then goes behind them, and all arrive whole and in order once read."""
    r, writer = pipe
    batches = [list(rows[i : i + 100]) for i in range(6)]
    frames = [frame_cycles(pack(b, 6)) for b in batches]
    for b in batches:
        assert writer.send_cycles(b, 6) and b == []
    writer.send((0, "last"))
    assert len(rows) >= 105
    assert writer.held == sum(len(m) for m in writer._backlog) > 3 * len(frames[0])
    reader = ItemReader(r)
    got = []
    done = threading.Thread(target=lambda: got.extend(reader.recv() for _ in range(7)))
    done.start()
    writer.flush()
    done.join(30)
    assert writer.held == 0 and not writer._backlog
    assert got == [(0, unframe_cycles(f[8:])) for f in frames] + [(0, "last")]


def test_past_its_limit_send_cycles_waits_for_the_reader(rows):
    r, w = os.pipe()
    writer = ItemWriter(w, 60_000)
    got = bytearray()

    def slow_reader():
        while chunk := os.read(r, 8192):
            got.extend(chunk)

    reader = threading.Thread(target=slow_reader)
    reader.start()
    try:
        most = 0
        for i in range(12):
            assert writer.send_cycles(list(rows[i : i + 100]), 6)
            most = max(most, writer.held)
        assert 0 < most <= 60_000  # it returns once the limit is held at most
        writer.flush()
    finally:
        writer.close()
        reader.join(30)
    want = b"".join(frame_cycles(pack(rows[i : i + 100], 6)) for i in range(12))
    assert bytes(got) == want


def test_a_batch_sent_to_a_closed_pipe_is_a_broken_pipe_with_the_rows_handed_over(rows):
    r, w = os.pipe()
    os.close(r)
    writer = ItemWriter(w, 1 << 30)
    batch = list(rows[:10])
    with pytest.raises(BrokenPipeError):
        writer.send_cycles(batch, 6)
    assert batch == [] and len(writer._backlog) == 1  # the writer's, as a sent item is
    writer.close()


def test_send_cycles_refuses_what_is_not_a_writer_s_rows(rows, pipe):
    from drfctl._kernels import send_cycles

    with pytest.raises(TypeError):
        send_cycles(pipe[1], tuple(rows[:2]), 6)
    with pytest.raises(ValueError, match="n: expected 1 to 15 joints"):
        send_cycles(pipe[1], [], 16)
    with pytest.raises(AttributeError):
        send_cycles(object(), list(rows[:2]), 6)


def test_keep_into_keeps_what_keep_packs_and_empties_the_rows(rows, stream):
    batch = _posed(rows[:100], stream)
    want = keep(list(batch), 6)
    assert isinstance(want, PackedCycles)
    kept: list = ["an earlier batch"]
    assert keep_into(kept, batch, 6) is True
    assert batch == [] and kept[0] == "an earlier batch" and kept[1] == want


def test_keep_into_does_nothing_with_rows_not_of_the_packed_layout(rows, stream):
    batch = [*_posed(rows[:2], stream), rows[2]]  # the last without its desired pose
    kept: list = []
    assert keep_into(kept, batch, 6) is False
    assert kept == [] and len(batch) == 3


def test_a_batch_whose_keeping_is_interrupted_is_left_to_the_loop(rows, stream):
    """The batch is made before anything is taken: a KeyboardInterrupt there (as a signal
    handler raises it) leaves the rows whole and nothing kept."""
    from drfctl._kernels import keep_cycles

    def interrupted(*_packed):
        raise KeyboardInterrupt

    batch, kept = _posed(rows[:10], stream), []
    with pytest.raises(KeyboardInterrupt):
        keep_cycles(kept, batch, 6, interrupted)
    assert kept == [] and len(batch) == 10
    with pytest.raises(TypeError):
        keep_cycles((), batch, 6, PackedCycles)
