"""Profiles: robot, task, scaling and speed-override files, parsed from text and checked.

Every loader has a text form (``load_robot_text``, ...) and a name-or-path form
(``load_robot``, ...) that finds the file (:mod:`~drfctl.profiles.registry`), reads it and
calls the text form. Every fault is a :class:`~drfctl.errors.ProfileError` naming the
source and the key (an :class:`~drfctl.override.OverrideError` for an override's rows).
The value types are defined in :mod:`drfctl.params`, :mod:`drfctl.task`,
:mod:`drfctl.override` and :mod:`drfctl.robot`, and re-exported here.
"""

from drfctl.override import OverrideError, SpeedOverride, check_samples
from drfctl.params import SCALING_RULES, ScalingParams
from drfctl.profiles.override import (
    bundled_overrides,
    load_override,
    override_from_csv_text,
    override_from_toml_text,
)
from drfctl.profiles.registry import KINDS, Kind, bundled, profiles_dir, read_file, resolve
from drfctl.profiles.robot import PACKAGE_SCHEME, load_robot, load_robot_text, resolve_urdf
from drfctl.profiles.scaling import check_scaling, load_scaling, load_scaling_text, parse_set
from drfctl.profiles.table import Table, read_toml
from drfctl.profiles.task import load_task, load_task_text
from drfctl.robot import JointLimits, Robot
from drfctl.task import MoveSpec, Pose, TaskProfile

__all__ = [
    "KINDS",
    "PACKAGE_SCHEME",
    "SCALING_RULES",
    "JointLimits",
    "Kind",
    "MoveSpec",
    "OverrideError",
    "Pose",
    "Robot",
    "ScalingParams",
    "SpeedOverride",
    "Table",
    "TaskProfile",
    "bundled",
    "bundled_overrides",
    "check_samples",
    "check_scaling",
    "load_override",
    "load_robot",
    "load_robot_text",
    "load_scaling",
    "load_scaling_text",
    "load_task",
    "load_task_text",
    "override_from_csv_text",
    "override_from_toml_text",
    "parse_set",
    "profiles_dir",
    "read_file",
    "read_toml",
    "resolve",
    "resolve_urdf",
]
