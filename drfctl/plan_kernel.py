"""The simulated planner in one flat array, for its setpoints in one compiled call.

:class:`~drfctl.planner.Planner` asks x_d(gamma) one to three times a control cycle; in
Python that is ten calls through the timing law, the curve and the orientation spline and
about 9 us, in ``planner_motion`` (``drfctl/_kernels.c``) one call with the same scalar
operations (the same bits). :func:`flatten` writes the layout that kernel reads; a path
with a move it does not know (a :class:`~drfctl.path.Polyline`) is not flattened, and its
planner keeps to Python.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from drfctl.path import Arc, CartesianPath, Line

if TYPE_CHECKING:  # the planner imports this module
    from drfctl.planner import Trapezoid

try:  # the compiled setpoint (hatch_build.py builds it at install)
    from drfctl._kernels import planner_motion
except ImportError:  # pragma: no cover - a source tree without the build step
    planner_motion = None


class FlatPlan(NamedTuple):
    """A planner as ``planner_motion`` reads it.

    data: the flat layout (see ``drfctl/_kernels.c``); rotations: each orientation piece's
    start rotation, every move's in order (the very arrays of the path); turns: whether each
    piece turns (else its rotation is the start one, unchanged).
    """

    data: np.ndarray
    rotations: tuple[np.ndarray, ...]
    turns: tuple[bool, ...]


def flatten(path: CartesianPath, starts: list[float], profiles: list[Trapezoid]) -> FlatPlan | None:
    """The layout of ``path`` with its timing law's move ``starts`` [s] (the last t_end)
    and trapezoid ``profiles``; None without the compiled kernel or for a move other than
    a line or an arc."""
    if planner_motion is None or not all(isinstance(m.curve, Line | Arc) for m in path.moves):
        return None
    n_moves = len(path.moves)
    head = [float(n_moves), *starts]
    blocks: list[list[float]] = []
    rotations: list[np.ndarray] = []
    turns: list[bool] = []
    offset = len(head) + n_moves
    offsets = []
    for move, prof in zip(path.moves, profiles, strict=True):
        curve, orient = move.curve, move.orientation
        block = [prof.t_acc, prof.t_total, prof.v_peak, prof.accel, prof.length]
        if isinstance(curve, Arc):
            frame = (curve.center, curve.u, curve.w)
            block += [1.0, curve.radius, *(x for v in frame for x in v.tolist())]
        else:  # the direction is the tangent everywhere
            block += [0.0, *curve.p0.tolist(), *curve.tangent(0.0).tolist(), 0.0, 0.0, 0.0, 0.0]
        block += [float(len(rotations)), float(len(orient.ells)), *orient.ells]
        for i in range(len(orient.ells) - 1):
            log, turning = orient.piece_log(i)
            block += [float(turning), *log.tolist(), *orient.piece_rate(i)]
            rotations.append(orient.rotations[i])
            turns.append(turning)
        offsets.append(float(offset))
        offset += len(block)
        blocks.append(block)
    data = np.array(head + offsets + [x for block in blocks for x in block], dtype=float)
    return FlatPlan(data, tuple(rotations), tuple(turns))
