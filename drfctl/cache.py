"""Results computed once and kept on disk, keyed by the content of what they depend on.

A run's costliest preparations are pure functions of its inputs: the nominal joint path of a
task (an IK of 400 poses a move, the plan check's; ~0.09 s of a default run's 0.5 s of CPU),
the look-ahead envelope's controllable sets and the time-optimal bound (TOPP-RA, whose
import alone takes ~1.2 s). Each is kept as one ``.npy`` file (a float64 vector, no pickle)
under :func:`cache_dir`, named by the SHA-256 of its kind, everything its numbers are
computed from (the robot's URDF, profile and limits, the task's poses and moves, the
planner's limits, the start configuration, ...; the caller's :func:`digest`) and
:func:`code_digest`: every source and compiled file of this package and the versions of
Python, numpy and pinocchio (and the libraries a kind names). A change to any of them is
another name: an entry is never stale, only unused; the folder keeps the :data:`MAX_ENTRIES`
most recently used, within :data:`MAX_FOLDER_BYTES`. What a file holds is checked before use
(a 1-D float64 array of exactly the length asked for, finite where asked, at most
:data:`MAX_ENTRY_BYTES`); a file that fails is recomputed and replaced. Writes go to a
temporary file renamed into place (two processes of a sweep may race: either's file is
whole). Any failure to read or write the folder (read-only, full, absent) only costs the
computation: a cache is never an error. ``DRFCTL_CACHE_DIR`` names the folder (``off``: no
cache); by default ``$XDG_CACHE_HOME/drfctl``, else ``~/.cache/drfctl``.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import re
import stat
import struct
import sys
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

CACHE_ENV = "DRFCTL_CACHE_DIR"
OFF = "off"  # DRFCTL_CACHE_DIR=off: nothing read or written
#: [bytes] the largest entry read (a 200-move task's joint path for 7 joints is 13.4 MB)
MAX_ENTRY_BYTES = 64 << 20
_HEADER_BYTES = 4096  # [bytes] an .npy header's most, on top of its data
#: entries kept in the folder, and their bytes at most (a task's joint path is 58 kB a move
#: of a 6-joint robot: 115 kB for the circle, 288 kB for the pentagon, 11.5 MB for a task of
#: 200 moves; its envelope one value a sample, 8 bytes (an 18th of that), its t_opt one a move)
MAX_ENTRIES = 256
MAX_FOLDER_BYTES = 256 << 20
STALE_TMP_S = 3600.0  # [s] the age past which a temporary file is a killed writer's
_ENTRY_NAME = re.compile(r"[a-z][a-z-]*-[0-9a-f]{64}\.npy")  # see _entry
_TMP_NAME = re.compile(r"\.[a-z][a-z-]*-[A-Za-z0-9_]+\.tmp")  # see store (mkstemp's)
_PACKAGE = Path(__file__).resolve().parent
_SELF = os.path.join(_PACKAGE, "cache.py")  # read among the code: the code is its files
_CODE_SUFFIXES = (".py", ".so", ".pyd")


def cache_dir() -> Path | None:
    """The cache's folder (not created here), or None where ``DRFCTL_CACHE_DIR=off`` (or
    where there is neither ``XDG_CACHE_HOME`` nor a home folder)."""
    named = os.environ.get(CACHE_ENV)
    if named is not None:
        return None if named.strip().lower() in (OFF, "") else Path(named)
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        home = os.path.expanduser("~")
        if home.startswith("~"):  # no home to be found: no cache (not a folder named "~")
            return None
        base = os.path.join(home, ".cache")
    return Path(base) / "drfctl"


def _feed(h: hashlib._Hash, part: object) -> None:
    """``part`` into ``h``, typed and length-prefixed, so that no two different parts feed
    the same bytes: bytes, str, bool, int, float (its 64 bits), None, numpy arrays (dtype,
    shape, C-order bytes), and tuples or lists of these."""
    if isinstance(part, bytes):
        h.update(b"b%d:" % len(part) + part)
    elif isinstance(part, str):
        data = part.encode()
        h.update(b"s%d:" % len(data) + data)
    elif isinstance(part, bool):
        h.update(b"T" if part else b"F")
    elif isinstance(part, int):
        h.update(b"i%d;" % part)
    elif isinstance(part, float):
        h.update(b"f" + struct.pack("<d", part))
    elif part is None:
        h.update(b"N")
    elif isinstance(part, np.ndarray):
        a = np.ascontiguousarray(part)
        _feed(h, (a.dtype.str, a.shape))
        h.update(a.tobytes())
    elif isinstance(part, tuple | list):
        h.update(b"(%d:" % len(part))
        for item in part:
            _feed(h, item)
    else:
        raise TypeError(f"cache key part of type {type(part).__name__}")


def digest(*parts: object) -> str:
    """The SHA-256 (hex) of ``parts`` (see :func:`_feed` for the types taken)."""
    h = hashlib.sha256()
    _feed(h, parts)
    return h.hexdigest()


@functools.cache
def code_digest() -> str | None:
    """The SHA-256 of this package's code as installed (every ``.py`` and compiled module,
    by relative path) and of the Python, numpy and pinocchio it runs on: computed once per
    process (~4 ms). None (no cache) where the code cannot be read as files (a zip or frozen
    install, an unreadable file): an entry must never outlive the code it came from."""
    import pinocchio

    h = hashlib.sha256()
    _feed(h, (sys.version, sys.platform, np.__version__, pinocchio.__version__))
    read_self = False
    try:
        for folder, dirs, files in os.walk(_PACKAGE):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if name.endswith(_CODE_SUFFIXES):
                    path = os.path.join(folder, name)
                    _feed(h, os.path.relpath(path, _PACKAGE))
                    with open(path, "rb") as f:
                        _feed(h, f.read())
                    read_self = read_self or path == _SELF
    except OSError:
        return None
    return h.hexdigest() if read_self else None


@functools.cache
def distribution(name: str) -> str:
    """``name-version`` of an installed distribution as its ``.dist-info`` folder on
    ``sys.path`` names it (without importing it or ``importlib.metadata``), or
    ``name-absent``; looked up once per process (every key of the TOPP-RA entries names
    toppra and scipy)."""
    prefix = name.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for found in sorted(names):
            if found.lower().startswith(prefix) and found.endswith(".dist-info"):
                return found[: -len(".dist-info")]
    return f"{name}-absent"


def _entry(kind: str, key: str) -> Path | None:
    folder = cache_dir()
    code = code_digest() if folder is not None else None
    if code is None:
        return None
    return folder / f"{kind}-{digest(code, kind, key)}.npy"


def load(kind: str, key: str, length: int, finite: bool = True) -> np.ndarray | None:
    """The entry of ``kind`` stored under ``key`` (a :func:`digest`): a float64 vector of
    ``length`` values (all finite, if ``finite``), or None where there is none, or the file
    is not exactly that (it is then recomputed by the caller and replaced)."""
    path = _entry(kind, key)
    if path is None or not 0 < length <= MAX_ENTRY_BYTES // 8:
        return None
    try:
        info = path.stat()
        # a regular file of at most the size asked for (not a FIFO, which would block)
        if not stat.S_ISREG(info.st_mode) or info.st_size > 8 * length + _HEADER_BYTES:
            return None
        values = np.load(path, allow_pickle=False)
        os.utime(path)  # used: the last to be evicted (see store)
    except (OSError, ValueError, EOFError):
        return None
    if not isinstance(values, np.ndarray):  # an .npz archive under the name
        values.close()
        return None
    if values.dtype != np.float64 or values.shape != (length,):
        return None
    if finite and not np.isfinite(values).all():
        return None
    values.flags.writeable = False
    return values


def store(kind: str, key: str, values: np.ndarray) -> None:
    """Keep ``values`` (float64, flattened in C order) as the entry of ``kind`` under
    ``key``: written to a temporary file in the folder, then renamed into place; nothing
    where it cannot be."""
    path = _entry(kind, key)
    if path is None:
        return
    import tempfile  # only where an entry is written (~1 ms of a run's start otherwise)

    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{kind}-", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            np.save(f, np.ascontiguousarray(values, dtype=np.float64).ravel(), allow_pickle=False)
        os.replace(tmp, path)
        tmp = None
        _evict(path.parent)
    except OSError:
        pass
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


class Entry(NamedTuple):
    """An entry in the cache's folder: its kind, file, size [bytes] and last use [s since
    the epoch]."""

    kind: str
    path: Path
    size: int
    used_s: float


def _scan(folder: Path) -> tuple[list[Entry], list[tuple[float, str]]]:
    """The cache's own files in ``folder``: its entries, the most recently used first, and
    its temporary files (last change [s since the epoch], path); nothing else is looked at
    (``DRFCTL_CACHE_DIR`` may name a shared folder). OSError where it cannot be read."""
    found: list[Entry] = []
    temporary: list[tuple[float, str]] = []
    with os.scandir(folder) as items:
        for item in items:
            if not item.is_file(follow_symlinks=False):
                continue
            if _ENTRY_NAME.fullmatch(item.name):
                info = item.stat(follow_symlinks=False)
                kind = item.name[: -len(".npy") - 65]  # "<kind>-<64 hex>.npy"
                found.append(Entry(kind, Path(item.path), info.st_size, info.st_mtime))
            elif _TMP_NAME.fullmatch(item.name):
                temporary.append((item.stat(follow_symlinks=False).st_mtime, item.path))
    found.sort(key=lambda e: e.used_s, reverse=True)
    return found, temporary


def entries(folder: Path | None = None) -> list[Entry]:
    """The entries in ``folder`` (default: :func:`cache_dir`), the most recently used first;
    none where there is no folder."""
    folder = cache_dir() if folder is None else folder
    if folder is None:
        return []
    try:
        return _scan(folder)[0]
    except OSError:  # no folder yet
        return []


def clear(folder: Path | None = None) -> int:
    """Remove every entry (and temporary file) of the cache from ``folder`` (default:
    :func:`cache_dir`), nothing else; the number of entries removed."""
    folder = cache_dir() if folder is None else folder
    if folder is None:
        return 0
    try:
        found, temporary = _scan(folder)
    except OSError:  # no folder yet
        return 0
    removed = 0
    for entry in found:
        with contextlib.suppress(OSError):
            entry.path.unlink()
            removed += 1
    for _, path in temporary:
        with contextlib.suppress(OSError):
            os.unlink(path)
    return removed


def _evict(folder: Path) -> None:
    """Keep the folder's entries to :data:`MAX_ENTRIES` and :data:`MAX_FOLDER_BYTES`, the
    least recently used removed first (an entry read is touched), and remove temporary
    files older than :data:`STALE_TMP_S` (a writer killed between its write and its
    rename). Only the cache's own files are touched (see :func:`_scan`)."""
    found, temporary = _scan(folder)
    now = time.time()
    for mtime, path in temporary:
        if now - mtime > STALE_TMP_S:
            with contextlib.suppress(OSError):
                os.unlink(path)
    kept_bytes = 0
    for i, entry in enumerate(found):
        kept_bytes += entry.size
        if i >= MAX_ENTRIES or kept_bytes > MAX_FOLDER_BYTES:
            with contextlib.suppress(OSError):
                entry.path.unlink()
