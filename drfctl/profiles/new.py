"""``drfctl profiles new --urdf FILE``: a robot profile and starter tasks from a URDF.

What it decides, so that a new robot takes minutes:

- joints: the one-degree-of-freedom joints (revolute, continuous, prismatic) on the chain
  from the URDF's root to the tool frame, in kinematic order; every other movable joint is
  locked at its neutral position (written out in ``locked``, to be edited);
- limits: position and velocity from the URDF (left out of the profile, so the URDF stays
  their one source); acceleration, which URDF cannot state, defaults to
  :data:`ACCEL_PER_VEL` x qdot_max (full speed in 0.5 s), marked in the profile as a
  default to replace with the maker's figure; no jerk limit;
- tool frame: ``--tool``, else the last frame on the deepest chain of the tree;
- seed: of :data:`CANDIDATES` configurations drawn within the limits (fixed generator), the
  one with the largest smallest singular value of the tool Jacobian among those with every
  joint at least :data:`MARGIN` of its range from its limits and the tool above the base;
- the robot's own ``[scaling]``: the tracking's braking and the planner's speeds from its
  limits (:func:`own_scaling`), so an arm that cannot brake at the ER3A's 2 m/s^2 is not
  asked to;
- starter tasks, ``NAME-circle.toml`` (two arcs, the paper's eq. (10) shape) and
  ``NAME-pentagon.toml`` (five lines), in the horizontal plane through the tool at the
  seed, orientation held at the seed's, sized to the arm (radius :data:`RADIUS_OF_REACH` of
  the tool's distance from the base, at most :data:`RADIUS_MAX_M`) and shrunk until every
  point of the path (every 5 mm) is reached by IK from the previous one with every joint
  :data:`PATH_MARGIN_RAD` inside its limits and the Jacobian away from singular.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from drfctl.errors import ProfileError
from drfctl.profiles.robot import PACKAGE_SCHEME, load_robot_text
from drfctl.profiles.toml_writer import dumps
from drfctl.robot import Robot, continuous_as_revolute
from drfctl.rotations import euler_xyz_deg_of

ACCEL_PER_VEL = 2.0  # [1/s] default qddot_max = ACCEL_PER_VEL x qdot_max
CANDIDATES = 400  # seed candidates drawn within the limits
MARGIN = 0.15  # fraction of a joint's range the seed keeps from each limit
RADIUS_OF_REACH = 0.15  # starter circle radius / the tool's distance from the base
RADIUS_MAX_M = 0.15  # [m]
RADIUS_MIN_M = 0.02  # [m] below this, no starter task is written
PATH_MARGIN_RAD = 0.05  # [rad] joint margin along the starter tasks
SIGMA_MIN = 0.05  # smallest singular value of J along the starter tasks
GENERATOR_SEED = 14
OWN_FRACTION = 0.5  # of the tool acceleration and speed the joints give (own_scaling)


@dataclass(frozen=True)
class NewRobot:
    """What ``profiles new`` wrote and found: the profile and tasks' paths and texts, the
    robot loaded from the profile, the tool pose at the seed (position [m], XYZ Euler
    [deg]), the reach [m] (largest tool distance from the base over the candidates) and the
    starter tasks' radius [m]."""

    profile: Path
    text: str
    robot: Robot
    tool_position: np.ndarray
    tool_euler_deg: np.ndarray
    reach_m: float
    tasks: dict[Path, str]
    radius_m: float


def _package_ref(path: Path) -> str | None:
    """``package://DIST/PATH`` for a file inside an installed Python distribution, else None
    (only looked for under a site-packages folder)."""
    import importlib.metadata

    resolved = path.resolve()
    if "site-packages" not in resolved.parts and "dist-packages" not in resolved.parts:
        return None
    for dist in importlib.metadata.distributions():
        for f in dist.files or ():
            if f.name == resolved.name and Path(str(dist.locate_file(f))).resolve() == resolved:
                parts = f.parts
                # the shortest unique tail: from the first folder after a data prefix
                tail = "/".join(parts[parts.index("robots") :] if "robots" in parts else parts)
                return f"{PACKAGE_SCHEME}{dist.metadata['Name']}/{tail}"
    return None


