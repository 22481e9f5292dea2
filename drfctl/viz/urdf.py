"""The robot in Rerun from its URDF: rerun's own URDF loader draws the links (meshes where
the URDF has visuals, ``package://`` resolved against the installed Python distributions),
and each cycle's joint transforms move them (``UrdfJoint.compute_transform_columns``).

The URDF logged is the bytes the run used (a log's embedded copy), written to a private
temporary folder for the loader, which reads files only. Its mesh references are checked
first: only ``package://PKG/...`` names without ``..`` whose PKG is an installed
distribution are let through (a URDF from a log does not choose what files are read); a URDF
with any other mesh reference gets no model (the skeleton lines stay, as for a URDF without
visuals).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

import numpy as np

from drfctl.robot import Robot

PACKAGE = "package://"
TOOL_AXIS_LENGTH = 0.05  # [m]: the tool frame's drawn axes
AXIS_COLORS = [(230, 40, 40), (40, 180, 40), (40, 80, 230)]  # x red, y green, z blue


def _package_roots(name: str, robot: Robot) -> list[Path]:
    """Folders that hold a package folder ``name``: above the robot's URDF file, and in the
    installed distribution of that name."""
    candidates: list[Path] = []
    if robot.urdf_path is not None:
        candidates.append(robot.urdf_path)
    with contextlib.suppress(importlib.metadata.PackageNotFoundError):
        dist = importlib.metadata.distribution(name)
        candidates += [Path(str(dist.locate_file(f))) for f in dist.files or ()]
    roots: list[Path] = []
    for path in candidates:
        for parent in path.parents:
            if parent.name == name and parent.parent not in roots:
                roots.append(parent.parent)
    return roots


def mesh_packages(robot: Robot) -> list[Path] | None:
    """The package folders the URDF's meshes are in (for ``ROS_PACKAGE_PATH``), or None if
    a mesh reference is not an installed ``package://`` file (then no model is drawn)."""
    try:
        root = ET.fromstring(robot.urdf_bytes)
    except ET.ParseError:
        return None
    dirs: list[Path] = []
    for mesh in root.iter("mesh"):
        ref = mesh.get("filename", "")
        if not ref.startswith(PACKAGE):
            return None
        inner = PurePosixPath(ref.removeprefix(PACKAGE))
        if ".." in inner.parts or inner.is_absolute() or len(inner.parts) < 2:
            return None
        found = [r for r in _package_roots(inner.parts[0], robot) if (r / inner).is_file()]
        if not found:
            return None
        if found[0] not in dirs:
            dirs.append(found[0])
    return dirs


@contextlib.contextmanager
def urdf_file(robot: Robot) -> Iterator[Path | None]:
    """The robot's URDF as a file for rerun's loader, with ``ROS_PACKAGE_PATH`` naming its
    mesh packages while in use; None where the URDF cannot be drawn safely."""
    packages = mesh_packages(robot) if robot.urdf_bytes else None
    if packages is None:
        yield None
        return
    before = os.environ.get("ROS_PACKAGE_PATH")
    with tempfile.TemporaryDirectory(prefix="drfctl-urdf-") as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_bytes(robot.urdf_bytes)
        os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join(str(p) for p in packages)
        try:
            yield path
        finally:
            if before is None:
                os.environ.pop("ROS_PACKAGE_PATH", None)
            else:
                os.environ["ROS_PACKAGE_PATH"] = before


def log_urdf_robot(rec, entity: str, urdf: Path, robot: Robot, q: np.ndarray, times) -> None:
    """The URDF model under ``entity`` (static) and its joints at each row of ``q`` (N, n)
    [rad] on ``times`` (rerun time columns)."""
    import rerun as rr
    from rerun.urdf import UrdfTree

    rr.log_file_from_path(urdf, entity_path_prefix=entity, static=True, recording=rec)
    tree = UrdfTree.from_file_path(urdf)
    for j, name in enumerate(robot.joint_names):
        joint = tree.get_joint_by_name(name)
        if joint is None:
            continue
        rr.send_columns(
            f"{entity}/joint_transforms/{name}",
            indexes=times,
            columns=joint.compute_transform_columns(q[:, j].tolist(), clamp=False),
            recording=rec,
        )


def log_tool_axes(rec, entity: str, positions: np.ndarray, rotations: np.ndarray, times) -> None:
    """The tool frame's x, y, z axes (red, green, blue arrows of TOOL_AXIS_LENGTH [m]) at
    each cycle: positions (N, 3) [m], rotations (N, 3, 3)."""
    import rerun as rr

    n = len(positions)
    vectors = (np.transpose(rotations, (0, 2, 1)) * TOOL_AXIS_LENGTH).reshape(3 * n, 3)
    origins = np.repeat(positions, 3, axis=0)
    rr.send_columns(
        entity,
        indexes=times,
        columns=rr.Arrows3D.columns(origins=origins, vectors=vectors).partition([3] * n),
        recording=rec,
    )
    rec.log(entity, rr.Arrows3D.from_fields(colors=AXIS_COLORS, radii=[0.002]), static=True)
