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


def show(name: str) -> dict[str, Any]:
    """A profile as drfctl resolves it: kind, path and the values that are used."""
    found = {kind: bundled(kind) for kind in KINDS}
    hits = [(kind, paths[name]) for kind, paths in found.items() if name in paths]
    if not hits and Path(name).is_file():
        hits = [(_kind_of(read_toml(read_file(Path(name)), name)), Path(name))]
    for kind, path in hits[:1]:
        if kind == "robot":
            r = load_robot(path)
            lim = r.limits
            return {
                "kind": "robot",
                "path": str(path),
                "name": r.name,
                "urdf": str(r.urdf_path),
                "tool_frame": r.tool_frame,
                "joints": r.joint_names,
                "q_seed": r.q_seed.tolist(),
                "q_min": lim.q_min.tolist(),
                "q_max": lim.q_max.tolist(),
                "qdot_max": lim.qdot_max.tolist(),
                "qddot_max": lim.qddot_max.tolist(),
                "qdddot_max": None if lim.qdddot_max is None else lim.qdddot_max.tolist(),
                "q_posture": None if r.q_posture is None else r.q_posture.tolist(),
            }
        if kind == "task":
            t = load_task(path)
            return {
                "kind": "task",
                "path": str(path),
                "name": t.name,
                "robot": t.robot,
                "plane": t.plane,
                "t_end": t.t_end,
                "start": t.start,
                "poses": {k: p.position.tolist() for k, p in t.poses.items()},
                "moves": [{"type": m.kind, "to": m.to, "via": m.via} for m in t.moves],
            }
        if kind == "scaling":
            return {"kind": "scaling", "path": str(path), **load_scaling(path).as_dict()}
        if kind == "sweep":  # a sweep spec: as written
            return {"kind": kind, "path": str(path), **read_toml(read_file(path), path)}
        ov = load_override(path)
        return {"kind": "override", "path": str(path), "name": ov.name, "points": ov.as_rows()}
    raise UnknownProfileError(None, name, [n for paths in found.values() for n in paths])
