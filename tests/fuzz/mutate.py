"""Mutations of MCAP files and JSON messages for the hostile-input tests and fuzz harness.

Every mutation is a pure function of the input bytes and a ``random.Random`` (seeded by
the caller), so a failing case is reproduced from its seed.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Callable
from typing import NamedTuple

MAGIC = b"\x89MCAP0\r\n"
CHUNK = 0x06


class Record(NamedTuple):
    """A top-level MCAP record: opcode, byte offset and total length (with its 9-byte head)."""

    opcode: int
    offset: int
    length: int


def records(data: bytes) -> list[Record]:
    """The top-level records of an intact MCAP file, in file order."""
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        opcode = data[pos]
        (length,) = struct.unpack("<Q", data[pos + 1 : pos + 9])
        out.append(Record(opcode, pos, 9 + length))
        pos += 9 + length
    return out


def chunks(data: bytes) -> list[Record]:
    return [r for r in records(data) if r.opcode == CHUNK]


def chunk_data_span(data: bytes, rec: Record) -> tuple[int, int]:
    """Where a chunk's compressed bytes are: [start, end) offsets."""
    pos = rec.offset + 9 + 8 + 8 + 8 + 4
    (n,) = struct.unpack("<I", data[pos : pos + 4])
    pos += 4 + n
    (size,) = struct.unpack("<Q", data[pos : pos + 8])
    return pos + 8, pos + 8 + size


def compression_span(data: bytes, rec: Record) -> tuple[int, int]:
    pos = rec.offset + 9 + 8 + 8 + 8 + 4
    (n,) = struct.unpack("<I", data[pos : pos + 4])
    return pos + 4, pos + 4 + n


def flip_chunk_bit(data: bytes, rng: random.Random) -> bytes:
    rec = rng.choice(chunks(data))
    start, end = chunk_data_span(data, rec)
    i = rng.randrange(start, end)
    out = bytearray(data)
    out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def change_compression(data: bytes, rng: random.Random) -> bytes:
    rec = rng.choice(chunks(data))
    start, end = compression_span(data, rec)
    out = bytearray(data)
    i = rng.randrange(start, end)
    out[i] = rng.choice([c for c in b"xyzq\x00\xff" if c != out[i]])
    return bytes(out)


def delete_chunk(data: bytes, rng: random.Random) -> bytes:
    rec = rng.choice(chunks(data)[1:-1])
    return data[: rec.offset] + data[rec.offset + rec.length :]


def swap_chunks(data: bytes, rng: random.Random) -> bytes:
    cs = chunks(data)
    i = rng.randrange(1, len(cs) - 2)
    a, b = cs[i], cs[i + 1]
    return (
        data[: a.offset]
        + data[b.offset : b.offset + b.length]
        + data[a.offset : a.offset + a.length]
        + data[b.offset + b.length :]
    )


def truncate(data: bytes, rng: random.Random) -> bytes:
    return data[: rng.randrange(9, len(data) - 1)]


def flip_any_bit(data: bytes, rng: random.Random) -> bytes:
    out = bytearray(data)
    i = rng.randrange(len(out))
    out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def overwrite_bytes(data: bytes, rng: random.Random) -> bytes:
    """A few bytes anywhere set to extreme values (lengths, counts, offsets)."""
    out = bytearray(data)
    i = rng.randrange(len(out) - 8)
    out[i : i + 8] = rng.choice([b"\xff" * 8, b"\x00" * 8, struct.pack("<Q", 1 << 40)])
    return bytes(out)


MCAP_MUTATIONS: dict[str, Callable[[bytes, random.Random], bytes]] = {
    "flip_chunk_bit": flip_chunk_bit,
    "change_compression": change_compression,
    "delete_chunk": delete_chunk,
    "swap_chunks": swap_chunks,
    "truncate": truncate,
    "flip_any_bit": flip_any_bit,
    "overwrite_bytes": overwrite_bytes,
}

# crafted JSON values put in place of a field of a message
CRAFTED_VALUES: list[object] = [
    None,
    "abc",
    "1.0",
    True,
    [],
    [1, 2],
    [[1.0] * 6],
    {"a": 1},
    10**400,
    -(10**30),
    1e308,
    float("nan"),
    float("inf"),
    [1.0, "x", 3.0, 4.0, 5.0, 6.0],
    [1.0] * 7,
    [1.0] * 5,
    [float("nan")] * 6,
]


def deep_json(depth: int) -> str:
    return "[" * depth + "]" * depth
