"""A JSON decoder for the ``mcap`` package's Python reader, so that other tools read drfctl's
files with ``iter_decoded_messages``.

``mcap`` ships no JSON decoder: without one, ``iter_decoded_messages`` raises
``DecoderNotFoundError`` on every drfctl file. Usage::

    from mcap.reader import make_reader
    from drfctl.mcapio.decoding import JsonDecoderFactory

    with open("run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            ...
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import orjson
from mcap.decoder import DecoderFactory
from mcap.records import Schema


def decode_json(data: bytes) -> Any:
    """One JSON message: a dict (or whatever JSON value the message holds)."""
    return orjson.loads(data)


class JsonDecoderFactory(DecoderFactory):
    """Decodes every channel whose message encoding is ``json`` (all of drfctl's)."""

    def decoder_for(
        self, message_encoding: str, schema: Schema | None
    ) -> Callable[[bytes], Any] | None:
        return decode_json if message_encoding == "json" else None
