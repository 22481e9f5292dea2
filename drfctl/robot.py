"""The robot: a pinocchio model of a serial manipulator, its tool frame and its joint limits."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from drfctl import ik
from drfctl.errors import JointLimitError, ProfileError
from drfctl.ik import IKResult
from drfctl.rotations import pose_error

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence the C-level stderr (file descriptor 2) for the duration of the block."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def pose_difference(current: pin.SE3, target: pin.SE3) -> np.ndarray:
    """[p_target - p (m); log3(R_target R^T) (rad)] in the base-aligned frame."""
    return pose_error(current.translation, current.rotation, target.translation, target.rotation)


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of eq. (3)-(5), and an optional jerk limit.

    Attributes:
        q_min, q_max: position limits [rad].
        qdot_max: symmetric velocity limit [rad/s].
        qddot_max: symmetric acceleration limit [rad/s^2].
        qdddot_max: symmetric jerk limit [rad/s^3], or None for no jerk limit.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray
    qddot_max: np.ndarray
    qdddot_max: np.ndarray | None = None

    @property
    def dof(self) -> int:
        return len(self.q_min)

    @property
    def ramp_time(self) -> np.ndarray | None:
        """[s] per joint, the time the jerk limit needs to take the acceleration from 0 to
        qddot_max; None without a jerk limit."""
        return None if self.qdddot_max is None else self.qddot_max / self.qdddot_max


@dataclass(frozen=True)
class UrdfLimits:
    """The limits a URDF states for the kept joints; NaN where it states none.

    q_min, q_max [rad]; qdot_max [rad/s]. URDF has no acceleration or jerk limits.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray


#: the position limit [rad] a continuous (unbounded) joint is given: a stand-in for none,
#: 1600 turns either way, never reached in a run (the position box never binds there)
CONTINUOUS_LIMIT = 1.0e4


def continuous_as_revolute(xml: str) -> str:
    """The URDF text with every ``continuous`` joint made ``revolute`` with the position
    limits +-:data:`CONTINUOUS_LIMIT` (its velocity and effort limits kept): one degree of
    freedom (nq == nv) and an angle that is not wrapped. Unchanged if it has none."""
    if "continuous" not in xml:
        return xml
    root = ElementTree.fromstring(xml)
    changed = False
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ElementTree.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.set("lower", repr(-CONTINUOUS_LIMIT))
        limit.set("upper", repr(CONTINUOUS_LIMIT))
        changed = True
    return ElementTree.tostring(root, encoding="unicode") if changed else xml


