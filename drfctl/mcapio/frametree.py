"""The robot's frame tree for a run log: the URDF's links, parent to child, at configurations.

The tree is the URDF's own (every ``<joint>`` a parent link -> child link edge, the root the
one link that is no joint's child), so Foxglove's URDF layer finds each link's visuals at the
frame of that name. Placements come from the robot's pinocchio model through a
:class:`FrameTree`'s own ``pin.Data``, so a writer thread can compute them while the control
loop uses the robot's.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from drfctl.robot import Robot
from drfctl.rotations import quaternions_xyzw


@dataclass(frozen=True)
class FrameEdge:
    """One edge of the tree: ``child`` link placed in ``parent`` link."""

    parent: str
    child: str


def urdf_edges(urdf: bytes) -> tuple[str, list[FrameEdge]]:
    """The root link and the parent -> child link edges of a URDF, in file order."""
    root = ET.fromstring(urdf)
    links = [link.get("name", "") for link in root.iter("link")]
    edges = []
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            edges.append(FrameEdge(parent.get("link", ""), child.get("link", "")))
    children = {e.child for e in edges}
    roots = [name for name in links if name not in children]
    return (roots[0] if roots else links[0]), edges


@dataclass(frozen=True)
class FrameTree:
    """A robot's links as a tree from ``root`` (the URDF's root link), with the tool frame."""

    robot: Robot
    root: str
    edges: tuple[FrameEdge, ...]
    _ids: dict[str, int] = field(repr=False)
    _data: pin.Data = field(repr=False)

    @classmethod
    def of(cls, robot: Robot) -> FrameTree:
        model = robot.model
        if robot.urdf_bytes:
            root, edges = urdf_edges(robot.urdf_bytes)
        else:  # a model without its URDF text: the tool frame straight under the world
            root, edges = model.frames[0].name, [FrameEdge(model.frames[0].name, robot.tool_frame)]
        ids = {f.name: i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}
        ids.setdefault(root, 0)
        kept = tuple(e for e in edges if e.parent in ids and e.child in ids)
        return cls(robot, root, kept, ids, model.createData())

    @property
    def links(self) -> list[str]:
        """Every link of the tree, the root first."""
        return [self.root, *(e.child for e in self.edges)]

    def tool_poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool positions (N, 3) [m] and rotations (N, 3, 3) in the root frame for (N, n)
        configurations [rad] (as :meth:`drfctl.robot.Robot.tool_poses`, on this tree's data)."""
        return self.robot.tool_poses(qs, self._data)

    def transforms(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every edge's child placement in its parent at each of the configurations ``qs``
        (N, n) [rad]: translations (N, E, 3) [m] and quaternions x, y, z, w (N, E, 4), in
        edge order. Each placement is pinocchio's ``actInv`` of the two frames, read once
        each per configuration and as one 4 x 4 matrix: 2.2-2.4 x faster than reading the
        rotation and translation of every pair apart (measured), the same bits."""
        model, data, ids = self.robot.model, self._data, self._ids
        pairs = [(ids[e.parent], ids[e.child]) for e in self.edges]
        frames = sorted({f for pair in pairs for f in pair})
        at = {f: i for i, f in enumerate(frames)}
        index = [(at[p], at[c]) for p, c in pairs]
        rel = []
        for q in qs:
            pin.framesForwardKinematics(model, data, q)
            oMf = data.oMf
            placed = [oMf[f] for f in frames]
            rel.extend(placed[p].actInv(placed[c]).homogeneous for p, c in index)
        n, count = len(self.edges), len(qs)
        if not rel:
            return np.empty((count, 0, 3)), np.empty((count, 0, 4))
        h = np.array(rel)
        quats = quaternions_xyzw(h[:, :3, :3])
        return h[:, :3, 3].reshape(count, n, 3), quats.reshape(count, n, 4)