def _chain(model: pin.Model, frame: str) -> tuple[list[str], list[str]]:
    """The 1-dof joints from the root to ``frame`` (kinematic order), and the other movable
    joints."""
    fid = model.getFrameId(frame)
    jid = model.frames[fid].parentJoint
    chain = []
    while jid > 0:
        if model.joints[jid].nv == 1:
            chain.append(model.names[jid])
        jid = model.parents[jid]
    chain.reverse()
    others = [model.names[j] for j in range(1, model.njoints) if model.names[j] not in chain]
    return chain, others


def _default_tool(model: pin.Model) -> str:
    """The last frame attached to the deepest joint of the tree."""
    depth = [0] * model.njoints
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + 1
    deepest = max(range(model.njoints), key=lambda j: (depth[j], j))
    frames = [f.name for f in model.frames if f.parentJoint == deepest]
    return frames[-1]


def _seed(robot: Robot) -> np.ndarray:
    """The best-conditioned configuration with margins among the candidates."""
    from drfctl.ik import UNBOUNDED_SPAN

    lo = np.maximum(robot.limits.q_min, -UNBOUNDED_SPAN)
    hi = np.minimum(robot.limits.q_max, UNBOUNDED_SPAN)
    rng = np.random.default_rng(GENERATOR_SEED)
    mid = (lo + hi) / 2
    candidates = np.vstack(
        [
            mid,
            lo
            + MARGIN * (hi - lo)
            + rng.random((CANDIDATES, robot.dof)) * (1 - 2 * MARGIN) * (hi - lo),
        ]
    )
    best, best_score = mid, -math.inf
    for q in candidates:
        tool = robot.fk(q).translation
        if tool[2] < 0.05 or np.hypot(tool[0], tool[1]) < 0.15:  # above, away from the base
            continue
        score = float(np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1])
        if score > best_score:
            best, best_score = q, score
    return best


def _path_ok(robot: Robot, points: list[np.ndarray], rotation: np.ndarray) -> bool:
    """Every point (with ``rotation``) reached from the previous one, with margins."""
    q = robot.q_seed
    lo, hi = robot.limits.q_min, robot.limits.q_max
    for p in points:
        res = robot.ik(pin.SE3(rotation, p), q)
        if not res.converged or np.linalg.norm(res.q - q) > 0.5:
            return False
        if np.any(res.q - lo < PATH_MARGIN_RAD) or np.any(hi - res.q < PATH_MARGIN_RAD):
            return False
        if np.linalg.svd(robot.jacobian(res.q), compute_uv=False)[-1] < SIGMA_MIN:
            return False
        q = res.q
    return True


def _circle_points(c: np.ndarray, r: float) -> list[np.ndarray]:
    n = max(16, int(2 * math.pi * r / 0.005))
    return [
        c + r * np.array([math.cos(a), math.sin(a), 0.0]) for a in np.linspace(0, 2 * math.pi, n)
    ]


def _pentagon(c: np.ndarray, r: float) -> list[np.ndarray]:
    return [
        c + r * np.array([math.cos(a), math.sin(a), 0.0]) for a in np.linspace(0, 2 * math.pi, 6)
    ]


def _segments(vertices: list[np.ndarray]) -> list[np.ndarray]:
    out = []
    for a, b in itertools.pairwise(vertices):
        n = max(2, int(np.linalg.norm(b - a) / 0.005))
        out += [a + (b - a) * s for s in np.linspace(0, 1, n)]
    return out


