"""A batch of the run log's cycles: the rows the loop hands over, packed, and in columns.

The control loop hands its logger each cycle as a row (the cycle's state, its command, and
the desired pose or None). A writer process is sent each batch of rows packed, on the loop's
thread, so the packing is what a streamed log costs the loop: once the writer is at work, in
one compiled call that packs, frames (:func:`frame_cycles`, its reference) and writes it
(``send_cycles``, :meth:`~drfctl.mcapio.logprocess.ItemWriter.send_cycles`), else pickled.
The batches kept for after the loop are packed too (:func:`keep`, or :func:`keep_into` in
one compiled call), so that the loop's garbage collector does not walk their objects (five a
cycle) at each of its passes (a 20001-cycle loop's collections took 105-120 ms so, 13-22 ms
packed, measured). :func:`pack` packs the
rows with the compiled ``pack_cycles`` into one float64 buffer (:class:`PackedCycles`,
~0.2 us a cycle alone) where every value is of the type that layout
restores exactly (an int k, float scalars, float64 joint vectors), else field by field
(:class:`PackedRows`, every type kept, ~3 us a cycle with its pickling); a batch to send
drops its desired poses (the writer computes them from its copy of the stream, the same
numbers), a kept one (:func:`keep`) packs them too. The writer encodes every form from its
:class:`BatchColumns`, which give each value of the rows exactly (value and type).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from drfctl.planner import Pose
from drfctl.scaling.base import Command, CycleState, ScalerStep, reported_tool_poses

Row = tuple[CycleState, Command, Pose | None]  # a cycle, and the desired pose at its gamma

SCALARS = 15  # per cycle, before the joint vectors: see PackedCycles
# the tuple indices drfctl/_kernels.c's pack_cycles reads
_STATE = ("k", "t", "q", "qdot_prev", "gamma", "gamma_dot_prev", "qddot_prev", "override")
_COMMAND = ("step", "u", "u_f", "e_gamma", "gamma_ref", "gamma_dot_ref")
_STEP = (
    "qdot",
    "gamma_dot",
    "status",
    "solve_time_us",
    "sigma_min",
    "gamma_dot_cap",
    "envelope_cap",
    "tool_position",
    "tool_rotation",
)

try:
    from drfctl._kernels import keep_cycles as _keep_cycles
    from drfctl._kernels import pack_cycles as _pack_cycles
    from drfctl._kernels import send_cycles
except ImportError:  # not compiled: every batch packed field by field, and pickled to send
    _pack_cycles = _keep_cycles = send_cycles = None
# the kernel's layout
if (CycleState._fields, Command._fields, ScalerStep._fields) != (_STATE, _COMMAND, _STEP):
    _pack_cycles = _keep_cycles = send_cycles = None

#: set in a frame's size on a writer process's pipe: the frame is a packed batch of cycles
#: (:func:`frame_cycles`), not a pickled item
FRAME_CYCLES = 1 << 63
_HEADER = struct.Struct("!QQQ")  # the frame's size | FRAME_CYCLES, its cycles, data bytes
_LENGTH = struct.Struct("!I")  # a status's UTF-8 bytes


class BatchColumns(NamedTuple):
    """A batch of cycles column by column, what its messages are encoded from: per cycle (a
    list, each value as the row had it) the state's k, t [s], gamma [s], override [-], the
    command's u, u_f, e_gamma [s], gamma_ref [s], gamma_dot_ref [-], the step's gamma_dot
    [-], status, solve_time_us [us], sigma_min, gamma_dot_cap and envelope_cap; (N, n)
    arrays q [rad], qdot_prev [rad/s], qddot_prev [rad/s^2] and the step's qdot [rad/s];
    the desired poses (positions (N, 3) [m], rotations (N, 3, 3)) where every row had its
    own, else None; the tool poses the scaler reported (the same), else None."""

    k: list[Any]
    t: list[Any]
    gamma: list[Any]
    override: list[Any]
    u: list[Any]
    u_f: list[Any]
    e_gamma: list[Any]
    gamma_ref: list[Any]
    gamma_dot_ref: list[Any]
    gamma_dot: list[Any]
    status: list[Any]
    solve_time_us: list[Any]
    sigma_min: list[Any]
    gamma_dot_cap: list[Any]
    envelope_cap: list[Any]
    q: np.ndarray
    qdot_prev: np.ndarray
    qddot_prev: np.ndarray
    qdot: np.ndarray
    desired: tuple[np.ndarray, np.ndarray] | None
    reported: tuple[np.ndarray, np.ndarray] | None

    @classmethod
    def of(cls, rows: list[Row]) -> BatchColumns:
        """The columns of a batch of rows."""
        states, cmds, poses = zip(*rows, strict=True)
        steps = [c.step for c in cmds]
        desired = None
        if all(p is not None for p in poses):
            desired = (np.array([p.position for p in poses]), np.array([p.rotation for p in poses]))
        return cls(
            [s.k for s in states],
            [s.t for s in states],
            [s.gamma for s in states],
            [s.override for s in states],
            [c.u for c in cmds],
            [c.u_f for c in cmds],
            [c.e_gamma for c in cmds],
            [c.gamma_ref for c in cmds],
            [c.gamma_dot_ref for c in cmds],
            [p.gamma_dot for p in steps],
            [p.status for p in steps],
            [p.solve_time_us for p in steps],
            [p.sigma_min for p in steps],
            [p.gamma_dot_cap for p in steps],
            [p.envelope_cap for p in steps],
            np.array([s.q for s in states]),
            np.array([s.qdot_prev for s in states]),
            np.array([s.qddot_prev for s in states]),
            np.array([p.qdot for p in steps]),
            desired,
            reported_tool_poses(steps),
        )


@dataclass(frozen=True)
class PackedRows:
    """A batch of cycles packed field by field: the scalars as tuples (their types kept),
    the joint vectors as one flat array each (100 cycles pickle in ~190 us this way, ~460 us
    as arrays of rows, ~2 ms as the objects)."""

    state: list[tuple[Any, ...]]  # k, t [s], gamma [s], gamma_dot_prev [-], override [-]
    q: np.ndarray  # (N n,) [rad]
    qdot_prev: np.ndarray  # (N n,) [rad/s]
    qddot_prev: np.ndarray  # (N n,) [rad/s^2]
    outer: list[tuple[Any, ...]]  # u, u_f, e_gamma [s], gamma_ref [s], gamma_dot_ref
    step: list[tuple[Any, ...]]  # gamma_dot, status, solve_time_us, sigma_min, caps
    qdot: np.ndarray  # (N n,) [rad/s]

    @classmethod
    def of(cls, rows: list[Row]) -> PackedRows:
        states = [r[0] for r in rows]
        cmds = [r[1] for r in rows]
        steps = [c.step for c in cmds]
        return cls(
            [(s.k, s.t, s.gamma, s.gamma_dot_prev, s.override) for s in states],
            np.concatenate([s.q for s in states]),
            np.concatenate([s.qdot_prev for s in states]),
            np.concatenate([s.qddot_prev for s in states]),
            [c[1:] for c in cmds],
            [
                (
                    p.gamma_dot,
                    p.status,
                    p.solve_time_us,
                    p.sigma_min,
                    p.gamma_dot_cap,
                    p.envelope_cap,
                )
                for p in steps
            ],
            np.concatenate([p.qdot for p in steps]),
        )

    def __len__(self) -> int:
        return len(self.state)

    def first(self) -> tuple[int, float, np.ndarray]:
        """The first cycle's k, gamma [s] and q [rad]."""
        k, _, gamma, *_ = self.state[0]
        return k, gamma, self.q[: len(self.q) // len(self)].copy()

    def last(self) -> tuple[int, float]:
        """The last cycle's k and gamma [s]."""
        k, _, gamma, *_ = self.state[-1]
        return k, gamma

    def columns(self) -> BatchColumns:
        """The cycles' columns (the desired poses None)."""
        shape = (len(self), -1)
        k, t, gamma, _, override = (list(c) for c in zip(*self.state, strict=True))
        outer = [list(c) for c in zip(*self.outer, strict=True)]
        gd, status, solve, sigma, cap, env = (list(c) for c in zip(*self.step, strict=True))
        q, qdot_prev, qddot_prev, qdot = (
            a.reshape(shape) for a in (self.q, self.qdot_prev, self.qddot_prev, self.qdot)
        )
        return BatchColumns(
            k, t, gamma, override, *outer, gd, status, solve, sigma, cap, env,
            q, qdot_prev, qddot_prev, qdot, None, None,
        )  # fmt: skip


@dataclass(frozen=True)
class PackedCycles:
    """A batch of cycles in one float64 buffer (``pack_cycles``' layout): per cycle k, t [s],
    gamma [s], gamma_dot_prev, override, u, u_f, e_gamma [s], gamma_ref [s], gamma_dot_ref,
    gamma_dot, solve_time_us [us], sigma_min, gamma_dot_cap, envelope_cap, then q [rad],
    qdot_prev [rad/s], qddot_prev [rad/s^2], qdot [rad/s] (n each); ``statuses``: each
    step's status text; ``poses``: the desired poses and those of the tool the scaler
    reported, 24 values a cycle (each a position [m] and its rotation matrix's rows), or
    None (a batch sent: the writer computes them); ``reported``: whether every step
    reported its tool pose (else its values are zeros)."""

    data: bytes
    statuses: list[str]
    poses: bytes | None = None
    reported: bool = False

    def __len__(self) -> int:
        return len(self.statuses)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # as a tuple of its fields: half a dataclass's pickling time (2.2 against 4.7 us)
        return PackedCycles, (self.data, self.statuses, self.poses, self.reported)

    def _values(self) -> np.ndarray:
        return np.frombuffer(self.data, dtype=np.float64).reshape(len(self), -1)

    def first(self) -> tuple[int, float, np.ndarray]:
        """The first cycle's k, gamma [s] and q [rad]."""
        row = self._values()[0]
        n = (len(row) - SCALARS) // 4
        return int(row[0]), float(row[2]), row[SCALARS : SCALARS + n].copy()

    def last(self) -> tuple[int, float]:
        """The last cycle's k and gamma [s]."""
        row = self._values()[-1]
        return int(row[0]), float(row[2])

    def columns(self) -> BatchColumns:
        """The cycles' columns: the same values and types as the rows'."""
        a = self._values()
        n = (a.shape[1] - SCALARS) // 4
        scalars = a[:, :SCALARS].T.tolist()
        k = a[:, 0].astype(np.int64).tolist()
        t, gamma, _, override, u, u_f, e, g_ref, gd_ref, gd, solve, sigma, cap, env = scalars[1:]
        q, qdot_prev, qddot_prev, qdot = (
            a[:, SCALARS + i * n : SCALARS + (i + 1) * n].copy() for i in range(4)
        )
        desired = reported = None
        if self.poses is not None:
            p = np.frombuffer(self.poses, dtype=np.float64).reshape(len(self), 2, 12)
            desired = (p[:, 0, :3].copy(), p[:, 0, 3:].reshape(-1, 3, 3).copy())
            if self.reported:
                reported = (p[:, 1, :3].copy(), p[:, 1, 3:].reshape(-1, 3, 3).copy())
        return BatchColumns(
            k, t, gamma, override, u, u_f, e, g_ref, gd_ref, gd, list(self.statuses), solve,
            sigma, cap, env, q, qdot_prev, qddot_prev, qdot, desired, reported,
        )  # fmt: skip


Batch = list[Row] | PackedRows | PackedCycles  # a batch of cycles in any of its forms


def columns(batch: Batch) -> BatchColumns:
    """The columns of a batch in any form."""
    return BatchColumns.of(batch) if isinstance(batch, list) else batch.columns()


def first(batch: Batch) -> tuple[int, float, np.ndarray]:
    """The first cycle's k, gamma [s] and q [rad] (a copy) of a batch in any form."""
    if isinstance(batch, list):
        state = batch[0][0]
        return state.k, state.gamma, state.q.copy()
    return batch.first()


def last(batch: Batch) -> tuple[int, float]:
    """The last cycle's k and gamma [s] of a batch in any form."""
    if isinstance(batch, list):
        state = batch[-1][0]
        return state.k, state.gamma
    return batch.last()


def pack(rows: list[Row], n: int) -> PackedCycles | PackedRows:
    """``rows`` (of a robot of ``n`` joints, without their desired poses) packed to send: in
    one buffer where the compiled packer takes them, else field by field."""
    if _pack_cycles is not None:
        packed = _pack_cycles(rows, n)
        if packed is not None:
            return PackedCycles(*packed)
    return PackedRows.of(rows)


def keep_into(kept: list[Batch], rows: list[Row], n: int) -> bool:
    """``rows`` packed as :func:`keep` packs them, appended to ``kept`` and emptied, in one
    compiled call (``keep_cycles``: nothing runs between taking the rows and keeping them,
    so a signal cannot come between); False (nothing done) where it is not built or the
    rows are not of the packed layout."""
    return _keep_cycles is not None and _keep_cycles(kept, rows, n, PackedCycles)


def frame_cycles(packed: PackedCycles) -> bytes:
    """A packed batch without poses framed for a writer process's pipe, as the compiled
    ``send_cycles`` frames the rows it packs (this is its reference): the payload's size
    [bytes] with :data:`FRAME_CYCLES` set, the cycles, the data's size, the data, then each
    status's UTF-8 bytes after their length (big-endian sizes)."""
    texts = [status.encode() for status in packed.statuses]
    tail = b"".join(_LENGTH.pack(len(text)) + text for text in texts)
    size = _HEADER.size - 8 + len(packed.data) + len(tail)
    return _HEADER.pack(size | FRAME_CYCLES, len(texts), len(packed.data)) + packed.data + tail


def unframe_cycles(payload: bytes) -> PackedCycles:
    """A :func:`frame_cycles` frame's payload (what follows its size) as the packed batch;
    ValueError where it is not of that layout."""
    count, data_bytes = struct.unpack_from("!QQ", payload)
    end = 16 + data_bytes
    data, statuses = payload[16:end], []
    for _ in range(count):
        (length,) = _LENGTH.unpack_from(payload, end)
        statuses.append(payload[end + 4 : end + 4 + length].decode())
        end += 4 + length
    if end != len(payload) or len(data) != data_bytes or (count and data_bytes % (8 * count)):
        raise ValueError("a frame of cycles not of its layout")
    return PackedCycles(data, statuses)


def keep(rows: list[Row], n: int) -> PackedCycles | list[Row]:
    """``rows`` (of a robot of ``n`` joints, with their desired poses) to keep for after the
    loop: in one buffer with their poses (and the tool poses their steps reported) where the
    compiled packer takes them, else as they are."""
    if _pack_cycles is not None:
        packed = _pack_cycles(rows, n, True)
        if packed is not None:
            return PackedCycles(*packed)
    return rows
