"""Exceptions of drfctl: one base class, specific subclasses that keep the offending data."""

from __future__ import annotations

from pathlib import Path


class DrfctlError(Exception):
    """Base class of every error drfctl reports to the user as a one-line message."""


class ProfileError(DrfctlError):
    """A robot, task or scaling profile is malformed or out of range.

    Attributes:
        source: file (or other origin, e.g. ``--set``) that holds the fault.
        key: dotted key at fault, or ``None`` when the whole file is.
        reason: what is wrong with it.
    """

    def __init__(self, source: str | Path, key: str | None, reason: str) -> None:
        self.source = str(source)
        self.key = key
        self.reason = reason
        where = f"{self.source}: {key}" if key else self.source
        super().__init__(f"{where}: {reason}")


class UnknownProfileError(DrfctlError):
    """A profile name is neither a bundled profile nor an existing file.

    Attributes:
        kind: the kind looked for (``robot``, ``task``, ...), or ``None`` for any kind.
        name: the name given; available: the bundled names of that kind.
    """

    def __init__(self, kind: str | None, name: str, available: list[str]) -> None:
        self.kind = kind
        self.name = name
        self.available = available
        what, listed = (f"{kind} profile", f"{kind}s") if kind else ("profile", "profiles")
        super().__init__(
            f"unknown {what} {name!r}: not a file, and bundled {listed} are "
            f"{', '.join(available) or '(none)'}"
        )


class UnreachablePoseError(DrfctlError):
    """Inverse kinematics found no configuration inside the joint limits for a pose."""

    def __init__(
        self,
        pose_name: str,
        position_error_m: float,
        angle_error_rad: float,
        robot: str | None = None,
    ) -> None:
        self.pose_name = pose_name
        self.position_error_m = position_error_m
        self.angle_error_rad = angle_error_rad
        self.robot = robot
        of_robot = "" if robot is None else f" of robot {robot}"
        super().__init__(
            f"pose {pose_name} is not reachable inside the joint limits{of_robot} "
            f"(best IK residual {position_error_m:.3g} m, {angle_error_rad:.3g} rad)"
        )