def _task_texts(
    name: str, robot_file: str, c: np.ndarray, r: float, euler: np.ndarray
) -> dict[str, str]:
    def pose(dx: float, dy: float) -> list[float]:
        p = c + np.array([dx, dy, 0.0])
        return [round(float(x), 6) for x in p] + [round(float(a), 6) for a in euler]

    ring = _pentagon(c, r)
    circle = {
        "name": f"{name}-circle",
        "description": f"starter circle for {name}: two arcs of radius {r:.3f} m, the tool's "
        "orientation at the seed held (drfctl profiles new)",
        "robot": robot_file,
        "plane": "xy",
        "start": "X1",
        "poses": {
            "X1": pose(r, 0),
            "X2": pose(0, r),
            "X3": pose(-r, 0),
            "X4": pose(0, -r),
            "X5": pose(r, 0),
        },
        "moves": [
            {"type": "arc", "via": "X2", "to": "X3"},
            {"type": "arc", "via": "X4", "to": "X5"},
        ],
    }
    pentagon = {
        "name": f"{name}-pentagon",
        "description": f"starter pentagon for {name}: five lines point to point, circumradius "
        f"{r:.3f} m (drfctl profiles new)",
        "robot": robot_file,
        "plane": "xy",
        "start": "P1",
        "poses": {f"P{i + 1}": pose(*(p - c)[:2]) for i, p in enumerate(ring)},
        "moves": [{"type": "line", "to": f"P{i}"} for i in range(2, 7)],
    }
    head = "# written by drfctl profiles new; poses: x, y, z [m], intrinsic XYZ Euler [deg]\n"
    return {"circle": head + dumps(circle), "pentagon": head + dumps(pentagon)}


def new_robot(urdf: Path, tool: str | None, out: Path, name: str | None = None) -> NewRobot:
    """Write a robot profile for ``urdf`` to ``out`` and its starter tasks beside it (see
    the module docstring); the caller has checked that the outputs may be written."""
    try:
        xml = urdf.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(urdf, None, f"cannot read the URDF: {exc}") from None
    try:
        full = pin.buildModelFromXML(continuous_as_revolute(xml))
    except (ValueError, RuntimeError) as exc:
        raise ProfileError(urdf, None, f"cannot parse the URDF: {exc}") from None
    tool = tool or _default_tool(full)
    if not full.existFrame(tool):
        frames = [f.name for f in full.frames][1:]
        raise ProfileError(urdf, "--tool", f"no frame {tool!r}; frames are {frames}")
    joints, others = _chain(full, tool)
    name = name or out.stem
    ref = _package_ref(urdf) or os.path.relpath(urdf.resolve(), out.resolve().parent)
    stated = [full.velocityLimit[full.idx_vs[full.getJointId(j)]] for j in joints]
    qdot = [float(v) if 0 < v < 1e10 else 1.0 for v in stated]
    missing = [j for j, v in zip(joints, stated, strict=True) if not 0 < v < 1e10]
    locked = {}
    for j in others:
        jid = full.getJointId(j)
        if full.joints[jid].nq == 1:
            i = full.idx_qs[jid]
            lo, hi = full.lowerPositionLimit[i], full.upperPositionLimit[i]
            locked[j] = float(np.clip(0.0, lo, hi))
    doc = {
        "name": name,
        "description": f"{name}: {len(joints)} joints from {urdf.name} (drfctl profiles new)",
        "urdf": ref,
        "tool_frame": tool,
        "joints": joints,
        "locked": locked or None,
        "q_seed": [0.0] * len(joints),
        "limits": {
            "qdot_max": qdot if missing else None,
            "qddot_max": [ACCEL_PER_VEL * v for v in qdot],
        },
    }
    comments = {
        "joints": "the 1-dof joints from the URDF's root to the tool frame; other movable "
        "joints are locked (locked = {name = value})",
        "q_seed": "IK seed [rad]: the best-conditioned of 400 configurations drawn within the "
        "limits",
        "limits": "position and velocity limits: the URDF's (not repeated here)",
        "limits.qdot_max": f"DEFAULT 1 rad/s for {', '.join(missing)}: the URDF has none",
        "limits.qddot_max": f"DEFAULT, not from the URDF (it has no acceleration limits): "
        f"{ACCEL_PER_VEL:g} x qdot_max [rad/s^2]; replace with the maker's figures",
    }
    # the seed needs the model: load once with a placeholder, then pick it within the limits
    text = dumps(doc, comments)
    probe = load_robot_text(text, str(out), base_dir=out.parent)
    if not probe.within_limits(np.zeros(len(joints))):
        doc["q_seed"] = ((probe.limits.q_min + probe.limits.q_max) / 2).tolist()
        probe = load_robot_text(dumps(doc, comments), str(out), base_dir=out.parent)
    seed = _seed(probe)
    doc["q_seed"] = [round(float(x), 6) for x in seed]
    if len(joints) > 6:
        doc["q_posture"] = doc["q_seed"]
        comments["q_posture"] = "null-space posture of a redundant arm: the seed"
    doc["scaling"] = own_scaling(
        load_robot_text(dumps(doc, comments), str(out), base_dir=out.parent)
    )
    comments["scaling"] = (
        "this arm's own tracking braking and planner speeds, from its limits at the seed (see\n"
        "drfctl/profiles/new.py, own_scaling); over the scaling profile's, under --set; derived\n"
        "from the limits above: after changing them, delete this table or recompute it"
    )
    text = "# robot profile written by drfctl profiles new\n" + dumps(doc, comments)
    robot = load_robot_text(text, str(out), base_dir=out.parent)
    tool_pose = robot.fk(robot.q_seed)
    euler = euler_xyz_deg_of(tool_pose.rotation)
    reach = max(
        float(np.linalg.norm(robot.fk(q).translation))
        for q in np.vstack([robot.q_seed, *_candidates(robot)])
    )
    p0 = tool_pose.translation.copy()
    r = min(RADIUS_MAX_M, RADIUS_OF_REACH * float(np.linalg.norm(p0)))
    R = tool_pose.rotation
    while r >= RADIUS_MIN_M:
        c = p0 - np.array([r, 0.0, 0.0])
        if _path_ok(robot, _circle_points(c, r), R) and _path_ok(
            robot, _segments(_pentagon(c, r)), R
        ):
            break
        r *= 0.7
    tasks: dict[Path, str] = {}
    if r >= RADIUS_MIN_M:
        texts = _task_texts(name, out.name, p0 - np.array([r, 0.0, 0.0]), r, euler)
        for kind, body in texts.items():
            tasks[out.parent / f"{name}-{kind}.toml"] = body
    return NewRobot(out, text, robot, p0, euler, reach, tasks, r if tasks else 0.0)


