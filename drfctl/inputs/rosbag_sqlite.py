"""ROS 2 sqlite3 bags (``.db3``, the rosbag2 default before Iron) read with ``rosbags``."""

from __future__ import annotations

import tempfile
from pathlib import Path

from drfctl.inputs.ros_messages import BagMessage, choose_topic, samples_of
from drfctl.inputs.samples import MAX_SAMPLES, InputError, JointSamples, PoseSamples

SQLITE_MAGIC = b"SQLite format 3\x00"


class RosbagSqliteReader:
    """A ``.db3`` file (one storage file of a rosbag2 bag; metadata.yaml is not needed)."""

    name = "ROS 2 sqlite3 bag"

    def accepts(self, path: Path, head: bytes) -> bool:
        return head.startswith(SQLITE_MAGIC) and path.suffix.lower() == ".db3"

    def read(self, path: Path, data: bytes, topic: str | None = None) -> JointSamples | PoseSamples:
        try:
            from rosbags.highlevel import AnyReader
            from rosbags.typesys import Stores, get_typestore
        except ImportError:
            raise InputError(
                path, "", "reading .db3 bags needs rosbags: pip install 'drfctl[ros]'"
            ) from None
        try:
            # sqlite reads files only: the bytes (a file, or a log's attachment) in a
            # private temporary folder, removed after reading
            with tempfile.TemporaryDirectory(prefix="drfctl-db3-") as tmp:
                bag = Path(tmp) / "bag.db3"
                bag.write_bytes(data)
                topic, msgtype, msgs = _read_bag(
                    bag, path, AnyReader, get_typestore(Stores.ROS2_HUMBLE), topic
                )
        except InputError:
            raise
        except Exception as exc:  # rosbags raises its own error types and sqlite's
            raise InputError(
                path, "", f"unreadable .db3 bag ({type(exc).__name__}: {exc})"
            ) from None
        return samples_of(path, topic, msgtype, msgs)


def _read_bag(
    bag: Path, path: Path, any_reader, typestore, wanted: str | None
) -> tuple[str, str, list[BagMessage]]:
    with any_reader([bag], default_typestore=typestore) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        topic, msgtype = choose_topic(path, topics, wanted)
        conns = [c for c in reader.connections if c.topic == topic]
        msgs = []
        for conn, t_ns, raw in reader.messages(connections=conns):
            if len(msgs) >= MAX_SAMPLES:
                raise InputError(path, topic, f"more than {MAX_SAMPLES} messages")
            msgs.append(BagMessage(t_ns, reader.deserialize(raw, conn.msgtype)))
    return topic, msgtype, msgs
