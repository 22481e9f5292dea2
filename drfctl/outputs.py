"""Output files: claimed at the start, written under a partial name, renamed when complete.

Every file drfctl writes (run logs, recordings, Rerun recordings, the paper's files) goes
through here:

* :func:`claim` checks the target at the start of a command: its folder is a folder (made
  if missing) and the name fits; without ``--force`` the target is created exclusively
  (``O_CREAT | O_EXCL``) as an empty placeholder, so of two writers of one name only one
  gets it (:class:`~drfctl.errors.OutputExistsError` for the other);
* the content is written to ``.NAME.partial-PID`` in the same folder (same filesystem) and
  renamed over the target (:func:`commit`) only when complete; a failed or interrupted
  writer removes its partial file and its placeholder (:func:`discard`);
* a write error (full disk, read-only folder, ...) is one line naming the target
  (:class:`OutputWriteError`), and nothing is left under the target's name.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO

from drfctl.errors import DrfctlError, OutputExistsError

# resolved target -> (st_dev, st_ino) of the placeholder this process created
_claims: dict[Path, tuple[int, int]] = {}
# this command's outputs: claimed and not yet settled, and put in place complete
_pending: set[Path] = set()
_complete: list[Path] = []


class OutputWriteError(DrfctlError):
    """An output file could not be written: the target, and the system's reason."""

    def __init__(self, path: Path, reason: OSError | str) -> None:
        self.path = path
        if isinstance(reason, OSError):
            reason = reason.strerror or str(reason)
        self.reason = reason
        super().__init__(f"{path}: cannot write: {reason}")

    def __reduce__(self) -> tuple[type, tuple[Path, str]]:
        return (type(self), (self.path, self.reason))  # pickled with its data (a writer process)


def _key(path: Path) -> Path:
    try:
        return Path(os.path.abspath(path)).resolve()
    except OSError:  # e.g. a name too long to resolve: refused by claim's checks
        return Path(os.path.abspath(path))


def partial_path(path: Path) -> Path:
    """Where ``path`` is written until complete: ``.NAME.partial-PID`` beside it."""
    return path.with_name(f".{path.name}.partial-{os.getpid()}")


def kept_path(path: Path, status: str) -> Path:
    """Where an ``interrupted`` or ``failed`` log is kept when ``path`` holds a completed
    one: ``NAME.STATUS.SUFFIX`` beside it."""
    return path.with_name(f"{path.stem}.{status}{path.suffix}")


def _check_place(path: Path) -> None:
    """The folder of ``path`` exists (made if missing) and the names fit."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputWriteError(path, f"{parent} is not a folder")
            break
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputWriteError(path, exc) from None
    try:
        name_max = os.pathconf(path.parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    longest = len(os.fsencode(partial_path(path).name))
    if longest > name_max:
        raise OutputWriteError(
            path,
            f"file name too long ({longest} bytes with the partial-file prefix and suffix, "
            f"the folder allows {name_max})",
        )
    if path.is_dir():
        raise OutputWriteError(path, "is a folder")


def claim(path: Path, force: bool) -> Path:
    """Check that ``path`` can be written and, without ``force``, claim it: an empty
    placeholder created exclusively, replaced by :func:`commit`. Claiming a path this
    process holds already is a no-op."""
    if _key(path) in _claims:
        return path
    _check_place(path)
    _pending.add(_key(path))
    if force:
        return path
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        raise OutputExistsError(path) from None
    except OSError as exc:
        raise OutputWriteError(path, exc) from None
    st = os.fstat(fd)
    os.close(fd)
    _claims[_key(path)] = (st.st_dev, st.st_ino)
    return path


def claimed(path: Path) -> bool:
    """Whether this process holds the placeholder of ``path``."""
    return _key(path) in _claims


def release(path: Path) -> None:
    """Remove the placeholder of ``path`` if this process made it and it is still there,
    empty (never a file another writer renamed into place)."""
    ident = _claims.pop(_key(path), None)
    if ident is None:
        return
    try:
        st = os.stat(path)
        if (st.st_dev, st.st_ino) == ident and st.st_size == 0:
            os.unlink(path)
    except OSError:
        pass


def release_all() -> None:
    """:func:`release` every placeholder still held (a command that failed), and forget
    the command's outputs (:func:`all_complete`)."""
    for key in list(_claims):
        release(key)
    _pending.clear()
    _complete.clear()


