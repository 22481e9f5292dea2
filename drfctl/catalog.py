"""The bundled profiles, listed and resolved (``drfctl profiles``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drfctl.errors import DrfctlError
from drfctl.profiles import bundled, load_robot, load_scaling, load_task, read_toml


def catalog() -> dict[str, list[dict[str, Any]]]:
    """Bundled robots (name, path, dof, urdf), tasks (name, path, robot) and scaling."""
    robots = []
    for name, path in bundled("robot").items():
        robot = load_robot(path)
        robots.append(
            {
                "name": name,
                "path": str(path),
                "dof": robot.dof,
                "urdf": str(robot.urdf_path),
                "description": read_toml(path).get("description", ""),
            }
        )
    tasks = []
    for name, path in bundled("task").items():
        task = load_task(path)
        tasks.append(
            {"name": name, "path": str(path), "robot": task.robot, "description": task.description}
        )
    scaling = [{"name": name, "path": str(path)} for name, path in bundled("scaling").items()]
    return {"robots": robots, "tasks": tasks, "scaling": scaling}


def show(name: str) -> dict[str, Any]:
    """A profile as drfctl resolves it: kind, path and the values that are used."""
    for kind in ("robot", "task", "scaling"):
        found = bundled(kind)
        path = found.get(name)
        if path is None and Path(name).is_file():
            text = read_toml(Path(name))
            kind = "robot" if "joints" in text else "task" if "moves" in text else "scaling"
            path = Path(name)
        if path is None:
            continue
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
            }
        if kind == "task":
            t = load_task(path)
            return {
                "kind": "task",
                "path": str(path),
                "name": t.name,
                "robot": t.robot,
                "plane": t.plane,
                "start": t.start,
                "poses": {k: p.position.tolist() for k, p in t.poses.items()},
                "moves": [{"type": m.kind, "to": m.to, "via": m.via} for m in t.moves],
            }
        return {"kind": "scaling", "path": str(path), **load_scaling(path).as_dict()}
    names = [*bundled("robot"), *bundled("task"), *bundled("scaling")]
    raise DrfctlError(
        f"unknown profile {name!r}: not a file, and bundled profiles are {', '.join(names)}"
    )