def load_model(
    urdf: bytes,
    joint_names: list[str],
    locked: dict[str, float] | None = None,
    source: str | Path = "robot profile",
    label: str = "the URDF",
) -> tuple[pin.Model, UrdfLimits]:
    """The kinematic model of ``joint_names`` (in the URDF's order), other joints locked.

    ``urdf`` is the URDF file's content, parsed in memory; ``label`` names it in errors
    (its path, or its name when it came without one). Movable joints not named are locked
    at ``locked[name]`` [rad or m] (default: their neutral position, clipped into their
    limits). A continuous joint (kept or locked) is a revolute one without a position limit
    (:func:`continuous_as_revolute`). Returns the reduced model and the limits the URDF
    states for the kept joints.
    """
    locked = dict(locked or {})
    try:
        ElementTree.fromstring(urdf)
    except ElementTree.ParseError as exc:
        raise ProfileError(source, "urdf", f"{label} is not valid XML: {exc}") from None
    try:
        xml = urdf.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(source, "urdf", f"{label} is not UTF-8: {exc.reason}") from None
    xml = continuous_as_revolute(xml)
    try:
        with _quiet_stderr():  # urdfdom prints its own diagnostics on fd 2
            full = pin.buildModelFromXML(xml)
    except (ValueError, RuntimeError) as exc:
        raise ProfileError(source, "urdf", f"cannot parse {label}: {exc}") from None
    movable = [full.names[i] for i in range(1, full.njoints)]
    unknown = [j for j in joint_names if j not in movable]
    if unknown:
        raise ProfileError(
            source,
            "joints",
            f"{unknown[0]!r} is not a movable joint of the URDF; they are {movable}",
        )
    if len(joint_names) < 6:
        raise ProfileError(
            source,
            "joints",
            f"{len(joint_names)} joints: tracking a tool pose (6 directions) needs at least 6",
        )
    kept_in_order = [j for j in movable if j in joint_names]
    if kept_in_order != list(joint_names):
        raise ProfileError(
            source,
            "joints",
            f"must be in the URDF's kinematic order {kept_in_order}, got {list(joint_names)}",
        )
    for name in locked:
        if name not in movable or name in joint_names:
            others = [j for j in movable if j not in joint_names]
            raise ProfileError(
                source,
                f"locked.{name}",
                f"not a movable joint left out of 'joints'; those are {others}",
            )
    for name in movable:
        jid = full.getJointId(name)
        if full.joints[jid].nq != full.joints[jid].nv:
            raise ProfileError(
                source,
                "joints" if name in joint_names else "urdf",
                f"joint {name!r} has several degrees of freedom; only revolute, continuous "
                "and prismatic joints are supported",
            )
    q_ref = pin.neutral(full)
    lock_ids = []
    for name in movable:
        if name in joint_names:
            continue
        jid = full.getJointId(name)
        i = full.idx_qs[jid]
        lo, hi = full.lowerPositionLimit[i], full.upperPositionLimit[i]
        value = locked.get(name, float(np.clip(q_ref[i], lo, hi)))
        if not lo <= value <= hi:
            raise ProfileError(
                source, f"locked.{name}", f"{value} is outside the URDF's limits [{lo}, {hi}]"
            )
        q_ref[i] = value
        lock_ids.append(jid)
    model = pin.buildReducedModel(full, lock_ids, q_ref) if lock_ids else full

    def stated(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
        values = np.array(values, dtype=float)
        values[~((values > lo) & (values < hi))] = np.nan  # pinocchio's stand-ins for "none"
        return values

    big = 1e10
    q_min = stated(model.lowerPositionLimit, -big, big)
    q_max = stated(model.upperPositionLimit, -big, big)
    qdot_max = stated(model.velocityLimit, 0.0, big)
    return model, UrdfLimits(q_min, q_max, qdot_max)


class Robot:
    """A pinocchio model with one tool frame and the limits used by the scaling.

    Joint order is the URDF's order of the named joints; every joint is revolute
    or prismatic with one degree of freedom (nq == nv). With more than six joints the
    robot is redundant, and ``q_posture`` [rad] is the posture its null space is drawn to
    (None: the start configuration of each run).

    What it was made from, for a log to embed: ``source`` (the profile's path, or the name
    its text was given), ``profile_text`` (the profile's TOML), ``urdf_bytes`` (the URDF
    exactly as read), ``urdf_name`` (its file name) and ``urdf_path`` (where it was read,
    None when it came as bytes); ``scaling``: the profile's ``[scaling]`` table.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        tool_frame: str,
        limits: JointLimits,
        q_seed: np.ndarray,
        q_posture: np.ndarray | None = None,
        *,
        source: str | Path = "robot profile",
        profile_text: str = "",
        urdf_bytes: bytes = b"",
        urdf_name: str = "",
        urdf_path: Path | None = None,
        scaling: dict[str, float] | None = None,
    ) -> None:
        joint_names = [model.names[i] for i in range(1, model.njoints)]
        if not model.existFrame(tool_frame):
            frames = [f.name for f in model.frames if f.name not in joint_names]
            raise ProfileError(
                source, "tool_frame", f"{tool_frame!r} not in the URDF; frames are {frames}"
            )
        if limits.dof != model.nq or len(q_seed) != model.nq:
            raise ProfileError(source, "limits", f"expected {model.nq} values per limit")
        self.name = name
        self.source = str(source)
        self.profile_text = profile_text
        self.urdf_bytes = urdf_bytes
        self.urdf_name = urdf_name
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        self.tool_frame = tool_frame
        self.joint_names = joint_names
        self.limits = limits
        self.q_seed = np.asarray(q_seed, dtype=float)
        self.q_posture = None if q_posture is None else np.asarray(q_posture, dtype=float)
        self.model = model
        self.data = model.createData()
        self.frame_id = model.getFrameId(tool_frame)
        #: scaling parameters this robot needs (its profile's [scaling] table, e.g. the
        #: tracking's braking and the planner's speeds from its own limits): applied over
        #: the scaling profile's, under the command line's --set
        self.scaling = dict(scaling or {})

    @property
    def dof(self) -> int:
        return self.model.nq

    @property
    def content_key(self) -> str | None:
        """A digest of what this robot's kinematics and limits were made from (its URDF's
        bytes, its profile's text, the tool frame, the joints, every limit, the seed and
        posture): the robot's part of a disk cache's key (:mod:`drfctl.cache`); None for a
        robot built from a model alone (no URDF bytes to name it by)."""
        if not self.urdf_bytes:
            return None
        from drfctl.cache import digest

        lim = self.limits
        return digest(
            self.urdf_bytes,
            self.profile_text,
            self.tool_frame,
            self.joint_names,
            self.model.nq,
            (lim.q_min, lim.q_max, lim.qdot_max, lim.qddot_max, lim.qdddot_max),
            self.q_seed,
            self.q_posture,
        )

    def tool_placement(self, q: np.ndarray) -> pin.SE3:
        """The tool frame's placement at ``q`` [rad] in the robot's own data (valid until its
        next kinematics call): that frame alone, the product framesForwardKinematics forms
        for it, without every other frame of the model."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id)

    def fk(self, q: np.ndarray) -> pin.SE3:
        """Pose of the tool frame in the base frame at configuration ``q`` [rad]."""
        return self.tool_placement(q).copy()

    def tool_poses(
        self, qs: np.ndarray, data: pin.Data | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Tool positions (N, 3) [m] and rotation matrices (N, 3, 3) for configurations (N, n)
        [rad]; ``data``: pinocchio data of this model to compute in (default: the robot's
        own; another thread passes its own)."""
        model, fid = self.model, self.frame_id
        data = self.data if data is None else data
        positions = np.empty((len(qs), 3))
        rotations = np.empty((len(qs), 3, 3))
        for i, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            placement = pin.updateFramePlacement(model, data, fid)
            positions[i] = placement.translation
            rotations[i] = placement.rotation
        return positions, rotations

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tool-frame Jacobian (6 x n) in the base-aligned frame: rows [v (m/s); omega (rad/s)]."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, _LWA)

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool position (3,) [m], rotation matrix (3, 3) and base-aligned Jacobian (6, n)
        at ``q`` [rad], from one kinematics pass (arrays the caller owns)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, _LWA)
        placement = pin.updateFramePlacement(self.model, self.data, self.frame_id)
        return placement.translation.copy(), placement.rotation.copy(), J

    def jacobian_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Time derivative of :meth:`jacobian` along the motion ``qdot`` [rad/s]."""
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, qdot)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.getFrameJacobianTimeVariation(self.model, self.data, self.frame_id, _LWA)

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        """``q`` [rad] (n,) or (N, n) within the position limits, widened by ``tol``."""
        lo, hi = self.limits.q_min, self.limits.q_max
        if tol:
            lo, hi = lo - tol, hi + tol
        return bool((q >= lo).all() and (q <= hi).all())

    def check_within_limits(self, q: np.ndarray, context: str) -> None:
        """Raise :class:`JointLimitError` naming the first joint outside its position limits."""
        lo, hi = self.limits.q_min, self.limits.q_max
        for i, name in enumerate(self.joint_names):
            if not lo[i] <= q[i] <= hi[i]:
                raise JointLimitError(context, name, float(q[i]), float(lo[i]), float(hi[i]))

    def ik(
        self,
        target: pin.SE3,
        q_seed: np.ndarray | None = None,
        tol_m: float = 1e-10,
        tol_rad: float = 1e-10,
        max_iter: int = 200,
        damping: float = 1e-10,
    ) -> IKResult:
        """Inverse kinematics within the position limits: Gauss-Newton from ``q_seed``
        (default: the profile's seed), then damped multi-start where that fails; of the
        solutions, the closest to the seed (see :mod:`drfctl.ik`)."""
        return ik.solve(self, target, q_seed, tol_m, tol_rad, max_iter, damping)

    def pose_error(self, q: np.ndarray, target: pin.SE3) -> np.ndarray:
        """Error from the tool pose at ``q`` to ``target`` in the base-aligned frame.

        Returns [p_target - p (m); log3(R_target R^T) (rad)], the rotation vector that
        takes the current tool orientation onto the target's, expressed in the base frame.
        """
        return pose_difference(self.tool_placement(q), target)