def all_complete() -> list[Path]:
    """The command's outputs, if every one it claimed is in place and complete (else []):
    an interrupt that comes then has interrupted nothing (see :func:`drfctl.cli.main`)."""
    return [] if _pending else list(_complete)


def open_partial(path: Path) -> IO[bytes]:
    """The partial file of ``path``, created (replacing a stale one of this pid)."""
    tmp = partial_path(path)
    try:
        fd = os.open(tmp, os.O_CREAT | os.O_TRUNC | os.O_WRONLY, 0o644)
    except OSError as exc:
        raise OutputWriteError(path, exc) from None
    return os.fdopen(fd, "wb")


def commit(
    path: Path, dest: Path | None = None, writer: str = "the writer", complete: bool = True
) -> Path:
    """Rename the complete partial file of ``path`` to ``dest`` (default ``path``); the
    partial file must exist and not be empty (``writer`` wrote nothing: it failed).
    ``complete``: False for the log of a run that did not complete (kept, marked)."""
    tmp = partial_path(path)
    dest = path if dest is None else dest
    try:
        size = tmp.stat().st_size
    except OSError:
        discard(path)
        raise OutputWriteError(path, f"{writer} left no file") from None
    if size == 0:
        discard(path)
        raise OutputWriteError(path, f"{writer} left an empty file")
    try:
        os.replace(tmp, dest)
    except OSError as exc:
        discard(path)
        raise OutputWriteError(dest, exc) from None
    if dest == path:
        _claims.pop(_key(path), None)
    else:
        release(path)
    _pending.discard(_key(path))
    if complete:
        _complete.append(dest)
    return dest


def discard(path: Path) -> None:
    """Remove the partial file of ``path`` and its placeholder (the output stays pending:
    the command did not write it)."""
    with suppress(OSError):
        partial_path(path).unlink(missing_ok=True)
    release(path)


@contextmanager
def atomic_path(path: Path, force: bool, writer: str = "the writer") -> Iterator[Path]:
    """Claim ``path``, yield its partial name to write to, rename it into place when the
    block ends normally; on any error the partial file and the placeholder are removed,
    an ``OSError`` becomes :class:`OutputWriteError` naming ``path``."""
    claim(path, force)
    try:
        yield partial_path(path)
    except OSError as exc:
        discard(path)
        raise OutputWriteError(path, exc) from None
    except BaseException:
        discard(path)
        raise
    commit(path, writer=writer)


def _write(f: IO[bytes], data: bytes) -> int:
    """One write to an output file (tests replace it to simulate a full disk)."""
    return f.write(data)


class GuardedFile:
    """A binary output file whose write errors name the target, e.g.
    ``runs/x.mcap: cannot write: No space left on device``."""

    def __init__(self, f: IO[bytes], target: Path) -> None:
        self._f = f
        self.target = target
        self.name = str(target)
        self.failed = False

    def write(self, data: bytes) -> int:
        try:
            return _write(self._f, data)
        except OSError as exc:
            self.failed = True
            raise OutputWriteError(self.target, exc) from None

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        try:
            self._f.flush()
        except OSError as exc:
            self.failed = True
            raise OutputWriteError(self.target, exc) from None

    def close(self) -> None:
        try:
            self._f.close()
        except OSError as exc:
            if not self.failed:
                self.failed = True
                raise OutputWriteError(self.target, exc) from None


def no_space(*_: object) -> int:
    """A write that fails as on a full disk (for tests)."""
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def distinct(*outputs: tuple[str, Path | None]) -> None:
    """Refuse two outputs of one command that are the same file (resolved paths)."""
    seen: dict[Path, str] = {}
    for option, path in outputs:
        if path is None:
            continue
        key = _key(path)
        if key in seen:
            raise DrfctlError(
                f"{option}: {path} is also the {seen[key]} file; give two different files"
            )
        seen[key] = option


def default_log_name(task: str, method: str, t_end: float) -> str:
    """The run log's file name where ``--out`` names a folder: task, method, t_end [s]."""
    return f"{task}_{method}_{t_end:.2f}.mcap"
