"""What a drfctl MCAP file embeds to be re-run, and loading it back from memory.

Run logs and stream recordings both carry the robot profile (metadata ``robot_profile``:
name, TOML text, URDF name) with its URDF as an attachment, and the task profile (metadata
``task_profile``: name, TOML text, empty for a replayed recording); a run log of a replay
also attaches the recording it replayed as ``stream.mcap``. Nothing is written to disk to
load them: the profile loaders take text and bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from drfctl.errors import DrfctlError, McapFileError
from drfctl.mcapio.framing import McapContents, McapWriter
from drfctl.mcapio.schema_check import decode_json
from drfctl.params import LEGACY_VALUES
from drfctl.profiles import (
    ScalingParams,
    TaskProfile,
    check_scaling,
    load_robot_text,
    load_task_text,
)
from drfctl.robot import Robot

STREAM_ATTACHMENT = "stream.mcap"


@dataclass(frozen=True)
class RunSource:
    """What a file must embed to be re-run: profiles as text, the URDF, the stream.

    robot_toml / task_toml: profile texts (task_toml is empty for a recorded stream);
    urdf_name: the URDF's file name, urdf: its bytes; stream_mcap: the recorded stream file
    the run replayed, if any (stream_name: its file name).
    """

    robot_name: str
    robot_toml: str
    urdf_name: str
    urdf: bytes
    task_name: str
    task_toml: str
    stream_name: str = ""
    stream_mcap: bytes = b""

    @classmethod
    def of(cls, robot: Robot, task: TaskProfile) -> RunSource:
        """The source of a run of ``task`` on ``robot``, from the texts they were loaded from."""
        return cls(
            robot.name, robot.profile_text, robot.urdf_name, robot.urdf_bytes, task.name, task.text
        )

    @classmethod
    def of_recording(
        cls, robot: Robot, task_name: str, task_toml: str, stream_name: str, stream_mcap: bytes
    ) -> RunSource:
        """The source of a replay of the recording ``stream_mcap`` (file name
        ``stream_name``) on ``robot``; the task as the recording embeds it."""
        return cls(
            robot.name,
            robot.profile_text,
            robot.urdf_name,
            robot.urdf_bytes,
            task_name,
            task_toml,
            stream_name,
            stream_mcap,
        )

    def write(self, writer: McapWriter) -> None:
        """Embed the profiles, the URDF and the replayed stream (metadata, attachments)."""
        writer.metadata(
            "robot_profile",
            {"name": self.robot_name, "toml": self.robot_toml, "urdf": self.urdf_name},
        )
        writer.metadata("task_profile", {"name": self.task_name, "toml": self.task_toml})
        writer.attachment(self.urdf_name, "application/xml", self.urdf)
        if self.stream_mcap:
            writer.attachment(STREAM_ATTACHMENT, "application/x-mcap", self.stream_mcap)


def embedded_robot(contents: McapContents) -> Robot:
    """The robot profile and URDF embedded in a drfctl MCAP file, loaded from memory."""
    meta = contents.metadata.get("robot_profile")
    if not meta or "toml" not in meta:
        raise McapFileError(contents.path, "no embedded robot profile; give --robot")
    urdf_name = meta.get("urdf", "")
    if urdf_name not in contents.attachments:
        raise McapFileError(contents.path, f"the URDF attachment {urdf_name!r} is missing")
    return load_robot_text(
        meta["toml"],
        f"{contents.path} (robot_profile metadata)",
        urdf=contents.attachments[urdf_name],
        urdf_name=urdf_name,
    )


def embedded_task(contents: McapContents) -> TaskProfile:
    """The task profile embedded in a drfctl MCAP file."""
    meta = contents.metadata.get("task_profile")
    if not meta or not meta.get("toml"):
        raise McapFileError(contents.path, "no embedded task profile")
    return load_task_text(meta["toml"], f"{contents.path} (task_profile metadata)")


def embedded_scaling(contents: McapContents) -> ScalingParams:
    """The scaling parameters a run log was run with."""
    raw = contents.metadata.get("scaling")
    if raw is None:
        raise McapFileError(contents.path, "no embedded scaling parameters")
    try:
        values = {k: decode_json(v) for k, v in raw.items()}
    except ValueError as exc:
        raise McapFileError(contents.path, f"scaling metadata: {exc}") from None
    # a key the log predates: the value its run had then
    values = {k: v for k, v in LEGACY_VALUES.items() if k not in values} | values
    return check_scaling(f"{contents.path} (scaling metadata)", values)


def task_plane(contents: McapContents) -> str | None:
    """The working plane of the embedded task profile, if it has one and it loads."""
    try:
        return embedded_task(contents).plane
    except DrfctlError:
        return None


def source_from_profiles(
    robot_path: Path | None, task_path: Path | None, robot: Robot, task_name: str
) -> RunSource:
    """The :class:`RunSource` of a run on profile files (kept for older callers; prefer
    :meth:`RunSource.of`): the robot's texts as loaded, the task file's text."""
    task_toml = Path(task_path).read_text() if task_path else ""
    return RunSource(
        robot.name, robot.profile_text, robot.urdf_name, robot.urdf_bytes, task_name, task_toml
    )
