"""mcap's own Python reader decodes every message of drfctl's files with our JSON decoder."""

import io
from pathlib import Path

import pytest
from mcap.exceptions import DecoderNotFoundError
from mcap.reader import make_reader

from drfctl.mcapio.decoding import JsonDecoderFactory
from drfctl.mcapio.framing import read_mcap
from drfctl.mcapio.source import RunSource
from drfctl.profiles import load_scaling
from drfctl.runner import run_logged
from drfctl.stream import SimulatedStream

RECORDING = Path(__file__).parents[1] / "recordings" / "circle_0.85.mcap"


def _decoded(data: bytes) -> dict[str, list]:
    out: dict[str, list] = {}
    reader = make_reader(io.BytesIO(data), decoder_factories=[JsonDecoderFactory()])
    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def test_every_message_of_a_run_log_and_a_recording_decodes(robot, circle):
    params = load_scaling("paper", ["T=0.008"])
    buffer = io.BytesIO()
    stream = SimulatedStream(robot, circle, params, 0.85)
    run_logged(robot, stream, params, "drf", "circle", buffer, RunSource.of(robot, circle), [])
    for data in (buffer.getvalue(), RECORDING.read_bytes()):
        ours = read_mcap(data)
        decoded = _decoded(data)
        assert decoded == {t: m for t, m in ours.messages.items() if m}
        assert sum(len(m) for m in decoded.values()) == ours.message_count > 100


def test_without_the_factory_mcap_finds_no_decoder():
    reader = make_reader(io.BytesIO(RECORDING.read_bytes()))
    with pytest.raises(DecoderNotFoundError):
        next(iter(reader.iter_decoded_messages()))
