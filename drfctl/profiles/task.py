"""Task profiles: TOML text into a checked :class:`~drfctl.task.TaskProfile`."""

from __future__ import annotations

from pathlib import Path

from drfctl.profiles.registry import read_file, resolve
from drfctl.profiles.table import Table, read_toml
from drfctl.rotations import euler_xyz_deg
from drfctl.task import MoveSpec, Pose, TaskProfile

_KEYS = ("name", "description", "robot", "plane", "poses", "start", "moves", "t_end")
PLANES = ("xy", "yz", "xz")


def load_task_text(text: str, source: str = "<task profile>") -> TaskProfile:
    """A task from its profile's TOML ``text``; errors name ``source``.

    Poses are x, y, z [m] and intrinsic XYZ Euler angles [deg]; ``t_end`` [s].
    """
    t = Table(source, read_toml(text, source), keys=_KEYS)
    name = t.str("name")
    description = t.str("description", "")
    robot = t.str("robot", "")
    plane = t.str("plane", "xy")
    t_end = t.number("t_end", positive=True) if "t_end" in t.table else None
    if plane not in PLANES:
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
        mt = Table(source, m, f"moves[{i}].", ("type", "to", "via"))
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
        name, description, robot, plane, start, poses, tuple(moves), source, t_end, text
    )


def load_task(name_or_path: str | Path) -> TaskProfile:
    """A task from a bundled profile's name or a TOML path."""
    path = resolve("task", name_or_path)
    return load_task_text(read_file(path), str(path))
