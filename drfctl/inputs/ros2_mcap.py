"""ROS 2 MCAP bags (``ros2 bag record -s mcap``): CDR messages decoded by mcap-ros2-support."""

from __future__ import annotations

import io
from pathlib import Path

from drfctl.inputs.ros_messages import BagMessage, choose_topic, samples_of
from drfctl.inputs.samples import MAX_SAMPLES, InputError, JointSamples, PoseSamples

MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_profile(head: bytes) -> str | None:
    """The profile of an MCAP file from its first bytes (magic, then the header record:
    opcode 1, length, profile string), or None if it is not MCAP."""
    if not head.startswith(MCAP_MAGIC) or len(head) < 21 or head[8] != 0x01:
        return None
    n = int.from_bytes(head[17:21], "little")
    return head[21 : 21 + n].decode("utf-8", errors="replace")


class Ros2McapReader:
    """An MCAP file whose profile is ``ros2``."""

    name = "ROS 2 MCAP bag"

    def accepts(self, path: Path, head: bytes) -> bool:
        return mcap_profile(head) == "ros2"

    def read(self, path: Path, data: bytes, topic: str | None = None) -> JointSamples | PoseSamples:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader

        try:
            from mcap_ros2.decoder import DecoderFactory
        except ImportError:
            raise InputError(
                path, "", "reading ROS 2 bags needs mcap-ros2-support: pip install 'drfctl[ros]'"
            ) from None
        try:
            with io.BytesIO(data) as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                summary = reader.get_summary()
                if summary is None:
                    raise InputError(path, "", "no summary section (a bag cut short?)")
                topics = {
                    ch.topic: summary.schemas[ch.schema_id].name
                    for ch in summary.channels.values()
                    if ch.schema_id in summary.schemas
                }
                topic, msgtype = choose_topic(path, topics, topic)
                msgs = []
                for _, _, message, decoded in reader.iter_decoded_messages(topics=[topic]):
                    if len(msgs) >= MAX_SAMPLES:
                        raise InputError(path, topic, f"more than {MAX_SAMPLES} messages")
                    msgs.append(BagMessage(message.log_time, decoded))
        except InputError:
            raise
        except (McapError, ValueError, EOFError, KeyError, IndexError) as exc:
            raise InputError(
                path, "", f"unreadable ROS 2 MCAP bag ({type(exc).__name__}: {exc})"
            ) from None
        return samples_of(path, topic, msgtype, msgs)
