"""The bundled profiles, listed and resolved (``drfctl profiles``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drfctl.errors import DrfctlError, UnknownProfileError
from drfctl.profiles import (
    KINDS,
    bundled,
    load_override,
    load_robot,
    load_scaling,
    load_task,
    read_file,
    read_toml,
)


def _description(path: Path) -> str:
    """A bundled profile's one-line ``description`` ("" if none)."""
    return read_toml(read_file(path), path).get("description", "")


def catalog() -> dict[str, list[dict[str, Any]]]:
    """Bundled robots (name, path, dof, urdf), tasks (name, path, robot), scaling,
    speed-override profiles and sweep specs. A robot whose URDF cannot be loaded here (its
    package not installed) is listed with dof and urdf null and the reason in ``error``."""
    robots = []
    for name, path in bundled("robot").items():
        entry: dict[str, Any] = {"name": name, "path": str(path)}
        try:
            robot = load_robot(path)
            entry |= {"dof": robot.dof, "urdf": str(robot.urdf_path)}
        except DrfctlError as exc:
            entry |= {"dof": None, "urdf": None, "error": str(exc)}
        entry["description"] = _description(path)
        robots.append(entry)
    tasks = []
    for name, path in bundled("task").items():
        task = load_task(path)
        tasks.append(
            {"name": name, "path": str(path), "robot": task.robot, "description": task.description}
        )
    scaling = [{"name": name, "path": str(path)} for name, path in bundled("scaling").items()]
    overrides = [
        {"name": name, "path": str(path), "description": _description(path)}
        for name, path in bundled("override").items()
    ]
    sweeps = [
        {"name": name, "path": str(path), "description": _description(path)}
        for name, path in bundled("sweep").items()
    ]
    return {
        "robots": robots,
        "tasks": tasks,
        "scaling": scaling,
        "overrides": overrides,
        "sweeps": sweeps,
    }


def _kind_of(text: dict[str, Any]) -> str:
    if "joints" in text:
        return "robot"
    if "moves" in text:
        return "task"
    if "grid" in text or "sample" in text:
        return "sweep"
    return "override" if "points" in text else "scaling"


def _robot_doc(path: Path) -> dict[str, Any]:
    r = load_robot(path)
    lim = r.limits
    raw = read_toml(read_file(path), path)
    return {
        "name": r.name,
        "description": raw.get("description", ""),
        "urdf": str(r.urdf_path),
        "tool_frame": r.tool_frame,
        "joints": r.joint_names,
        "locked": raw.get("locked"),
        "q_seed": r.q_seed.tolist(),
        "q_posture": None if r.q_posture is None else r.q_posture.tolist(),
        "limits": {
            "q_min": lim.q_min.tolist(),
            "q_max": lim.q_max.tolist(),
            "qdot_max": lim.qdot_max.tolist(),
            "qddot_max": lim.qddot_max.tolist(),
            "qdddot_max": None if lim.qdddot_max is None else lim.qdddot_max.tolist(),
        },
    }


def _task_doc(path: Path) -> dict[str, Any]:
    from drfctl.rotations import euler_xyz_deg_of

    t = load_task(path)
    written = read_toml(read_file(path), path).get("poses", {})  # checked by load_task
    return {
        "name": t.name,
        "description": t.description,
        "robot": t.robot,
        "plane": t.plane,
        "start": t.start,
        "t_end": t.t_end,
        "poses": {  # as written (the same rotations), or from the rotation matrix
            k: [float(v) for v in written[k]]
            if k in written
            else [*p.position.tolist(), *euler_xyz_deg_of(p.rotation).tolist()]
            for k, p in t.poses.items()
        },
        "moves": [
            {"type": m.kind, "via": m.via, "to": m.to} if m.via else {"type": m.kind, "to": m.to}
            for m in t.moves
        ],
    }


def show(name: str) -> dict[str, Any]:
    """A profile as drfctl resolves it: ``kind``, ``path`` and the values that are used,
    under the profile's own keys (a robot's limits filled in from its URDF, its URDF's path
    resolved; a task's poses as x, y, z [m] and XYZ Euler angles [deg], orientations
    included), so that :func:`show_toml` is itself a valid profile of that kind."""
    found = {kind: bundled(kind) for kind in KINDS}
    hits = [(kind, paths[name]) for kind, paths in found.items() if name in paths]
    if not hits and Path(name).is_file():
        hits = [(_kind_of(read_toml(read_file(Path(name)), name)), Path(name))]
    for kind, path in hits[:1]:
        head = {"kind": kind, "path": str(path)}
        if kind == "robot":
            return head | _robot_doc(path)
        if kind == "task":
            return head | _task_doc(path)
        if kind == "scaling":
            return head | load_scaling(path).as_dict()
        if kind not in ("robot", "task", "scaling", "override"):  # a sweep spec: as written
            return head | read_toml(read_file(path), path)
        ov = load_override(path)
        return head | {"name": ov.name, "points": [list(r) for r in ov.as_rows()]}
    raise UnknownProfileError(None, name, [n for paths in found.values() for n in paths])


def show_toml(name: str) -> str:
    """:func:`show` as TOML text: a header comment (kind, source), then the profile."""
    from drfctl.profiles.toml_writer import dumps

    doc = show(name)
    kind, path = doc.pop("kind"), doc.pop("path")
    header = f"# {kind} profile {name!r} as drfctl resolves it, from {path}\n"
    if kind == "task":
        header += "# poses: x, y, z [m], intrinsic XYZ Euler angles [deg]\n"
    if kind == "robot":
        header += "# limits: [rad], [rad/s], [rad/s^2], [rad/s^3]; from the profile or its URDF\n"
    return header + dumps(doc)
