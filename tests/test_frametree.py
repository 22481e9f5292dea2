"""The frame tree: each edge's placement at many configurations, against pinocchio's own."""

import numpy as np
import pinocchio as pin
import pytest

from drfctl.mcapio.frametree import FrameTree
from drfctl.profiles import load_robot
from drfctl.rotations import quaternions_xyzw


@pytest.mark.parametrize("name", ["er3a-c60", "panda"])
def test_each_edge_is_the_child_frame_in_its_parent_to_the_bit(name):
    robot = load_robot(name)
    tree = FrameTree.of(robot)
    qs = np.random.default_rng(3).uniform(robot.limits.q_min, robot.limits.q_max, (40, robot.dof))
    translations, quaternions = tree.transforms(qs)
    n = len(tree.edges)
    assert n >= robot.dof and translations.shape == (40, n, 3) and quaternions.shape == (40, n, 4)
    model, data = robot.model, robot.model.createData()
    for q, trans, quat in zip(qs, translations, quaternions, strict=True):
        pin.framesForwardKinematics(model, data, q)
        for edge, t, x in zip(tree.edges, trans, quat, strict=True):
            parent = data.oMf[model.getFrameId(edge.parent)]
            child = data.oMf[model.getFrameId(edge.child)]
            rel = parent.actInv(child)
            np.testing.assert_array_equal(t, rel.translation)
            np.testing.assert_array_equal(x, quaternions_xyzw(rel.rotation[None])[0])
    # chained from the root, the edges give the tool frame where pinocchio has it
    tool = np.eye(4)
    parents = {e.child: (e, i) for i, e in enumerate(tree.edges)}
    frame = robot.tool_frame
    chain = []
    while frame in parents:
        edge, i = parents[frame]
        chain.append(i)
        frame = edge.parent
    assert frame == tree.root
    for i in reversed(chain):
        x, y, z, w = quaternions[-1, i]
        step = pin.SE3(pin.Quaternion(w, x, y, z).matrix(), translations[-1, i]).homogeneous
        tool = tool @ step
    positions, rotations = robot.tool_poses(qs[-1:])
    np.testing.assert_allclose(tool[:3, 3], positions[0], atol=1e-12)
    np.testing.assert_allclose(tool[:3, :3], rotations[0], atol=1e-12)


def test_no_configurations_no_placements():
    robot = load_robot("er3a-c60")
    translations, quaternions = FrameTree.of(robot).transforms(np.empty((0, robot.dof)))
    assert translations.shape[0] == quaternions.shape[0] == 0


def test_a_model_without_its_urdf_text_has_the_tool_under_the_world():
    """A robot built from a pinocchio model alone (no URDF text to read the links from):
    one edge, the world to the tool frame, whose placement is the tool pose."""
    from drfctl.robot import Robot

    robot = load_robot("er3a-c60")
    bare = Robot("bare", robot.model, robot.tool_frame, robot.limits, robot.q_seed)
    tree = FrameTree.of(bare)
    assert [(e.parent, e.child) for e in tree.edges] == [(tree.root, robot.tool_frame)]
    qs = np.random.default_rng(5).uniform(robot.limits.q_min, robot.limits.q_max, (7, 6))
    translations, quaternions = tree.transforms(qs)
    positions, rotations = bare.tool_poses(qs)
    np.testing.assert_array_equal(translations[:, 0], positions)
    np.testing.assert_allclose(quaternions[:, 0], quaternions_xyzw(rotations), atol=1e-15)
