"""Robot profiles: TOML text (and its URDF) into a checked :class:`~drfctl.robot.Robot`."""

from __future__ import annotations

from pathlib import Path, PurePosixPath

import numpy as np

from drfctl.errors import ProfileError
from drfctl.profiles.registry import read_file, resolve
from drfctl.profiles.table import Table, read_toml
from drfctl.robot import JointLimits, Robot, load_model

PACKAGE_SCHEME = "package://"
_KEYS = (
    "name",
    "description",
    "urdf",
    "tool_frame",
    "joints",
    "locked",
    "q_seed",
    "q_posture",
    "limits",
    "scaling",
)
_LIMIT_KEYS = ("q_min", "q_max", "qdot_max", "qddot_max", "qdddot_max")


def resolve_urdf(ref: str, base_dir: Path | None, source: str | Path) -> Path:
    """A profile's ``urdf``: a path relative to ``base_dir`` (default: the current
    directory), or ``package://DIST/PATH``.

    ``package://DIST/PATH`` is the file PATH inside the installed Python distribution DIST
    (e.g. ``package://example-robot-data/robots/panda_description/urdf/panda.urdf``), so a
    URDF shipped in a wheel is found offline wherever the wheel put it. Errors name
    ``source``, the profile.
    """
    if not ref.startswith(PACKAGE_SCHEME):
        return Path(ref) if base_dir is None else base_dir / ref
    import importlib.metadata  # 20 ms at import: only for a package:// URDF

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


def load_robot_text(
    text: str,
    source: str = "<robot profile>",
    *,
    base_dir: Path | None = None,
    urdf: bytes | None = None,
    urdf_name: str | None = None,
) -> Robot:
    """A robot from its profile's TOML ``text``; errors name ``source``.

    ``urdf`` given: those bytes are the URDF (e.g. a log's embedded copy) and the profile's
    ``urdf`` key only names it (``urdf_name``, default: the key's file name); else the key is
    resolved by :func:`resolve_urdf` against ``base_dir`` and the file read. The URDF is
    parsed in memory. Position and velocity limits the profile leaves out are the URDF's.
    """
    t = Table(source, read_toml(text, source), keys=_KEYS)
    name = t.str("name")
    t.str("description", "")
    urdf_ref = t.str("urdf")
    urdf_path: Path | None = None
    if urdf is None:
        urdf_path = resolve_urdf(urdf_ref, base_dir, source)
        if not urdf_path.is_file():
            raise t.error("urdf", f"file not found: {urdf_path}")
        try:
            urdf = urdf_path.read_bytes()
        except OSError as exc:
            raise t.error("urdf", f"cannot read {urdf_path}: {exc.strerror}") from None
        label = str(urdf_path)
        urdf_name = urdf_name or urdf_path.name
    else:
        urdf_name = urdf_name or PurePosixPath(urdf_ref).name
        label = urdf_name
    tool_frame = t.str("tool_frame")
    joints = t.raw("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise t.error("joints", "must be a non-empty list of joint names")
    n = len(joints)
    locked_t = t.sub("locked") if "locked" in t.table else None
    locked = {k: locked_t.number(k) for k in list(locked_t.table)} if locked_t else {}
    model, stated = load_model(urdf, joints, locked, source=source, label=label)
    q_seed = t.vector("q_seed", n)
    q_posture = t.vector("q_posture", n) if "q_posture" in t.table else None
    lt = t.sub("limits", _LIMIT_KEYS) if "limits" in t.table else Table(source, {}, "limits.")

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
    scaling: dict[str, float] = {}
    if "scaling" in t.table:
        from drfctl.params import SCALING_RULES
        from drfctl.profiles.scaling import check_scaling

        st = t.sub("scaling", tuple(SCALING_RULES))
        check_scaling(f"{source} [scaling]", dict(st.table))  # every key and value checked
        scaling = {k: float(v) for k, v in st.table.items()}
    t.done()
    robot = Robot(
        name,
        model,
        tool_frame,
        limits,
        q_seed,
        q_posture,
        source=source,
        profile_text=text,
        urdf_bytes=urdf,
        urdf_name=urdf_name,
        urdf_path=urdf_path,
        scaling=scaling,
    )
    if not robot.within_limits(q_seed):
        raise t.error("q_seed", "outside the joint position limits")
    if q_posture is not None and not robot.within_limits(q_posture):
        raise t.error("q_posture", "outside the joint position limits")
    return robot


def load_robot(name_or_path: str | Path) -> Robot:
    """A robot from a bundled profile's name or a TOML path (URDF relative to the file)."""
    path = resolve("robot", name_or_path)
    return load_robot_text(read_file(path), str(path), base_dir=path.parent)
