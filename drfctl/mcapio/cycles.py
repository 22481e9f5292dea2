"""The run log's cycle message (``/drf/cycle``): one field table builds its JSON Schema,
writes each message from a batch of cycles, and parses logged messages back into columns.

A new log field is one :class:`Field` in :data:`FIELDS` (key, schema, values of a batch,
value when absent) and one attribute of :class:`CycleColumns`. Fields added after the first
logs (``override``, ``gamma_dot_cap``, ``qdddot``, ``envelope_cap``) have a value when
absent, so older logs still read. A value of :data:`OMIT` leaves the key out of the message
(one JSON type per field, which Foxglove's schema loader needs).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from drfctl.errors import McapFileError, McapMessageError
from drfctl.mcapio.foxglove import BOOLS, JSON_SCHEMA, NUM, POSE, VECN
from drfctl.mcapio.packing import BatchColumns
from drfctl.mcapio.schema_check import Check, compile_schema
from drfctl.record import ToolPoses
from drfctl.simulate import Trace

CYCLE_TOPIC = "/drf/cycle"
OMIT = object()  # a field value that leaves the key out of the message
LIMIT_NAMES = ("position", "velocity", "acceleration", "jerk")
MAX_JOINTS = 64  # a logged vector longer than this is refused
VECTOR_KEYS = ("q", "qdot", "qddot", "qdddot")  # one value per joint


class CycleBatch(NamedTuple):
    """A batch of cycles about to be written, with what is computed for all of them at once.

    ``columns``: the cycles' values (per cycle i: columns.k[i], ...); arrays with one row per
    cycle: qddot [rad/s^2], qdddot [rad/s^3], the desired positions x_d(gamma) [m], tool
    poses and errors, tool_quat and desired_quat (x, y, z, w), active (per limit name, the
    joints on a bound).
    """

    columns: BatchColumns
    qddot: np.ndarray
    qdddot: np.ndarray
    desired_positions: np.ndarray
    tool: ToolPoses
    tool_quat: np.ndarray
    desired_quat: np.ndarray
    active: dict[str, np.ndarray]
    singular_sigma: float


Column = Callable[[CycleBatch], list[Any]]


@dataclass(frozen=True)
class Field:
    """One key of the cycle message: its schema, its values in every cycle of a batch (one
    per cycle, in order; :data:`OMIT` for a cycle without the key), and the value a log
    without it reads as (``None``: required, a log without it is refused).

    A batch's messages are built column by column (:func:`cycle_messages`): each field's
    values at once from the batch's arrays, then one dict per cycle (6.5 us a cycle,
    against 11.1 us with each value taken per cycle and field; measured)."""

    key: str
    schema: dict[str, Any]
    column: Column
    missing: Any = None
    #: whether the column may hold OMIT (only such columns are scanned for it)
    omits: bool = False


def _finite_or_omit(values: list[Any]) -> list[Any]:
    """The values as floats, :data:`OMIT` where not finite."""
    array = np.asarray(values, dtype=float)
    floats = array.tolist()
    if np.isfinite(array).all():
        return floats
    return [x if math.isfinite(x) else OMIT for x in floats]


def _rows(array: np.ndarray) -> list[np.ndarray]:
    """The rows of a (N, ...) array, each a view (written as a JSON array)."""
    return list(array)


def _poses(positions: np.ndarray, quaternions: np.ndarray) -> list[dict[str, Any]]:
    return [{"position": p, "quaternion": q} for p, q in zip(positions, quaternions, strict=True)]


def _active(active: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    names = list(active)
    return [dict(zip(names, masks, strict=True)) for masks in zip(*active.values(), strict=True)]


def _num(description: str) -> dict[str, Any]:
    return {**NUM, "description": description}


FIELDS: tuple[Field, ...] = (
    Field("cycle", {"type": "integer"}, lambda b: b.columns.k),
    Field("t", _num("run time [s]"), lambda b: b.columns.t),
    Field("gamma", _num("path parameter, nominal time [s]"), lambda b: b.columns.gamma),
    Field("gamma_ref", _num("reference of gamma [s]"), lambda b: b.columns.gamma_ref),
    Field("gamma_dot", _num("commanded scaling variable [-]"), lambda b: b.columns.gamma_dot),
    Field("gamma_dot_ref", NUM, lambda b: b.columns.gamma_dot_ref),
    Field("u", _num("input to the scaler, eq. (6)"), lambda b: b.columns.u),
    Field("u_f", _num("saturation fly-wheel term, eq. (7)"), lambda b: b.columns.u_f),
    Field("e_gamma", _num("gamma_ref - gamma [s]"), lambda b: b.columns.e_gamma),
    Field(
        "override",
        _num("speed override of the safety system: allowed fraction of nominal speed [-]"),
        lambda b: b.columns.override,
        missing=1.0,
    ),
    Field(
        "gamma_dot_cap",
        _num(
            "upper bound on gamma_dot the scaler applied (override, u, gamma_dot_max, end "
            "of path) [-]; absent where the method has none"
        ),
        lambda b: _finite_or_omit(b.columns.gamma_dot_cap),
        missing=math.nan,
        omits=True,
    ),
    Field(
        "envelope_cap",
        _num("bound on gamma_dot from the look-ahead envelope [-]; absent without one"),
        lambda b: _finite_or_omit(b.columns.envelope_cap),
        missing=math.nan,
        omits=True,
    ),
    Field("q", {**VECN, "description": "joint positions [rad]"}, lambda b: _rows(b.columns.q)),
    Field(
        "qdot",
        {**VECN, "description": "commanded joint velocities [rad/s]"},
        lambda b: _rows(b.columns.qdot),
    ),
    Field(
        "qddot",
        {**VECN, "description": "joint accelerations of the cycle [rad/s^2]"},
        lambda b: _rows(b.qddot),
    ),
    Field(
        "qdddot",
        {**VECN, "description": "joint jerks of the cycle [rad/s^3]"},
        lambda b: _rows(b.qdddot),
        missing=math.nan,
    ),
    Field("tool_pose", POSE, lambda b: _poses(b.tool.positions, b.tool_quat)),
    Field(
        "desired_pose",
        {**POSE, "description": "x_d(gamma)"},
        lambda b: _poses(b.desired_positions, b.desired_quat),
    ),
    Field(
        "e_translation_m",
        _num("distance to the closest path point [m]"),
        lambda b: b.tool.errors.translation_m.tolist(),
    ),
    Field(
        "e_angle_rad",
        _num("angle to the path frame there [rad]"),
        lambda b: b.tool.errors.angle_rad.tolist(),
    ),
    Field(
        "active",
        {
            "type": "object",
            "description": "per limit, the joints whose command is on one of its bounds",
            "properties": dict.fromkeys(LIMIT_NAMES, BOOLS),
        },
        lambda b: _active(b.active),
        missing={},
    ),
    Field("qp_status", {"type": "string"}, lambda b: b.columns.status, missing=""),
    Field(
        "solve_time_us",
        _num("QP solve time [us]"),
        lambda b: b.columns.solve_time_us,
        missing=math.nan,
    ),
    Field(
        "sigma_min",
        _num("smallest singular value of the tool Jacobian; absent where not computed"),
        lambda b: _finite_or_omit(b.columns.sigma_min),
        missing=math.nan,
        omits=True,
    ),
    Field(
        "near_singular",
        {"type": "boolean", "description": "sigma_min below singular_sigma: extra damping"},
        lambda b: (np.asarray(b.columns.sigma_min, dtype=float) < b.singular_sigma).tolist(),
        missing=False,
    ),
)

CYCLE_SCHEMA: dict[str, Any] = {
    "$schema": JSON_SCHEMA,
    "title": "drfctl.Cycle",
    "description": "One control cycle of a drfctl run; state at the start of the cycle and "
    "the command of the cycle.",
    "type": "object",
    "properties": {f.key: f.schema for f in FIELDS},
    "required": [f.key for f in FIELDS if f.missing is None],
}


def cycle_messages(batch: CycleBatch) -> list[dict[str, Any]]:
    """The cycle messages of a batch, in order: every field's column at once, then one
    dict per cycle (keys in :data:`FIELDS` order), without the keys a cycle omits."""
    keys = [f.key for f in FIELDS]
    columns = [f.column(batch) for f in FIELDS]
    out = [dict(zip(keys, values, strict=True)) for values in zip(*columns, strict=True)]
    for f, column in zip(FIELDS, columns, strict=True):
        if f.omits:
            for msg, value in zip(out, column, strict=True):
                if value is OMIT:
                    del msg[f.key]
    return out


@dataclass(frozen=True)
class CycleColumns:
    """Logged cycle messages parsed back, one attribute per field of :data:`FIELDS`, one
    row per cycle: numbers as (N,) arrays (NaN for null), vectors as (N, n) arrays, poses as
    ``{"position": (N, 3), "quaternion": (N, 4)}``, ``active`` as per-limit (N, n) masks,
    ``qp_status`` as a list of strings."""

    cycle: np.ndarray
    t: np.ndarray
    gamma: np.ndarray
    gamma_ref: np.ndarray
    gamma_dot: np.ndarray
    gamma_dot_ref: np.ndarray
    u: np.ndarray
    u_f: np.ndarray
    e_gamma: np.ndarray
    override: np.ndarray
    gamma_dot_cap: np.ndarray
    envelope_cap: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    qdddot: np.ndarray
    tool_pose: dict[str, np.ndarray]
    desired_pose: dict[str, np.ndarray]
    e_translation_m: np.ndarray
    e_angle_rad: np.ndarray
    active: dict[str, np.ndarray]
    qp_status: list[str]
    solve_time_us: np.ndarray
    sigma_min: np.ndarray
    near_singular: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def trace(self, T: float, t_end: float) -> Trace:
        """The :class:`Trace` of the logged cycles, final state from the last command, as
        the closed loop computes it: q_N = q_{N-1} + qdot_{N-1} T."""
        q_final = self.q[-1] + self.qdot[-1] * T
        gamma_final = min(float(self.gamma[-1] + self.gamma_dot[-1] * T), t_end)
        return Trace(
            T=T,
            t_end=t_end,
            t=self.t,
            gamma=self.gamma,
            gamma_dot=self.gamma_dot,
            u=self.u,
            u_f=self.u_f,
            e_gamma=self.e_gamma,
            q=self.q,
            qdot=self.qdot,
            qddot=self.qddot,
            solve_us=self.solve_time_us,
            sigma_min=self.sigma_min,
            override=self.override,
            gamma_dot_cap=self.gamma_dot_cap,
            q_final=q_final,
            gamma_final=gamma_final,
            envelope_cap=self.envelope_cap,
        )


def _column(values: list[Any]) -> Any:
    """One field over every cycle: strings as a list, objects per key (a key some messages
    lack is filled like the others: NaN, False), numbers and vectors as float arrays."""
    known = [v for v in values if v is not None]
    first = known[0] if known else None
    if isinstance(first, str):
        return values
    if isinstance(first, dict):
        keys = dict.fromkeys(k for v in known for k in v)
        return {
            k: _column([v.get(k) if isinstance(v, dict) else None for v in values]) for k in keys
        }
    if isinstance(first, list):
        fill = [False if isinstance(x, bool) else math.nan for x in first]
        values = [v if isinstance(v, list) else fill for v in values]
    return np.array([math.nan if v is None else v for v in values], dtype=float)


def _nullable(f: Field) -> bool:
    """Logs of older versions wrote null where these fields have no value (NaN)."""
    return isinstance(f.missing, float) and math.isnan(f.missing)


CHECKS: tuple[tuple[Field, Check, bool], ...] = tuple(
    (f, compile_schema(f.schema), _nullable(f)) for f in FIELDS
)


def check_cycle(source: str, index: int, msg: Any, n_joints: int | None) -> int:
    """Check one cycle message against the field table: every required key, each value's
    type, shape and finiteness, one value per joint in every vector (``n_joints``, or as
    many as its ``q`` for the first); returns the number of joints. Faults are
    :class:`McapMessageError` naming the message and the field."""

    def fault(reason: str, key: str | None = None) -> McapMessageError:
        return McapMessageError(source, CYCLE_TOPIC, index, reason, key)

    if not isinstance(msg, dict):
        raise fault(f"must be a JSON object, got {type(msg).__name__}")
    for f, check, nullable in CHECKS:
        if f.key not in msg:
            if f.missing is None:
                raise fault(f"no {f.key!r} (a required field)")
            continue
        value = msg[f.key]
        if value is None and nullable:
            continue
        reason = check(value)
        if reason is not None:
            raise fault(reason, f.key)
    n = len(msg["q"]) if n_joints is None else n_joints
    if not 1 <= n <= MAX_JOINTS:
        raise fault(f"must have 1 to {MAX_JOINTS} values, got {n}", "q")
    for key in VECTOR_KEYS:
        value = msg.get(key)
        if isinstance(value, list) and len(value) != n:
            raise fault(f"has {len(value)} values, the log's cycles have {n} joints", key)
    for name, mask in msg.get("active", {}).items():
        if name not in LIMIT_NAMES:
            raise fault(f"unknown limit {name[:40]!r} (limits are {', '.join(LIMIT_NAMES)})")
        if len(mask) != n:
            raise fault(
                f"has {len(mask)} values, the log's cycles have {n} joints", f"active.{name}"
            )
    return n


def check_order(source: str, messages: list[dict[str, Any]]) -> None:
    """Cycles numbered 0, 1, 2, ... and run time increasing: a gap is cycles lost (a chunk
    deleted), a step back is cycles moved."""
    for i, m in enumerate(messages):
        if m["cycle"] != i:
            if i == 0:
                reason = f"the first cycle is {m['cycle']}, not 0 (cycles missing at the start)"
            elif m["cycle"] > i:
                reason = f"cycle {m['cycle']} follows cycle {i - 1} (cycles missing)"
            else:
                reason = f"cycle {m['cycle']} follows cycle {i - 1} (cycles out of order)"
            raise McapMessageError(source, CYCLE_TOPIC, i, reason, "cycle")
        if i and not m["t"] > messages[i - 1]["t"]:
            reason = f"run time {m['t']!r} s is not after the previous {messages[i - 1]['t']!r} s"
            raise McapMessageError(source, CYCLE_TOPIC, i, reason, "t")


def parse_cycles(source: str, messages: list[dict[str, Any]]) -> CycleColumns:
    """Columns of logged cycle messages, each checked first (:func:`check_cycle`,
    :func:`check_order`); a fault is a :class:`McapMessageError` naming the message."""
    if not messages:
        raise McapFileError(source, "the run log holds no cycles")
    n = None
    for i, m in enumerate(messages):
        n = check_cycle(source, i, m, n)
    check_order(source, messages)
    cols: dict[str, Any] = {}
    for f in FIELDS:
        cols[f.key] = _column([m.get(f.key, f.missing) for m in messages])
    if cols["qdddot"].ndim == 1:  # a log from before the jerk field
        cols["qdddot"] = np.full_like(cols["q"], math.nan)
    cols["cycle"] = cols["cycle"].astype(int)
    cols["near_singular"] = cols["near_singular"].astype(bool)
    cols["active"] = {k: v.astype(bool) for k, v in cols["active"].items()}
    return CycleColumns(**cols)


def check_table() -> None:
    """The field table and :class:`CycleColumns` name the same fields, in the same order."""
    names = [f.name for f in fields(CycleColumns)]
    keys = [f.key for f in FIELDS]
    if names != keys:
        raise TypeError(f"CycleColumns {names} and FIELDS {keys} differ")


check_table()