class JointLimitError(DrfctlError):
    """A configuration lies outside the joint position limits.

    Attributes:
        joint: joint name; value [rad]; lower, upper: the bounds [rad].
    """

    def __init__(self, context: str, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper
        super().__init__(
            f"{context}: joint {joint} = {value:.4f} rad is outside [{lower:.4f}, {upper:.4f}]"
        )


class RunTimeoutError(DrfctlError):
    """The closed loop did not finish the task (gamma at the end, robot at rest) in time."""

    def __init__(self, t_timeout: float, gamma: float, t_end: float) -> None:
        self.t_timeout = t_timeout
        self.gamma = gamma
        self.t_end = t_end
        super().__init__(
            f"run did not finish within {t_timeout:.3f} s: gamma = {gamma:.4f} s of t_end = "
            f"{t_end:.4f} s"
        )


class PathNotTraversedError(DrfctlError):
    """A scaled run came to rest at t_end with the tool far from part of its path."""

    def __init__(self, path_miss_m: float, e_max_m: float) -> None:
        self.path_miss_m = path_miss_m
        self.e_max_m = e_max_m
        super().__init__(
            f"the run reached t_end at rest without traversing its path: the tool stayed "
            f"{path_miss_m:.3f} m from a point of it (path_miss_m), its path error e_max is "
            f"{e_max_m:.3g} m"
        )


class SolverError(DrfctlError):
    """The per-cycle QP did not return a usable solution."""

    def __init__(self, cycle: int, status: str) -> None:
        self.cycle = cycle
        self.status = status
        super().__init__(f"QP failed at cycle {cycle}: {status}")


class McapFileError(DrfctlError):
    """An MCAP file that cannot be used, with the file and what is wrong."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class StreamError(McapFileError):
    """A controller stream that cannot be replayed; names the message at fault.

    Attributes: path, index (0-based message index on the setpoint channel, or None),
    reason.
    """

    def __init__(self, path: str | Path, reason: str, index: int | None = None) -> None:
        self.index = index
        where = f"/rp1/setpoint message {index}: " if index is not None else ""
        super().__init__(path, where + reason)


class OutputExistsError(DrfctlError):
    """An output file exists and ``--force`` was not given."""

    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(f"{path}: exists; use --force to overwrite it")


class InterruptedRunError(DrfctlError):
    """A logged run stopped by Ctrl-C or SIGTERM; its log was finished and marked, and kept
    beside ``unchanged`` (a completed log ``--force`` would have replaced), if given."""

    def __init__(self, log: Path, unchanged: Path | None = None) -> None:
        self.log = log
        self.unchanged = unchanged
        beside = f" ({unchanged} is unchanged)" if unchanged is not None else ""
        super().__init__(f"interrupted; the log {log} is complete and marked interrupted{beside}")


class UnknownMethodError(DrfctlError):
    """A scaling method name not in the registry; lists the known ones with their use."""

    def __init__(self, name: str, methods: dict[str, str]) -> None:
        self.name = name
        self.methods = methods
        listing = "; ".join(f"{k}: {v}" for k, v in methods.items())
        super().__init__(f"--method: unknown method {name!r}; methods are {listing}")


class EnvelopeError(DrfctlError):
    """TOPP-RA found no controllable set for the path (it cannot be braked in time)."""

    def __init__(self, where: str) -> None:
        self.where = where
        super().__init__(f"speed envelope: {where}")


class McapCorruptError(McapFileError):
    """An MCAP file whose bytes do not hold what they claim: a chunk or record that fails
    its CRC, does not decompress, names an unknown compression or overruns its length, or
    a summary that disagrees with the data read (chunks deleted, moved or inserted).

    Attributes: path, offset (byte offset of the record at fault, or None), chunk (0-based
    index of the chunk at fault among those read, or None), reason.
    """

    def __init__(
        self, path: str | Path, reason: str, offset: int | None = None, chunk: int | None = None
    ) -> None:
        self.offset = offset
        self.chunk = chunk
        where = f"chunk {chunk} " if chunk is not None else ""
        where += f"at byte {offset}" if offset is not None else ""
        super().__init__(path, f"{where}: {reason}" if where else reason)


class McapEncodingError(McapFileError):
    """A channel drfctl reads as JSON that has another message encoding (cdr, protobuf...).

    Attributes: path, topic, encoding (the channel's message encoding).
    """

    def __init__(self, path: str | Path, topic: str, encoding: str) -> None:
        self.topic = topic
        self.encoding = encoding
        super().__init__(
            path, f"channel {topic}: message encoding {encoding!r}; drfctl reads it as 'json'"
        )


class McapMessageError(McapFileError):
    """One message that does not decode, or does not hold what its schema promises.

    Attributes: path, topic, index (0-based among the channel's messages read), sequence
    and log_time_ns (the record's, where known), field (the key at fault, or None), reason.
    """

    def __init__(
        self,
        path: str | Path,
        topic: str,
        index: int,
        reason: str,
        field: str | None = None,
        sequence: int | None = None,
        log_time_ns: int | None = None,
    ) -> None:
        self.topic = topic
        self.index = index
        self.field = field
        self.sequence = sequence
        self.log_time_ns = log_time_ns
        extra = []
        if sequence is not None:
            extra.append(f"sequence {sequence}")
        if log_time_ns is not None:
            extra.append(f"log time {log_time_ns * 1e-9:.6f} s")
        where = f"{topic} message {index}" + (f" ({', '.join(extra)})" if extra else "")
        if field is not None:
            where += f": {field}"
        super().__init__(path, f"{where}: {reason}")


class McapMetadataError(McapFileError):
    """A metadata record drfctl reads that is missing a key or holds a value of the wrong
    type or range.

    Attributes: path, record (the metadata record's name), key (or None), reason.
    """

    def __init__(self, path: str | Path, record: str, key: str | None, reason: str) -> None:
        self.record = record
        self.key = key
        where = f"{record} metadata" + (f" {key!r}" if key is not None else "")
        super().__init__(path, f"{where}: {reason}")


class SweepStoppedError(DrfctlError):
    """A sweep stopped by a signal (Ctrl-C: SIGINT, SIGTERM); the rows of the cases that
    finished are written. Attributes: signum, done (rows written), total (cases), results
    (the results file)."""

    def __init__(self, signum: int, done: int, total: int, results: Path | None) -> None:
        import signal

        self.signum = signum
        self.done = done
        self.total = total
        self.results = results
        where = f" in {results} (readable); --resume runs the rest" if results else ""
        super().__init__(
            f"stopped by {signal.Signals(signum).name}: {done} of {total} cases done{where}"
        )


class PoseOutOfReachError(UnreachablePoseError):
    """A task pose that no IK start reaches inside the robot's joint limits.

    Attributes: robot (its name), pose_name, source (the task file), position_error_m,
    angle_error_rad (the smallest residual found), starts (IK starts tried).
    """

    def __init__(
        self,
        robot: str,
        pose_name: str,
        source: str,
        position_error_m: float,
        angle_error_rad: float,
        starts: int,
    ) -> None:
        super().__init__(pose_name, position_error_m, angle_error_rad)
        self.robot = robot
        self.source = source
        self.starts = starts
        self.args = (
            f"{source}: pose {pose_name} is out of reach of robot {robot}: none of {starts} "
            f"IK starts within its joint limits reaches it (best residual "
            f"{position_error_m:.3g} m, {angle_error_rad:.3g} rad)",
        )
