"""A task as values: named poses and the moves between them.

Only values here; reading a task profile is :mod:`drfctl.profiles.task`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pose:
    """A named Cartesian pose: position [m] and rotation matrix."""

    name: str
    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class MoveSpec:
    """One move of a task: ``line`` to a pose, or circular ``arc`` through ``via`` to a pose."""

    kind: str
    to: str
    via: str | None = None


@dataclass(frozen=True)
class TaskProfile:
    """A task: start pose, then moves that each end at rest (point to point).

    ``source`` says where it came from (a path, or the name given to its text); ``text`` is
    the profile's TOML text as read ("" for a task built in code), for logs to embed.
    """

    name: str
    description: str
    robot: str
    plane: str
    start: str
    poses: dict[str, Pose]
    moves: tuple[MoveSpec, ...]
    source: str
    t_end: float | None = None  # [s] default nominal duration, if the task gives one
    text: str = ""
