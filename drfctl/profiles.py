"""Robot, task and scaling profiles: TOML files, validated once on load.

Every fault is a :class:`~drfctl.errors.ProfileError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.metadata
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drfctl.errors import ProfileError, UnknownProfileError
from drfctl.robot import JointLimits, Robot, load_model
from drfctl.rotations import euler_xyz_deg

_KINDS = {"robot": ".", "task": "tasks", "scaling": "scaling"}


def profiles_dir() -> Path:
    """Folder of the bundled profiles: inside the installed wheel, or the repo's ``profiles/``."""
    installed = Path(__file__).parent / "_profiles"
    return installed if installed.is_dir() else Path(__file__).parent.parent / "profiles"


def bundled(kind: str) -> dict[str, Path]:
    """Bundled profiles of one kind (``robot``, ``task``, ``scaling``) by name."""
    folder = profiles_dir() / _KINDS[kind]
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def resolve(kind: str, name_or_path: str | Path) -> Path:
    """A bundled profile name or a path to a TOML file, as a path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ProfileError(path, None, "no such file")
        return path
    found = bundled(kind)
    if str(name_or_path) in found:
        return found[str(name_or_path)]
    raise UnknownProfileError(kind, str(name_or_path), list(found))


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(path, None, f"malformed TOML: {exc}") from None
    except OSError as exc:
        raise ProfileError(path, None, f"cannot read: {exc.strerror}") from None


class _Table:
    """Typed, checked access to one TOML table; :meth:`done` rejects unknown keys."""

    def __init__(
        self, source: Path | str, table: Any, prefix: str = "", keys: tuple[str, ...] = ()
    ) -> None:
        self.source = source
        self.prefix = prefix
        self.keys = set(keys)  # the keys this table may hold, when known up front
        if not isinstance(table, dict):
            raise ProfileError(source, prefix.rstrip(".") or None, "must be a table")
        self.table = table
        self.used: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def error(self, key: str, reason: str) -> ProfileError:
        return ProfileError(self.source, self._key(key), reason)

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                # a misspelt key is the fault to report, not the key it hides
                strangers = [k for k in self.table if k not in self.used | self.keys]
                close = difflib.get_close_matches(key, strangers, n=1)
                if close:
                    raise self.error(close[0], f"unknown key (did you mean {key!r}?)")
                raise self.error(key, "missing")
            return default
        return self.table[key]

    def str(self, key: str, default: Any = ...) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {value!r}")
        return value

    def number(
        self,
        key: str,
        default: Any = ...,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
    ) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"must be a number, got {value!r}")
        if integer and (not float(value).is_integer()):
            raise self.error(key, f"must be a whole number, got {value!r}")
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise self.error(key, f"must be >= 0, got {value!r}")
        return float(value)

    def vector(self, key: str, n: int | None = None, *, positive: bool = False) -> np.ndarray:
        value = self.raw(key)
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise self.error(key, f"must be a list of numbers, got {value!r}")
        if n is not None and len(value) != n:
            raise self.error(key, f"must have {n} values, got {len(value)}")
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise self.error(key, "values must be finite")
        if positive and np.any(arr <= 0):
            raise self.error(key, f"values must be > 0, got {value!r}")
        return arr

    def sub(self, key: str, keys: tuple[str, ...] = ()) -> _Table:
        return _Table(self.source, self.raw(key), f"{self._key(key)}.", keys)

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            close = difflib.get_close_matches(unknown[0], sorted(self.used | self.keys), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.error(unknown[0], f"unknown key{hint}")


# ---------------------------------------------------------------- robot


PACKAGE_SCHEME = "package://"
_LIMIT_KEYS = ("q_min", "q_max", "qdot_max", "qddot_max", "qdddot_max")


def resolve_urdf(source: Path, ref: str) -> Path:
    """A profile's ``urdf``: a path relative to the profile, or ``package://DIST/PATH``.

    ``package://DIST/PATH`` is the file PATH inside the installed Python distribution DIST
    (e.g. ``package://example-robot-data/robots/panda_description/urdf/panda.urdf``), so a
    URDF shipped in a wheel is found offline wherever the wheel put it.
    """
    if not ref.startswith(PACKAGE_SCHEME):
        return source.parent / ref
    dist_name, _, inner = ref.removeprefix(PACKAGE_SCHEME).partition("/")
    try:
        dist = importlib.metadata.distribution(dist_name)
    except importlib.metadata.PackageNotFoundError:
        raise ProfileError(
            source,
            "urdf",
            f"{ref}: package {dist_name!r} is not installed (pip install {dist_name})",
        ) from None
    for f in dist.files or ():
        if f.as_posix() == inner or f.as_posix().endswith("/" + inner):
            return Path(str(dist.locate_file(f)))
    raise ProfileError(source, "urdf", f"{ref}: no file {inner!r} in package {dist_name!r}")


def load_robot(name_or_path: str | Path, urdf_override: Path | None = None) -> Robot:
    """Load a robot profile (bundled name or TOML path) into a :class:`Robot`.

    ``urdf_override`` replaces the profile's URDF file (a run log's embedded copy).
    Position and velocity limits the profile leaves out are taken from the URDF.
    """
    path = resolve("robot", name_or_path)
    t = _Table(
        path,
        read_toml(path),
        keys=(
            "name",
            "description",
            "urdf",
            "tool_frame",
            "joints",
            "locked",
            "q_seed",
            "q_posture",
            "limits",
        ),
    )
    name = t.str("name")
    t.str("description", "")
    urdf_ref = t.str("urdf")
    urdf = urdf_override if urdf_override is not None else resolve_urdf(path, urdf_ref)
    if not urdf.is_file():
        raise t.error("urdf", f"file not found: {urdf}")
    tool_frame = t.str("tool_frame")
    joints = t.raw("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise t.error("joints", "must be a non-empty list of joint names")
    n = len(joints)
    locked_t = t.sub("locked") if "locked" in t.table else None
    locked = {k: locked_t.number(k) for k in list(locked_t.table)} if locked_t else {}
    model, stated = load_model(urdf, joints, locked, source=path)
    q_seed = t.vector("q_seed", n)
    q_posture = t.vector("q_posture", n) if "q_posture" in t.table else None
    lt = t.sub("limits", _LIMIT_KEYS) if "limits" in t.table else _Table(path, {}, "limits.")

    def limit(key: str, from_urdf: np.ndarray | None, **kw: bool) -> np.ndarray:
        """The profile's value of ``key``, else the URDF's (None: URDF has no such limit)."""
        if key in lt.table:
            return lt.vector(key, n, **kw)
        if from_urdf is None:
            raise lt.error(key, "missing, and the URDF format has no such limit")
        missing = [j for j, v in zip(joints, from_urdf, strict=True) if np.isnan(v)]
        if missing:
            raise lt.error(key, f"missing, and the URDF has none for {', '.join(missing)}")
        return from_urdf

    q_min = limit("q_min", stated.q_min)
    q_max = limit("q_max", stated.q_max)
    qdot_max = limit("qdot_max", stated.qdot_max, positive=True)
    qddot_max = limit("qddot_max", None, positive=True)
    jerk = lt.vector("qdddot_max", n, positive=True) if "qdddot_max" in lt.table else None
    lt.done()
    limits = JointLimits(q_min, q_max, qdot_max, qddot_max, jerk)
    bad = np.flatnonzero(limits.q_min >= limits.q_max)
    if bad.size:
        i = int(bad[0])
        raise lt.error("q_min", f"{joints[i]}: q_min {limits.q_min[i]} >= q_max {limits.q_max[i]}")
    t.done()
    robot = Robot(name, model, urdf, tool_frame, limits, q_seed, q_posture, source=path)
    if not robot.within_limits(q_seed):
        raise t.error("q_seed", "outside the joint position limits")
    if q_posture is not None and not robot.within_limits(q_posture):
        raise t.error("q_posture", "outside the joint position limits")
    return robot


# ---------------------------------------------------------------- task


@dataclass(frozen=True)
class Pose:
    """A named Cartesian pose: position [m] and rotation matrix."""

    name: str
    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class MoveSpec:
    """One move of a task: ``line`` to a pose, or circular ``arc`` through ``via`` to a pose."""

    kind: str
    to: str
    via: str | None = None


@dataclass(frozen=True)
class TaskProfile:
    """A task: start pose, then moves that each end at rest (point to point)."""

    name: str
    description: str
    robot: str
    plane: str
    start: str
    poses: dict[str, Pose]
    moves: tuple[MoveSpec, ...]
    source: str
    t_end: float | None = None  # [s] default nominal duration, if the task gives one


def load_task(name_or_path: str | Path) -> TaskProfile:
    """Load and check a task profile (bundled name or TOML path)."""
    path = resolve("task", name_or_path)
    t = _Table(
        path,
        read_toml(path),
        keys=("name", "description", "robot", "plane", "poses", "start", "moves", "t_end"),
    )
    name = t.str("name")
    description = t.str("description", "")
    robot = t.str("robot", "")
    plane = t.str("plane", "xy")
    t_end = t.number("t_end", positive=True) if "t_end" in t.table else None
    if plane not in ("xy", "yz", "xz"):
        raise t.error("plane", f"must be one of xy, yz, xz, got {plane!r}")
    pt = t.sub("poses")
    poses: dict[str, Pose] = {}
    for key in list(pt.table):
        v = pt.vector(key, 6)
        poses[key] = Pose(key, v[:3].copy(), euler_xyz_deg(v[3:]))
    if not poses:
        raise t.error("poses", "no poses")
    start = t.str("start")
    if start not in poses:
        raise t.error("start", f"unknown pose {start!r}; poses are {list(poses)}")
    raw_moves = t.raw("moves")
    if not isinstance(raw_moves, list) or not raw_moves:
        raise t.error("moves", "must be a non-empty array of tables [[moves]]")
    moves: list[MoveSpec] = []
    for i, m in enumerate(raw_moves):
        mt = _Table(path, m, f"moves[{i}].", ("type", "to", "via"))
        kind = mt.str("type")
        if kind not in ("line", "arc"):
            raise mt.error("type", f"must be 'line' or 'arc', got {kind!r}")
        to = mt.str("to")
        via = mt.str("via") if kind == "arc" else None
        for key, ref in (("to", to), ("via", via)):
            if ref is not None and ref not in poses:
                raise mt.error(key, f"unknown pose {ref!r}; poses are {list(poses)}")
        mt.done()
        moves.append(MoveSpec(kind, to, via))
    t.done()
    return TaskProfile(
        name, description, robot, plane, start, poses, tuple(moves), str(path), t_end
    )


# ---------------------------------------------------------------- scaling


@dataclass(frozen=True)
class ScalingParams:
    """Parameters of the planner, the QP (2)-(5) and the DRF loop (6)-(7).

    Units: T [s]; planner_v_max [m/s]; planner_a_max [m/s^2]; K_track [1/s];
    track_accel [m/s^2]; track_alpha [rad/s^2]; Q_pos [1/m^2];
    Q_rot [1/rad^2]; R [-]; damping [s^2/rad^2]; gamma_dot_min/max [-];
    gamma_dot_below_u: 1 to bound gamma_dot by u (Fig. 2), 0 by gamma_dot_max only;
    K [1/s]; Ki [1/s^2]; Kd [-]; Kf [1/s]; Ff [samples]; rest_qdot [rad/s];
    solve_budget_us [us]: a QP solve slower than this is not used (0: no budget);
    singular_sigma [-]: below this smallest singular value of J a cycle is near singular
    and damped up to singular_damping [s^2/rad^2] more;
    posture_weight [s^2/rad^2], posture_gain [1/s]: for robots with more than six joints,
    the weight of the null-space posture term and its gain per unit of gamma_dot;
    timeout_factor [-];
    envelope_K [1/s]: DRF's proportional gain for method ``envelope``; envelope_margin [-]:
    the envelope plans with (1 - margin) of the velocity and acceleration limits;
    envelope_override_decel: 1 to approach a lower speed override at the path-feasible
    deceleration instead of capping gamma_dot at it from the cycle it drops (0);
    second_order: 1 to include Jdot qdot T^2 / 2 in the QP's one-step prediction.
    """

    T: float = 0.002
    planner_v_max: float = 0.5
    planner_a_max: float = 2.5
    K_track: float = 50.0
    track_accel: float = 2.0
    track_alpha: float = 20.0
    Q_pos: float = 1.0e8
    Q_rot: float = 1.0e6
    R: float = 1.0
    damping: float = 1.0e-6
    gamma_dot_min: float = 0.0
    gamma_dot_max: float = 2.0
    gamma_dot_below_u: int = 1
    K: float = 0.1  # Section IV
    Ki: float = 0.0
    Kd: float = 0.0
    Kf: float = 100.0  # Section IV
    Ff: int = 125  # Section IV
    rest_qdot: float = 1.0e-4
    solve_budget_us: float = 0.0
    singular_sigma: float = 0.02
    singular_damping: float = 10.0
    posture_weight: float = 1.0
    posture_gain: float = 5.0
    timeout_factor: float = 10.0
    envelope_K: float = 5.0
    envelope_margin: float = 0.02
    envelope_override_decel: int = 0
    second_order: int = 0

    def as_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)


# key -> (positive, nonnegative, integer); keys not listed may be any finite number
_SCALING_RULES: dict[str, tuple[bool, bool, bool]] = {
    "T": (True, False, False),
    "planner_v_max": (True, False, False),
    "planner_a_max": (True, False, False),
    "K_track": (True, False, False),
    "track_accel": (True, False, False),
    "track_alpha": (True, False, False),
    "Q_pos": (True, False, False),
    "Q_rot": (False, True, False),
    "R": (True, False, False),
    "damping": (False, True, False),
    "gamma_dot_min": (False, True, False),
    "gamma_dot_max": (True, False, False),
    "gamma_dot_below_u": (False, True, True),
    "K": (False, True, False),
    "Ki": (False, True, False),
    "Kd": (False, True, False),
    "Kf": (False, True, False),
    "Ff": (True, False, True),
    "rest_qdot": (True, False, False),
    "solve_budget_us": (False, True, False),
    "singular_sigma": (True, False, False),
    "singular_damping": (False, True, False),
    "posture_weight": (False, True, False),
    "posture_gain": (False, True, False),
    "timeout_factor": (True, False, False),
    "envelope_K": (False, True, False),
    "envelope_margin": (False, True, False),
    "envelope_override_decel": (False, True, True),
    "second_order": (False, True, True),
}


def check_scaling(source: Path | str, values: dict[str, Any]) -> ScalingParams:
    t = _Table(source, values, keys=tuple(_SCALING_RULES))
    kwargs: dict[str, Any] = {}
    for key, (positive, nonneg, integer) in _SCALING_RULES.items():
        if key in values:
            v = t.number(key, positive=positive, nonnegative=nonneg, integer=integer)
            kwargs[key] = int(v) if integer else v
    t.done()
    params = ScalingParams(**kwargs)
    if params.gamma_dot_max < 1.0:
        raise ProfileError(source, "gamma_dot_max", "must be >= 1 (the nominal speed ratio)")
    if params.gamma_dot_min >= 1.0:
        raise ProfileError(source, "gamma_dot_min", "must be < 1")
    if params.gamma_dot_below_u not in (0, 1):
        raise ProfileError(source, "gamma_dot_below_u", "must be 0 or 1")
    if not params.envelope_margin < 0.5:
        raise ProfileError(source, "envelope_margin", "must be < 0.5")
    if params.envelope_override_decel not in (0, 1):
        raise ProfileError(source, "envelope_override_decel", "must be 0 or 1")
    if params.second_order not in (0, 1):
        raise ProfileError(source, "second_order", "must be 0 or 1")
    if params.timeout_factor < 1.0:
        raise ProfileError(source, "timeout_factor", "must be >= 1")
    return params


def parse_override(text: str) -> tuple[str, float]:
    """Parse one ``--set key=value`` item."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ProfileError("--set", text, "expected key=value")
    if key not in _SCALING_RULES:
        raise ProfileError("--set", key, f"unknown key; keys are {', '.join(_SCALING_RULES)}")
    try:
        return key, float(value)
    except ValueError:
        raise ProfileError("--set", key, f"not a number: {value!r}") from None


def load_scaling(name_or_path: str | Path = "paper", overrides: list[str] = ()) -> ScalingParams:
    """Load a scaling profile and apply ``key=value`` overrides (checked like the file)."""
    path = resolve("scaling", name_or_path)
    values = read_toml(path)
    params = check_scaling(path, values)  # the file alone must be valid
    if overrides:
        merged = dict(values)
        merged.update(parse_override(o) for o in overrides)
        params = check_scaling("--set", merged)
    return params
