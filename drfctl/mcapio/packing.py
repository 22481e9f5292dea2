"""A batch of the run log's cycles packed to send to its writer process.

The control loop hands its logger each cycle as a row (the cycle's state, its command, and
the desired pose or None); a writer process is sent each batch of rows packed (pickled and
written to a pipe on the loop's thread), so the packing is what a streamed log costs the
loop. :func:`pack` packs the rows with the compiled ``pack_cycles`` into one float64 buffer
(:class:`PackedCycles`, ~0.3 us a cycle) where every value is of the type that layout
restores exactly (an int k, float scalars, float64 joint vectors), else field by field
(:class:`PackedRows`, every type kept, ~3 us a cycle with its pickling). Either gives the
rows back without the desired poses (they are not sent: the writer computes them from its
copy of the stream, the same numbers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from drfctl.planner import Pose
from drfctl.scaling.base import Command, CycleState, ScalerStep

Row = tuple[CycleState, Command, Pose | None]  # a cycle, and the desired pose at its gamma

SCALARS = 15  # per cycle, before the joint vectors: see PackedCycles
# the tuple indices drfctl/_kernels.c's pack_cycles reads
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
    from drfctl._kernels import pack_cycles as _pack_cycles
except ImportError:  # not compiled: every batch packed field by field
    _pack_cycles = None
if Command._fields != _COMMAND or ScalerStep._fields != _STEP:  # the kernel's layout
    _pack_cycles = None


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

    def rows(self) -> list[Row]:
        """The cycles again (the desired poses None)."""
        shape = (len(self.state), -1)
        q, qdot_prev, qddot_prev, qdot = (
            a.reshape(shape) for a in (self.q, self.qdot_prev, self.qddot_prev, self.qdot)
        )
        out = []
        for i, ((k, t, gamma, gdp, ov), outer, (gd, status, *rest)) in enumerate(
            zip(self.state, self.outer, self.step, strict=True)
        ):
            state = CycleState(k, t, q[i], qdot_prev[i], gamma, gdp, qddot_prev[i], ov)
            step = ScalerStep(qdot[i], gd, status, *rest)
            out.append((state, Command(step, *outer), None))
        return out


@dataclass(frozen=True)
class PackedCycles:
    """A batch of cycles in one float64 buffer (``pack_cycles``' layout): per cycle k, t [s],
    gamma [s], gamma_dot_prev, override, u, u_f, e_gamma [s], gamma_ref [s], gamma_dot_ref,
    gamma_dot, solve_time_us [us], sigma_min, gamma_dot_cap, envelope_cap, then q [rad],
    qdot_prev [rad/s], qddot_prev [rad/s^2], qdot [rad/s] (n each); ``statuses``: each
    step's status text."""

    data: bytes
    statuses: list[str]

    def rows(self) -> list[Row]:
        """The cycles again (the same values and types; the desired poses None)."""
        a = np.frombuffer(self.data, dtype=np.float64).reshape(len(self.statuses), -1).copy()
        n = (a.shape[1] - SCALARS) // 4
        scalars = a[:, :SCALARS].tolist()
        q, qdot_prev, qddot_prev, qdot = (
            a[:, SCALARS + i * n : SCALARS + (i + 1) * n] for i in range(4)
        )
        out = []
        for i, (s, status) in enumerate(zip(scalars, self.statuses, strict=True)):
            k, t, gamma, gdp, ov, u, u_f, e, g_ref, gd_ref, gd, solve, sigma, cap, env = s
            state = CycleState(int(k), t, q[i], qdot_prev[i], gamma, gdp, qddot_prev[i], ov)
            step = ScalerStep(qdot[i], gd, status, solve, sigma, cap, env)
            out.append((state, Command(step, u, u_f, e, g_ref, gd_ref), None))
        return out


def pack(rows: list[Row], n: int) -> PackedCycles | PackedRows:
    """``rows`` (of a robot of ``n`` joints) packed to send: in one buffer where the
    compiled packer takes them, else field by field."""
    if _pack_cycles is not None:
        packed = _pack_cycles(rows, n)
        if packed is not None:
            return PackedCycles(*packed)
    return PackedRows.of(rows)
