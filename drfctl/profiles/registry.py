"""The kinds of profile, where the bundled ones are, and name-or-path resolution.

A new kind of profile (or a new folder of bundled ones) is one more :class:`Kind` in
:data:`KINDS`; :func:`resolve` and :func:`bundled` then work for it, and ``drfctl
profiles`` lists it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from drfctl.errors import ProfileError, UnknownProfileError

BUNDLED_SUFFIX = ".toml"  # every bundled profile is a TOML file


@dataclass(frozen=True)
class Kind:
    """One kind of profile.

    Attributes:
        name: ``robot``, ``task``, ...; folder: where the bundled ones are, relative to
        :func:`profiles_dir`; suffixes: file endings that make a name a path;
        description: what such a profile holds.
    """

    name: str
    folder: str
    suffixes: tuple[str, ...]
    description: str


KINDS: dict[str, Kind] = {
    k.name: k
    for k in (
        Kind("robot", ".", (".toml",), "a robot: URDF, tool frame, joints and their limits"),
        Kind("task", "tasks", (".toml",), "a task: poses and the moves between them"),
        Kind("scaling", "scaling", (".toml",), "parameters of the planner, QP and DRF loop"),
        Kind("override", "override", (".toml", ".csv"), "a speed override over run time"),
        Kind("sweep", "sweep", (".toml",), "a sweep: cases over tasks, methods, parameters"),
    )
}


def profiles_dir() -> Path:
    """Folder of the bundled profiles: inside the installed wheel, or the repo's ``profiles/``."""
    package = Path(__file__).parent.parent  # drfctl/
    installed = package / "_profiles"
    return installed if installed.is_dir() else package.parent / "profiles"


def bundled(kind: str) -> dict[str, Path]:
    """Bundled profiles of one kind (a key of :data:`KINDS`) by name, sorted."""
    folder = profiles_dir() / KINDS[kind].folder
    return {p.stem: p for p in sorted(folder.glob(f"*{BUNDLED_SUFFIX}"))}


def resolve(kind: str, name_or_path: str | Path) -> Path:
    """A bundled profile's name or a path to a profile file, as a path.

    A path is used when it is a file or ends in one of the kind's suffixes (then it must be
    a file); anything else, a folder too, is looked up among the bundled profiles.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.suffix.lower() in KINDS[kind].suffixes:
        raise ProfileError(path, None, "no such file")
    found = bundled(kind)
    if str(name_or_path) in found:
        return found[str(name_or_path)]
    raise UnknownProfileError(kind, str(name_or_path), list(found))


def read_file(path: Path) -> str:
    """A profile file's text (UTF-8); a fault names the file."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(path, None, f"not UTF-8 text: {exc.reason}") from None
    except OSError as exc:
        raise ProfileError(path, None, f"cannot read: {exc.strerror}") from None