def own_scaling(robot: Robot) -> dict[str, float]:
    """The tracking's braking (track_accel [m/s^2], track_alpha [rad/s^2]) and the
    planner's speeds (planner_v_max [m/s], planner_a_max [m/s^2]) of ``robot``:
    :data:`OWN_FRACTION` of the tool's linear (angular) acceleration and linear speed that
    the joint limits give in the weakest direction at the seed, the smallest singular value
    of J_v diag(qddot_max) (J_w diag(qddot_max), J_v diag(qdot_max)). For the ER3A-C60 these
    are 1.97 m/s^2, 13.6 rad/s^2, 0.39 m/s, near the paper's 2, 20 and 0.5."""
    J = robot.jacobian(robot.q_seed)
    lim = robot.limits

    def weakest(M: np.ndarray) -> float:
        return float(np.linalg.svd(M, compute_uv=False)[-1])

    a_lin = OWN_FRACTION * weakest(J[:3] @ np.diag(lim.qddot_max))
    a_ang = OWN_FRACTION * weakest(J[3:] @ np.diag(lim.qddot_max))
    v_lin = OWN_FRACTION * weakest(J[:3] @ np.diag(lim.qdot_max))
    values = {"track_accel": a_lin, "track_alpha": a_ang, "planner_v_max": v_lin}
    values["planner_a_max"] = a_lin
    return {k: float(f"{v:.3g}") for k, v in values.items()}


def _candidates(robot: Robot, n: int = 200) -> np.ndarray:
    from drfctl.ik import restarts

    return restarts(robot, n)
